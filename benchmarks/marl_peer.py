"""Our MADDPG against a peer implementation, BenchMARL's MADDPG (TorchRL), on one task with one set
of hyperparameters: does a weak row come from the algorithm or from our implementation?

The task: the agile chaser (no locomotion to learn) in the paper's rule (4-s episodes, a fall ends
the episode, Eq. 1 without fall terms), ``--task chaser``: the chaser alone learns, against the
registered ``flee`` escapee (BenchMARL sees it through :class:`chase_escape.ChaserParallelEnv`,
whose one agent is the chaser, with ``state()`` for the centralised critic); ``--task both``: both
agents learn (BenchMARL: one group per agent, each with its own MADDPG actor and critic).

What both implementations share (``SHARED``): env steps (200 000), the actors' and critics' 2x64
tanh networks, Adam at 1e-3, gamma 0.99, Polyak 0.005, minibatches of 256, a 200 000-transition
buffer, 2000 random steps first, Gaussian exploration noise of std 0.1 on the [-1, 1] action
(BenchMARL anneals it by default: here its start and end are both 0.1), and BenchMARL's own
collection rhythm: 5000 env steps from 10 envs, then 833 updates (1/6 update per env step, its
default ratio of 1000 per 6000). What stays each one's own: BenchMARL clips gradient norms at 5 and
starts updating after its first batch; its critic sees the state and its own group's actions,
ours the state and both agents' actions.

Every 20 000 env steps each run's deterministic chaser is tested by the same code, ours
(:func:`chase_escape.evaluate`): 20 episodes of 20 s against ``flee``, a fall ending the episode.
At the end, the full test of ``marl_fall_protocol.py`` (50 episodes of 20 s and 50 of 4 s). The
BenchMARL actor is exported to our ``MLPPolicy`` format (its MLP and its TanhDelta are our tanh
MLP; the export is checked against BenchMARL's own forward on 256 observations).

    python benchmarks/marl_peer.py --out runs/marl_peer [--task chaser] [--seeds 0,1,2] [--workers 2]
    python benchmarks/marl_peer.py --out runs/marl_peer --report     # tables + plot from the runs
    python benchmarks/marl_peer.py --speed                          # updates / s of each learner
    python benchmarks/marl_peer.py --out runs/marl_peer --export docs/results/marl_peer --command "..."

Needs BenchMARL: ``pip install torch==2.13.0 && pip install -e ".[baselines,clients]"``.
A finished run is read back; an unfinished BenchMARL run starts over (its checkpoints are off);
an unfinished run of ours resumes from its checkpoint.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from marl_fall_protocol import test_chaser  # noqa: E402  (the same final test as the fall protocols)

ENV = {"chaser": "agile", "scenario": "learned", "max_steps": 200, "action_repeat": 10}
TOTAL_STEPS, CURVE_EVERY = 200_000, 20_000
BATCH_FRAMES, N_ENVS, UPDATES_PER_BATCH = 5000, 10, 833
SHARED = {"hidden": (64, 64), "lr": 1e-3, "gamma": 0.99, "tau": 0.005, "batch_size": 256, "buffer_size": 200_000,
          "random_steps": 2000, "noise": 0.1, "updates_per_step": UPDATES_PER_BATCH / BATCH_FRAMES}  # fmt: skip
CURVE_ENV = {**ENV, "mode": "chase", "max_steps": 1000}
CURVE_EPISODES, CURVE_SEED = 20, 777_000
IMPLEMENTATIONS = ("ours", "benchmarl")
#: ours with what differs in BenchMARL's MADDPG made as BenchMARL does it (``--impls ours_bm``): its
#: gradient-norm clip of 5, TD targets from the current actor (TorchRL's DDPGLoss, delay_actor=False)
#: and its random first batch (the collector rounds 2000 random frames up to one batch of 5000)
OURS_AS_BENCHMARL = {"max_grad_norm": 5.0, "target_actor": False, "learning_starts": BATCH_FRAMES}
OURS = {"ours": {}, "ours_bm": OURS_AS_BENCHMARL}
LABELS = {"ours": "ours", "benchmarl": "BenchMARL", "ours_bm": "ours, BenchMARL's 3 differences"}


def curve_point(chaser: Any, steps: int) -> dict[str, float]:
    from chase_escape.runtime.evaluation import evaluate

    s = evaluate(CURVE_ENV, chaser, "flee", CURVE_EPISODES, CURVE_SEED).summary
    return {"env_steps": steps, "catch_rate": float(s["catch_rate"]), "fall_rate": float(s["fall_rate"]),
            "mean_length": float(s["mean_length"])}  # fmt: skip


def run_name(impl: str, task: str, seed: int) -> str:
    return f"{impl}_maddpg_{task}_seed{seed}"


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


# --- ours ------------------------------------------------------------------------------------------
def ours_config(task: str, seed: int, total_steps: int, impl: str = "ours") -> Any:
    from chase_escape_baselines.actor_critic.trainer import config_for

    who = {"escapee_learns": False, "escapee": "flee"} if task == "chaser" else {"escapee_learns": True}
    fields = {"hidden": SHARED["hidden"], "actor_lr": SHARED["lr"], "critic_lr": SHARED["lr"], "gamma": SHARED["gamma"],
              "tau": SHARED["tau"], "batch_size": SHARED["batch_size"], "buffer_size": SHARED["buffer_size"],
              "learning_starts": SHARED["random_steps"], "exploration_noise": SHARED["noise"],
              "updates_per_step": SHARED["updates_per_step"], "eval_every": 10**6, **OURS[impl]}  # fmt: skip
    return config_for("maddpg", **ENV, **who, seed=seed, total_steps=total_steps, num_envs=N_ENVS, **fields)


def train_ours(task: str, seed: int, run_dir: Path, total_steps: int, impl: str = "ours") -> dict[str, Any]:
    from chase_escape_baselines.actor_critic.trainer import MATD3Trainer

    curve_file = run_dir / "curve.json"
    curve = json.loads(curve_file.read_text()) if curve_file.exists() else []
    resume = (run_dir / "checkpoint.npz").exists()
    trainer = MATD3Trainer("maddpg", ours_config(task, seed, total_steps, impl), run_dir, resume=resume)
    if not curve:
        curve.append(curve_point(trainer.policies()["chaser"], 0))

    def on_row(row: dict[str, Any]) -> bool:
        steps = trainer.state.steps
        if steps // CURVE_EVERY > curve[-1]["env_steps"] // CURVE_EVERY:
            curve.append(curve_point(trainer.policies()["chaser"], steps))
            _write_json(curve_file, curve)
        return True

    try:
        trainer.train(callback=on_row)
        s = trainer.state
        budget = {"env_steps": s.steps, "updates": s.learner.updates, "seconds": round(s.seconds, 1)}
    finally:
        trainer.close()
    if curve[-1]["env_steps"] != budget["env_steps"]:
        curve.append(curve_point(_load(run_dir / "chaser.npz"), budget["env_steps"]))
    _write_json(curve_file, curve)
    return budget


# --- BenchMARL -------------------------------------------------------------------------------------
try:  # BenchMARL pickles the task and the callbacks into its folder: module-level classes
    from benchmarl.experiment import Callback

    # the task class of the tested BenchMARL example (docs/clients.md), which takes the chaser-only view too
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "examples" / "clients"))
    from benchmarl_mappo import ChaseEscapeTask
except ImportError:  # --report needs no BenchMARL
    Callback = object


def _benchmarl_task(task: str) -> Any:
    config = {**ENV, "escapee": "flee"} if task == "chaser" else dict(ENV)
    return ChaseEscapeTask(name=f"agile_{task}", config=config)


def benchmarl_chaser(experiment: Any) -> Any:
    """The experiment's chaser actor as our ``MLPPolicy`` (BenchMARL's MLP of tanh layers and its
    TanhDelta head on a [-1, 1] action box are our tanh MLP), checked against BenchMARL's forward."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from chase_escape.policies.mlp import MLPPolicy

    params = dict(experiment.group_policies["chaser"].named_parameters())
    names = sorted({k.rsplit(".", 1)[0] for k in params}, key=lambda k: int(k.rsplit(".", 1)[1]))
    layers = [(params[f"{n}.weight"].detach().numpy().astype(np.float64),
               params[f"{n}.bias"].detach().numpy().astype(np.float64)) for n in names]  # fmt: skip
    policy = MLPPolicy.from_layers(layers, {"robot": "agile", "action_repeat": ENV["action_repeat"], "role": "chaser",
                                            "algo": "benchmarl-maddpg"})  # fmt: skip
    obs = torch.randn(256, 1, 5)
    td = TensorDict({"chaser": TensorDict({"observation": obs}, batch_size=[256, 1])}, batch_size=[256])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        theirs = experiment.group_policies["chaser"](td)["chaser", "action"].numpy()[:, 0]
    ours = np.stack([policy.act(o) for o in obs[:, 0].numpy().astype(np.float64)])
    if not np.allclose(ours, theirs, atol=1e-5):
        raise RuntimeError(f"BenchMARL actor export: max difference {np.abs(ours - theirs).max():.2e}")
    return policy


def benchmarl_experiment(task: str, seed: int, run_dir: Path, total_steps: int, callbacks: list) -> Any:
    import torch
    from benchmarl.algorithms import MaddpgConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    torch.set_num_threads(1)  # as ours: 2x64 networks, one core per run
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_frames, cfg.max_n_iters = total_steps, None
    cfg.off_policy_collected_frames_per_batch, cfg.off_policy_n_envs_per_worker = BATCH_FRAMES, N_ENVS
    cfg.off_policy_n_optimizer_steps, cfg.off_policy_train_batch_size = UPDATES_PER_BATCH, SHARED["batch_size"]
    cfg.off_policy_memory_size, cfg.off_policy_init_random_frames = SHARED["buffer_size"], SHARED["random_steps"]
    cfg.lr, cfg.gamma, cfg.polyak_tau = SHARED["lr"], SHARED["gamma"], SHARED["tau"]
    cfg.exploration_eps_init = cfg.exploration_eps_end = SHARED["noise"]
    cfg.evaluation = cfg.render = cfg.create_json = cfg.checkpoint_at_end = False
    cfg.loggers, cfg.checkpoint_interval = [], 0
    cfg.save_folder = str(run_dir)
    model = MlpConfig(num_cells=list(SHARED["hidden"]), layer_class=torch.nn.Linear, activation_class=torch.nn.Tanh)
    return Experiment(task=_benchmarl_task(task), algorithm_config=MaddpgConfig.get_from_yaml(), model_config=model,
                      critic_model_config=model, seed=seed, config=cfg, callbacks=callbacks)  # fmt: skip


class CurveCallback(Callback):  # type: ignore[misc, valid-type]
    """Tests the chaser every ``CURVE_EVERY`` env steps (when a batch has been collected, before
    training on it: the policy of the steps before it) and times the training phases."""

    def __init__(self) -> None:
        super().__init__()
        self.curve: list[dict[str, float]] = []
        self.train_seconds = self.eval_seconds = self._phase = 0.0
        self.updates = 0

    def on_batch_collected(self, batch) -> None:
        frames = self.experiment.total_frames
        before = frames - batch.numel()
        if not self.curve or frames // CURVE_EVERY > before // CURVE_EVERY:
            t0 = time.perf_counter()
            self.curve.append(curve_point(benchmarl_chaser(self.experiment), before))
            self.eval_seconds += time.perf_counter() - t0
        self._phase = time.perf_counter()

    def on_train_end(self, training_td, group: str) -> None:
        if group == list(self.experiment.train_group_map)[-1]:
            self.train_seconds += time.perf_counter() - self._phase
            self.updates += UPDATES_PER_BATCH


def train_benchmarl(task: str, seed: int, run_dir: Path, total_steps: int) -> dict[str, Any]:
    start = time.perf_counter()
    callback = CurveCallback()
    experiment = benchmarl_experiment(task, seed, run_dir, total_steps, [callback])
    experiment.run()
    seconds = time.perf_counter() - start - callback.eval_seconds
    chaser = benchmarl_chaser(experiment)
    chaser.save(run_dir / "chaser.npz")
    curve = [*callback.curve, curve_point(chaser, experiment.total_frames)]
    _write_json(run_dir / "curve.json", curve)
    return {"env_steps": experiment.total_frames, "updates": callback.updates, "seconds": round(seconds, 1),
            "train_seconds": round(callback.train_seconds, 1)}  # fmt: skip


# --- the comparison -------------------------------------------------------------------------------
def _load(path: Path) -> Any:
    from chase_escape.policies.mlp import MLPPolicy

    return MLPPolicy.load(path)


def run_one(job: tuple[str, str, int, str, int]) -> dict[str, Any]:
    impl, task, seed, out, total_steps = job
    run_dir = Path(out) / run_name(impl, task, seed)
    done = run_dir / "peer_result.json"
    if done.exists():
        return json.loads(done.read_text())
    run_dir.mkdir(parents=True, exist_ok=True)
    if impl in OURS:
        budget = train_ours(task, seed, run_dir, total_steps, impl)
    else:
        budget = train_benchmarl(task, seed, run_dir, total_steps)
    row = {"impl": impl, "task": task, "seed": seed, **budget, **test_chaser(_load(run_dir / "chaser.npz"))}
    _write_json(done, row)
    return row


def t_interval(values: list[float]) -> tuple[float, float, float]:
    """Mean and Student-t 95 % interval over seeds (3 seeds: a bootstrap would understate it),
    clipped to the [0, 100] a rate can take."""
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    m = float(x.mean())
    if x.size < 2:
        return m, m, m
    half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m, max(m - half, 0.0), min(m + half, 100.0)


#: the curve points averaged as a run's late figure: one snapshot is noisy, the policies flip
LATE_POINTS = 3


def late(curve: list[dict[str, float]], key: str) -> float:
    """The mean of ``key`` over a curve's last ``LATE_POINTS`` points (the last 40 000 env steps)."""
    return float(np.mean([p[key] for p in curve[-LATE_POINTS:]]))


def report(out: str, tasks: list[str]) -> str:
    """Tables (final test, mean and 95 % interval over seeds) and the side-by-side learning curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(out)
    rows = [json.loads(p.read_text()) for p in sorted(root.glob("*/peer_result.json"))]
    lines = []
    fig, axes = plt.subplots(2, len(tasks), figsize=(5.5 * len(tasks), 6.6), squeeze=False, sharex=True)
    for col, task in enumerate(tasks):
        ax, ax_fall = axes[0, col], axes[1, col]
        who = "the chaser alone learns, against `flee`" if task == "chaser" else "both agents learn"
        lines += [f"### Agile chaser, {who}", "",
                  "| implementation | seeds | catch % (20 s) [95 % CI] | fall % (20 s) [95 % CI] | catch % (4 s) | "
                  "fall % (4 s) | late catch % [95 % CI] | late fall % | length (20 s) | env steps | updates "
                  "| s / run | per seed (catch % / fall %) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for impl, colour in zip((*IMPLEMENTATIONS, "ours_bm"), ("tab:blue", "tab:orange", "tab:green")):
            rs = sorted((r for r in rows if r["impl"] == impl and r["task"] == task), key=lambda r: r["seed"])
            if not rs:
                continue
            c, f = t_interval([r["catch_rate"] for r in rs]), t_interval([r["fall_rate"] for r in rs])
            curves = [json.loads((root / run_name(impl, task, r["seed"]) / "curve.json").read_text()) for r in rs]
            lc = t_interval([late(cv, "catch_rate") for cv in curves])
            per_seed = ", ".join(f"{r['catch_rate']:.0f} / {r['fall_rate']:.0f}" for r in rs)
            lines.append(
                f"| {LABELS[impl]} | {len(rs)} | {c[0]:.1f} [{c[1]:.1f}, {c[2]:.1f}] | "
                f"{f[0]:.1f} [{f[1]:.1f}, {f[2]:.1f}] | "
                f"{np.mean([r['catch_rate_4s'] for r in rs]):.1f} | {np.mean([r['fall_rate_4s'] for r in rs]):.1f} | "
                f"{lc[0]:.1f} [{lc[1]:.1f}, {lc[2]:.1f}] | {np.mean([late(cv, 'fall_rate') for cv in curves]):.1f} | "
                f"{np.mean([r['mean_length'] for r in rs]):.0f} | {np.mean([r['env_steps'] for r in rs]):.0f} | "
                f"{np.mean([r['updates'] for r in rs]):.0f} | "
                f"{np.mean([r['seconds'] for r in rs]):.0f} | {per_seed} |"
            )
            # the i-th test of every run is at about i x CURVE_EVERY env steps (where a batch or a
            # round crossed it): averaged point by point, at the runs' mean env steps
            n = min(len(cv) for cv in curves)
            x = np.array([np.mean([cv[i]["env_steps"] for cv in curves]) for i in range(n)]) / 1000
            for axis, key in ((ax, "catch_rate"), (ax_fall, "fall_rate")):
                stats_ = [t_interval([cv[i][key] for cv in curves]) for i in range(n)]
                axis.plot(x, [s[0] for s in stats_], color=colour, marker="o", markersize=3,
                          label=f"{LABELS[impl]} ({len(rs)} seeds)")  # fmt: skip
                axis.fill_between(x, [s[1] for s in stats_], [s[2] for s in stats_], color=colour, alpha=0.2)
        lines.append("")
        title = f"agile chaser, {'chaser vs flee' if task == 'chaser' else 'both learn'}"
        ax.set(title=title, ylabel="catch % vs flee (20 s, 20 episodes)", ylim=(-2, 102))
        ax_fall.set(xlabel="env steps (thousands)", ylabel="fall % (same episodes)", ylim=(-2, 102))
        ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(root / "learning_curves.png", dpi=110)
    text = "\n".join(lines)
    (root / "results.md").write_text(text + "\n")
    _write_json(root / "results.json", rows)
    return text


def export(out: str, dest: str, command: str, machine: str) -> None:
    """Copy the finished runs' chasers and curves, the tables and the plot into ``dest`` and list the
    chasers in ``docs/results/manifest.json`` (``tools/export_results.py``'s manifest update)."""
    import shutil

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from export_results import add_to_manifest

    src, target = Path(out), Path(dest)
    target.mkdir(parents=True, exist_ok=True)
    for name in ("results.md", "results.json", "learning_curves.png"):
        shutil.copy2(src / name, target / name)
    entries = []
    for done in sorted(src.glob("*/peer_result.json")):
        row, run = json.loads(done.read_text()), done.parent
        (target / run.name).mkdir(exist_ok=True)
        for name in ("chaser.npz", "curve.json", "peer_result.json"):
            shutil.copy2(run / name, target / run.name / name)
        who = "the chaser alone, against flee" if row["task"] == "chaser" else "both agents learning"
        entries.append({"name": f"peer comparison, {row['impl']} MADDPG, seed {row['seed']} ({who})",
                        "path": str(target / run.name / "chaser.npz"), "role": "chaser", "robot": "agile",
                        "trainer": "maddpg" if row["impl"] == "ours" else "benchmarl maddpg",
                        "preset": "benchmarks/marl_peer.py SHARED", "command": command, "env_steps": row["env_steps"],
                        "updates": row["updates"], "wall_clock_s": row["seconds"], "machine": machine})  # fmt: skip
    add_to_manifest(entries)


def speed(n_updates: int = 300) -> str:
    """Updates / s of each learner alone on the chaser-only task at the shared settings, after a
    few thousand transitions of real play: ours (``MATD3.update``) and BenchMARL's optimiser loop."""
    import tempfile

    import torch

    from chase_escape_baselines.actor_critic.trainer import MATD3Trainer

    torch.set_num_threads(1)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        trainer = MATD3Trainer("maddpg", ours_config("chaser", 0, 4000), Path(tmp) / "ours")
        try:
            trainer.train()
            s = trainer.state
            t0 = time.perf_counter()
            for _ in range(n_updates):
                s.learner.update(s.buffer.sample(SHARED["batch_size"], s.rng))
            out.append(("ours", n_updates / (time.perf_counter() - t0)))
        finally:
            trainer.close()
        experiment = benchmarl_experiment("chaser", 0, Path(tmp), BATCH_FRAMES, [])
        experiment.run()
        t0 = time.perf_counter()
        for _ in range(n_updates):
            experiment._optimizer_loop("chaser")
        out.append(("benchmarl", n_updates / (time.perf_counter() - t0)))
    ratio = out[0][1] / out[1][1]
    lines = [f"{name}: {rate:.0f} updates / s (batch 256)" for name, rate in out]
    return "\n".join([*lines, f"ours / benchmarl: {ratio:.2f}x"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/marl_peer")
    parser.add_argument("--tasks", default="chaser,both", help="chaser: it alone learns; both: MARL")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--impls", default=",".join(IMPLEMENTATIONS))
    parser.add_argument("--total-steps", type=int, default=TOTAL_STEPS)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report", action="store_true", help="only the tables and the plot from finished runs")
    parser.add_argument("--speed", action="store_true", help="only the updates / s of each learner")
    parser.add_argument("--export", metavar="DEST", help="copy the finished runs into DEST and list them")
    parser.add_argument("--command", default="", help="with --export: the command that made the runs")
    parser.add_argument("--machine", default="2-core development machine, no GPU", help="with --export")
    args = parser.parse_args()
    if args.speed:
        print(speed())
        return
    if args.export:
        export(args.out, args.export, args.command, args.machine)
        return
    tasks = args.tasks.split(",")
    if not args.report:
        # per task, BenchMARL's runs (the longest) first, so that the two workers end close together
        impls = sorted(args.impls.split(","), key=lambda impl: impl != "benchmarl")
        jobs = [(impl, task, int(seed), args.out, args.total_steps) for task in tasks for impl in impls
                for seed in args.seeds.split(",")]  # fmt: skip
        Path(args.out).mkdir(parents=True, exist_ok=True)
        with mp.get_context("spawn").Pool(args.workers, maxtasksperchild=1) as pool:
            for row in pool.imap_unordered(run_one, jobs):
                print(json.dumps(row), flush=True)
    print(report(args.out, tasks))


if __name__ == "__main__":
    main()
