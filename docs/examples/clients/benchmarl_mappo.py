"""BenchMARL: chase_escape as a custom task, trained with MAPPO for a few iterations.

Shows the BenchMARL way of adding a PettingZoo env that is not in its task list: a ``TaskClass``
(here a subclass of BenchMARL's own PettingZoo one, ``benchmarl/environments/pettingzoo/common.py``)
whose ``get_env_fun`` returns TorchRL's ``PettingZooWrapper`` around ``chase_escape.parallel_env(...)``,
passed to ``Experiment`` as an instance (no yaml needed). The agents' observation sizes differ
(chaser 5-D, escapee 3-D), so each is a group of its own (``chaser``, ``escapee``) with its own MAPPO
actor and critic; ``env.state()`` (``return_state=True``) is the centralised critics' input.

Install::

    pip install torch==2.13.0 && pip install -e ".[clients]"

Tested with benchmarl 1.5.2, torchrl 0.11.1, tensordict 0.11.0, torch 2.13.0 (CPU), pettingzoo 1.28.0.

Switched off for a tiny, side-effect-free CPU run:

* ``render=False`` and ``has_render() -> False``: evaluation videos are written with torchvision,
  which must match torch's build (here torchvision 0.28 fails to import beside CPU torch 2.13:
  ``operator torchvision::nms does not exist``), and the env is made without a ``render_mode``;
* ``loggers=[]``, ``create_json=False``, ``evaluation=False`` (BenchMARL evaluates only when some
  logger or the json output is on), ``checkpoint_interval=0``, ``checkpoint_at_end=False``;
* ``save_folder`` is a temporary directory (BenchMARL still writes ``config.pkl`` there; it pickles
  the task, so ``ChaseEscapeTask`` must be importable by its module's name: run this file as a
  script, or import it as a module, not through an ``importlib`` spec left out of ``sys.modules``).

Run: ``python docs/examples/clients/benchmarl_mappo.py``
"""

from __future__ import annotations

import shutil
import tempfile
import time

import torch
from benchmarl.algorithms import MappoConfig
from benchmarl.environments.pettingzoo.common import PettingZooClass
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

import chase_escape

ENV_KWARGS = {"chaser": "unicycle", "scenario": "learned", "max_steps": 100, "action_repeat": 10}


class ChaseEscapeTask(PettingZooClass):
    """chase_escape as a BenchMARL task; ``config`` holds the keywords of ``parallel_env``, or with
    an ``escapee`` (a registered name) those of ``chase_escape.ChaserParallelEnv``: the chaser as
    the one agent, the escapee played by that policy.

    Built on BenchMARL's own PettingZoo task class, which already derives the group map
    (``{"chaser": ["chaser_0"], "escapee": ["escapee_0"]}``) and the observation, state, info and
    action specs from the TorchRL env; only making the env and the task's facts are overridden.
    """

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        config = dict(self.config)  # not vectorised: BenchMARL runs num_envs copies in a SerialEnv
        make = chase_escape.ChaserParallelEnv if "escapee" in config else chase_escape.parallel_env
        return lambda: PettingZooWrapper(
            env=make(**config), return_state=True, categorical_actions=False, done_on_any=False, seed=seed,
            device=device,
        )  # fmt: skip

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env) -> bool:
        return False  # made without render_mode; videos would also need torchvision

    def max_steps(self, env) -> int:
        return self.config["max_steps"]

    @staticmethod
    def env_name() -> str:
        return "chase_escape"


class EpisodeReturns(Callback):
    """Records each group's mean return over the episodes that ended in a batch."""

    def __init__(self) -> None:
        super().__init__()
        self.returns: dict[str, list[float]] = {}

    def on_batch_collected(self, batch) -> None:
        for group in self.experiment.group_map:
            done = batch["next", group, "done"]
            ended = batch["next", group, "episode_reward"][done]
            if ended.numel():
                self.returns.setdefault(group, []).append(ended.mean().item())


def main(tmp_dir: str | None = None, iterations: int = 3) -> dict:
    """Train MAPPO for ``iterations`` of 200 frames; the experiment folder goes in ``tmp_dir`` (when
    None, a new temporary directory, removed afterwards). Returns counts and each group's return."""
    own_tmp = tmp_dir is None
    tmp_dir = tempfile.mkdtemp(prefix="ce-bm-") if own_tmp else tmp_dir
    config = ExperimentConfig.get_from_yaml()
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.max_n_iters, config.max_n_frames = iterations, None
    config.on_policy_collected_frames_per_batch = 200  # 2 envs x one 100-step episode
    config.on_policy_n_envs_per_worker, config.on_policy_n_minibatch_iters, config.on_policy_minibatch_size = 2, 2, 100
    config.lr = 3e-4
    config.evaluation = config.render = config.create_json = config.checkpoint_at_end = False
    config.loggers, config.checkpoint_interval = [], 0
    config.save_folder = tmp_dir
    callback = EpisodeReturns()
    try:
        experiment = Experiment(
            task=ChaseEscapeTask(name="chase_unicycle_learned", config=dict(ENV_KWARGS)),
            algorithm_config=MappoConfig.get_from_yaml(),
            model_config=MlpConfig(num_cells=[64, 64], layer_class=torch.nn.Linear, activation_class=torch.nn.Tanh),
            seed=0, config=config, callbacks=[callback],
        )  # fmt: skip
        experiment.run()
    finally:
        if own_tmp:
            shutil.rmtree(tmp_dir, ignore_errors=True)
    result = {"iterations": experiment.n_iters_performed, "frames": experiment.total_frames}
    result.update({f"{g}_return_last": r[-1] for g, r in callback.returns.items()})
    return result


if __name__ == "__main__":
    t0 = time.perf_counter()
    out = main()
    numbers = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in out.items())
    print(f"benchmarl_mappo: {numbers} in {time.perf_counter() - t0:.1f} s OK")
