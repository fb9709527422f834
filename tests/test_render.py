"""rgb_array frames from the TinyRenderer with trails, and episode videos."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape import record_episode
from chase_escape.envs.render import CHASER_TRAIL, ESCAPEE_TRAIL


def _count(frame, colour):
    return int(np.all(frame == np.array(colour, dtype=np.uint8), axis=-1).sum())


def test_rgb_array_frame_draws_both_trails(make_env):
    env = make_env(chaser="unicycle", scenario="learned", render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=0)
    for _ in range(400):
        env.step({"chaser_0": np.array([1.0, 0.5]), "escapee_0": np.array([1.0, -0.5])})
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert _count(frame, CHASER_TRAIL) > 20 and _count(frame, ESCAPEE_TRAIL) > 20


def test_render_without_mode_warns(make_env):
    env = make_env(chaser="unicycle")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_record_episode_writes_a_gif(make_env, tmp_path):
    import imageio.v3 as iio

    env = make_env(chaser="unicycle", scenario="cone", max_steps=300, render_mode="rgb_array", render_size=(96, 72))
    path = record_episode(env, "pursuit", tmp_path / "ep.gif", escapee="static", seed=0, frame_every=30)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 11 and frames.shape[1:3] == (72, 96)  # step 1, then every 30 of 300


def test_record_episode_needs_rgb_array(make_env, tmp_path):
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(make_env(chaser="unicycle"), "pursuit", tmp_path / "x.gif")


def test_trail_breaks_at_a_re_placement(make_env):
    from chase_escape.core.geometry import Pose2D

    env = make_env(chaser="unicycle", scenario="cone", render_mode="rgb_array", render_size=(96, 72))
    env.reset(seed=0)
    env.game.place_escapee(Pose2D(0.3, 0.0, 0.0))  # within d_min: caught at the next step
    env.step({"chaser_0": np.array([-1.0, 0.0]), "escapee_0": np.zeros(2)})
    assert None in env.trails[1] and None not in env.trails[0]
    assert env.render().shape == (72, 96, 3)
