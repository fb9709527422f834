"""Videos of episodes: frames from :mod:`chase_escape.envs.render`, written with imageio.

Kept apart from the renderer so that drawing a frame needs no rollout loop (and the rollout loop
no renderer): ``env -> render`` and ``video -> rollout -> env`` form no cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.runtime.rollouts import play


def save_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 25) -> Path:
    """Write frames to ``path``: ``.gif`` via Pillow, ``.mp4`` via imageio-ffmpeg (extra ``video``)."""
    try:
        import imageio.v3 as iio
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("saving videos needs imageio: pip install 'chase_escape[video]'") from exc
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, np.stack(frames), duration=1000.0 / fps, loop=0)
    else:
        iio.imwrite(path, np.stack(frames), fps=fps)
    return path


def record_episode(
    env: Any,
    chaser: Any,
    path: str | Path,
    escapee: Any = None,
    seed: int | None = None,
    frame_every: int = 10,
    fps: int | None = None,
) -> Path:
    """Play one episode of ``chaser`` against ``escapee`` and save it as a video.

    ``chaser`` / ``escapee`` are anything :func:`chase_escape.rollout` takes (an ``MLPPolicy``,
    ``"mlp:<path>"``, ``"pursuit"``, a registered escapee name...). ``env`` must have
    ``render_mode="rgb_array"``. One frame is kept every ``frame_every`` steps; the default ``fps``
    plays it back in real time.
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("record_episode: the env needs render_mode='rgb_array'")
    frames = []
    for _ in play(env, chaser, escapee, seed=seed):
        if env.steps == 1 or env.steps % frame_every == 0 or not env.agents:
            frames.append(env.render())
    if fps is None:
        fps = max(1, round(1.0 / (env.dt * frame_every)))
    return save_video(frames, path, fps=fps)
