"""Rollout videos: a policy run in the ParallelEnv, written as an animation (``mm-envs render``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core._extras import require
from mm_envs.core.layout import VIOLATIONS
from mm_envs.scenario import Scenario
from mm_envs.viz import plotting

from .mm_parking_v0 import parallel_env

__all__ = ["VIDEO_SUFFIXES", "render_rollout"]

# the animation formats imageio writes (MP4 and the other video formats need imageio-ffmpeg)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm", ".avi", ".mkv", ".mov")


def render_rollout(
    scenario: str | Path | Scenario,
    out: str | Path,
    *,
    policy: Any = "lyapunov",
    duration: float = 60.0,
    fps: float | None = None,
    every: int = 1,
    seed: int | None = None,
    action_mode: str | None = None,
    compare: Sequence[Any] = (),
) -> dict[str, Any]:
    """Roll out a policy in the ParallelEnv and write an animation (GIF, MP4, ...).

    :param scenario: bundled name, TOML path or Scenario.
    :param out: output file; the format follows the suffix (imageio).
    :param policy: ``"lyapunov"`` (the LbCS itself: residual mode, zero action),
        ``"zero"`` (zero action in ``action_mode``), ``"random"``, or a policy object: a
        callable mapping the live agents' observations (k, D) to actions (k, 4), with the
        attributes ``action_mode`` and ``env_kwargs`` (the env options its actions need),
        ``name``, and optionally ``reset()`` and ``joint`` (a centralised policy of n robots,
        called on (1, n, D)); e.g. any :class:`baselines.policies.Policy`.
    :param duration: episode time limit [s].
    :param fps: frames per second of the animation; default real time / ``every``.
    :param every: keep every ``every``-th frame.
    :param seed: reset seed (random starts, random policy).
    :param action_mode: env action mode of a named policy; default ``"residual"`` for
        the lyapunov policy, ``"acceleration"`` otherwise.
    :param compare: more policies run from the same start (the same ``seed``), drawn side
        by side with ``policy`` in one animation, each panel labelled with its name.
    :returns: summary dict (frames, steps, parked and failed agents, output path); with
        ``compare``, ``"panels"`` holds one such summary per policy.
    """
    imageio = require("imageio.v2", "plot", "writing a rollout video")

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    if Path(out).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out: the file name must end in one of {VIDEO_SUFFIXES} (the format), got {str(out)!r}")
    runs = [_rollout(scenario, p, duration, every, seed, action_mode) for p in (policy, *compare)]
    if compare:  # panels side by side, each under its label; shorter runs hold their last frame
        length = max(len(r["frames"]) for r in runs)
        width = runs[0]["frames"][0].shape[1]
        banners = [plotting.text_banner(r["name"], width) for r in runs]
        frames = [
            np.concatenate(
                [
                    np.concatenate([b, r["frames"][min(k, len(r["frames"]) - 1)]])
                    for b, r in zip(banners, runs, strict=True)
                ],
                axis=1,
            )
            for k in range(length)
        ]
    else:
        frames = runs[0]["frames"]
    rate = fps if fps is not None else 1.0 / (runs[0]["dt"] * every)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        imageio.mimsave(out, frames, duration=1000.0 / rate, loop=0)
    else:
        imageio.mimsave(out, frames, fps=rate)
    summaries = [{k: r[k] for k in ("name", "steps", "time", "parked", "failed")} for r in runs]
    result = {
        "out": str(out),
        "frames": len(frames),
        **{k: summaries[0][k] for k in ("steps", "time", "parked", "failed")},
    }
    if compare:
        result["panels"] = summaries
    return result


def _rollout(
    scenario: str | Path | Scenario,
    policy: Any,
    duration: float,
    every: int,
    seed: int | None,
    action_mode: str | None,
) -> dict[str, Any]:
    """One episode of ``policy`` (see :func:`render_rollout`): its frames and summary."""
    if isinstance(policy, str):
        if policy not in ("lyapunov", "zero", "random"):
            raise ValueError(f"policy must be 'lyapunov', 'zero', 'random' or a policy object, got {policy!r}")
        name, act_fn, env_kwargs = policy, None, {}
        mode = action_mode or ("residual" if policy == "lyapunov" else "acceleration")
        if policy == "lyapunov" and mode != "residual":
            raise ValueError("policy 'lyapunov' is the LbCS itself: it needs action_mode='residual'")
    else:
        if not callable(policy):
            raise ValueError(f"policy must be a name or a callable policy object, got {policy!r}")
        name = str(getattr(policy, "name", type(policy).__name__))
        act_fn, env_kwargs = policy, dict(getattr(policy, "env_kwargs", {}) or {})
        mode = str(getattr(policy, "action_mode", "residual"))
        if action_mode is not None and action_mode != mode:
            raise ValueError(f"policy {name!r} acts in {mode} mode; action_mode={action_mode!r} contradicts it")
        if callable(getattr(policy, "reset", None)):
            policy.reset()
    joint = getattr(act_fn, "joint", None)
    env = parallel_env(scenario=scenario, action_mode=mode, time_limit=duration, render_mode="rgb_array", **env_kwargs)
    try:
        obs, infos = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        frames = [env.render()]
        steps = 0
        parked: list[str] = []
        failed: dict[str, str] = {}
        while env.agents:
            if act_fn is not None:
                batch = np.stack([obs[a] for a in env.agents])
                raw = act_fn(batch[None])[0] if joint else act_fn(batch)
                acts = np.asarray(raw, dtype=np.float32).reshape(len(env.agents), 4)
                actions = {a: acts[k] for k, a in enumerate(env.agents)}
            elif policy == "random":
                actions = {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in env.agents}
            else:
                actions = {a: np.zeros(4, dtype=np.float32) for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            for a, info in infos.items():
                if term[a] and info["is_success"] and a not in parked:
                    parked.append(a)
                if info["violation"] >= 0:
                    failed[a] = VIOLATIONS[info["violation"]]
            if steps % every == 0 or not env.agents:
                frames.append(env.render())
        dt = env.config.dt
    finally:
        env.close()
    return {
        "name": name,
        "frames": frames,
        "steps": steps,
        "time": steps * dt,
        "dt": dt,
        "parked": parked,
        "failed": failed,
    }
