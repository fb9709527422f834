"""Reward terms (paper Eq. 1 and "Learn to Escape"), each returned by name for ``infos``.

Chaser, Eq. 1::

    r = e^{-|theta_t|} (d_{t-1} - d_t)          progress, discounted by the heading error theta
      + w1 [d_t <= d_min]                         catch bonus
      - w2 ||pi_p(s_t) - q_bar||                  pose deviation of the commanded joint angles
      - w3 ||pi_p(s_t) - Psi_a(pi_p(Psi_s(s_t)))||   symmetry (needs the policy: applied by the
                                                  rollout API, not by the env)

Not in the paper, off by default (``fall_penalty=0``, ``fall_time_penalty=0``):
``- (w_fall + w_rest T_rest) [the chaser falls at t]``, once per episode, for the learning-speed
presets (``docs/training.md``). Without it a fall costs nothing once no further catch is possible,
and CMA-ES settles on lunging at the first target. ``T_rest`` is the episode time (s) the fall cuts
short in ``"chase"`` mode, where a fall ends the episode (0 in ``"escape"`` mode): against an
escapee faster than the chaser every remaining second loses up to its speed in progress reward,
so with ``w_rest`` >= that speed (m/s) falling can never pay better than standing still.

Not in the paper either, off by default (``progress_discount="paper"``): with
``progress_discount="gains"`` the heading discount ``e^{-|theta|}`` applies to gains in distance
only, and a loss ``d_t > d_{t-1}`` counts in full. As written, Eq. 1 discounts losses too, so
while a target pulls away, facing away from it (a larger ``|theta|``) shrinks the penalty: against
escapees faster than the chaser, the paper's term pays for not aiming
(measured in docs/experiments/laikago_learning_speed.md).

Escapee: ``r = d_t - d_{t-1}``. Distances are horizontal, base to dot-bot.
"""

from __future__ import annotations

from typing import Any

from chase_escape.core.geometry import SCALAR

#: the reward terms each agent's step ``info`` carries by name (zeros in the ``reset`` infos, so that
#: clients that build their specs from reset, such as TorchRL, see every key)
CHASER_TERMS = ("reward_progress", "reward_catch", "reward_pose", "reward_fall")
ESCAPEE_TERMS = ("reward_distance",)

#: how Eq. 1's heading discount applies: "paper" (to every distance change) or "gains" (losses in full)
PROGRESS_DISCOUNTS = ("paper", "gains")


def check_progress_discount(value: str) -> str:
    if value not in PROGRESS_DISCOUNTS:
        raise ValueError(f"progress_discount: expected one of {PROGRESS_DISCOUNTS}, got {value!r}")
    return value


def progress_term(gain: Any, heading_error: Any, progress_discount: str, xp: Any = SCALAR) -> Any:
    """Eq. 1's progress term ``e^-|theta| (d_{t-1} - d_t)`` (``"gains"``: a loss, ``gain < 0``,
    counts in full), on floats (``xp=SCALAR``: the single env) or arrays (``xp=numpy``: the
    batched game)."""
    discounted = xp.exp(-abs(heading_error)) * gain
    return xp.where(gain < 0, gain, discounted) if progress_discount == "gains" else discounted


def chaser_reward(
    d_prev: Any,
    d: Any,
    heading_error: Any,
    caught: Any,
    pose_deviation: Any,
    catch_bonus: float,
    pose_weight: float,
    fell: Any = False,
    fall_penalty: Any = 0.0,
    progress_discount: str = "paper",
    xp: Any = SCALAR,
) -> tuple[Any, dict[str, Any]]:
    """Eq. 1 without the symmetry term, plus the optional fall term (``fell``: the chaser falls at
    this step for the first time): ``(total, {"reward_progress", "reward_catch", "reward_pose",
    "reward_fall"})``. ``progress_discount="gains"``: a distance loss is not discounted. On one
    episode's floats (``xp=SCALAR``) or arrays of episodes (``xp=numpy``)."""
    gain = d_prev - d
    terms = {
        "reward_progress": progress_term(gain, heading_error, progress_discount, xp),
        "reward_catch": xp.where(caught, catch_bonus, 0.0),
        "reward_pose": -pose_weight * pose_deviation,
        "reward_fall": xp.where(fell, -fall_penalty, 0.0),
    }
    total = terms["reward_progress"] + terms["reward_catch"] + terms["reward_pose"] + terms["reward_fall"]
    return total, terms


def escapee_reward(d_prev: Any, d: Any) -> tuple[Any, dict[str, Any]]:
    """``d_t - d_{t-1}``: ``(total, {"reward_distance"})`` (floats or arrays)."""
    r = d - d_prev
    return r, {"reward_distance": r}
