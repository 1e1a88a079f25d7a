"""Rollout videos: a policy run in the ParallelEnv, written as an animation (``mm-envs render``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core._extras import require
from mm_envs.core.layout import VIOLATIONS
from mm_envs.scenario import Scenario

from .mm_parking_v0 import parallel_env

__all__ = ["VIDEO_SUFFIXES", "render_rollout"]

# the animation formats imageio writes (MP4 and the other video formats need imageio-ffmpeg)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm", ".avi", ".mkv", ".mov")


def render_rollout(
    scenario: str | Path | Scenario,
    out: str | Path,
    *,
    policy: str = "lyapunov",
    duration: float = 60.0,
    fps: float | None = None,
    every: int = 1,
    seed: int | None = None,
    action_mode: str | None = None,
) -> dict[str, Any]:
    """Roll out a policy in the ParallelEnv and write an animation (GIF, MP4, ...).

    :param scenario: bundled name, TOML path or Scenario.
    :param out: output file; the format follows the suffix (imageio).
    :param policy: ``"lyapunov"`` (the LbCS itself: residual mode, zero action),
        ``"zero"`` (zero action in ``action_mode``) or ``"random"``.
    :param duration: episode time limit [s].
    :param fps: frames per second of the animation; default real time / ``every``.
    :param every: keep every ``every``-th frame.
    :param seed: reset seed (random starts, random policy).
    :param action_mode: env action mode; default ``"residual"`` for the lyapunov
        policy, ``"acceleration"`` otherwise.
    :returns: summary dict (frames, steps, parked and failed agents, output path).
    """
    imageio = require("imageio.v2", "plot", "writing a rollout video")

    if policy not in ("lyapunov", "zero", "random"):
        raise ValueError(f"policy must be 'lyapunov', 'zero' or 'random', got {policy!r}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    if Path(out).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out: the file name must end in one of {VIDEO_SUFFIXES} (the format), got {str(out)!r}")
    mode = action_mode or ("residual" if policy == "lyapunov" else "acceleration")
    if policy == "lyapunov" and mode != "residual":
        raise ValueError("policy 'lyapunov' is the LbCS itself: it needs action_mode='residual'")
    env = parallel_env(scenario=scenario, action_mode=mode, time_limit=duration, render_mode="rgb_array")
    try:
        obs, infos = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        frames = [env.render()]
        steps = 0
        parked: list[str] = []
        failed: dict[str, str] = {}
        while env.agents:
            if policy == "random":
                actions = {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in env.agents}
            else:
                actions = {a: np.zeros(4, dtype=np.float32) for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            for a, info in infos.items():
                if term[a] and info["is_success"]:
                    parked.append(a)
                if info["violation"] >= 0:
                    failed[a] = VIOLATIONS[info["violation"]]
            if steps % every == 0 or not env.agents:
                frames.append(env.render())
        dt = env.config.dt
        rate = fps if fps is not None else 1.0 / (dt * every)
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.suffix.lower() == ".gif":
            imageio.mimsave(out, frames, duration=1000.0 / rate, loop=0)
        else:
            imageio.mimsave(out, frames, fps=rate)
    finally:
        env.close()
    return {
        "out": str(out),
        "frames": len(frames),
        "steps": steps,
        "time": steps * dt,
        "parked": parked,
        "failed": failed,
    }
