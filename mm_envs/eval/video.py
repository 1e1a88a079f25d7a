"""Rollout videos: a policy run in the ParallelEnv, written as an animation (``mm-envs render``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core._extras import require
from mm_envs.core.layout import VIOLATIONS
from mm_envs.envs.mm_parking_v0 import parallel_env
from mm_envs.scenario import Scenario
from mm_envs.viz import plotting

from .policy import Policy, PolicyLoader, RandomPolicy, ZeroPolicy, make_policy

__all__ = ["VIDEO_SUFFIXES", "render_rollout"]

# the animation formats imageio writes (MP4 and the other video formats need imageio-ffmpeg)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm", ".avi", ".mkv", ".mov")


def render_rollout(
    scenario: str | Path | Scenario,
    out: str | Path,
    *,
    policy: Policy | str = "lyapunov",
    duration: float = 60.0,
    fps: float | None = None,
    every: int = 1,
    seed: int | None = None,
    action_mode: str | None = None,
    compare: Sequence[Policy | str] = (),
    loaders: Sequence[PolicyLoader] = (),
) -> dict[str, Any]:
    """Roll out a policy in the ParallelEnv and write an animation (GIF, MP4, ...).

    :param scenario: bundled name, TOML path or Scenario.
    :param out: output file; the format follows the suffix (imageio).
    :param policy: a :class:`~mm_envs.eval.policy.Policy` (its ``joint`` policies are
        called on (1, n, D)), or a spec of :func:`~mm_envs.eval.policy.make_policy` (a name
        such as ``"lyapunov"``, ``"zero"``, ``"random"``, ``module:attr``, or a checkpoint
        that one of ``loaders`` builds).
    :param duration: episode time limit [s].
    :param fps: frames per second of the animation; default real time / ``every``.
    :param every: keep every ``every``-th frame.
    :param seed: reset seed (random starts; the random policy's seed, 0 if None).
    :param action_mode: the action mode of ``"zero"`` and ``"random"`` (default
        acceleration); any other policy's own mode must not be contradicted.
    :param compare: more policies run from the same start (the same ``seed``), drawn side
        by side with ``policy`` in one animation, each panel labelled with its name.
    :param loaders: checkpoint loaders of :func:`~mm_envs.eval.policy.make_policy`.
    :returns: summary dict (frames, steps, parked and failed agents, output path); with
        ``compare``, ``"panels"`` holds one such summary per policy.
    """
    imageio = require("imageio.v2", "plot", "writing a rollout video")

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    if Path(out).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out: the file name must end in one of {VIDEO_SUFFIXES} (the format), got {str(out)!r}")
    runs = [
        _rollout(scenario, _policy(p, seed, action_mode, loaders), duration, every, seed) for p in (policy, *compare)
    ]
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


def _policy(spec: Policy | str, seed: int | None, action_mode: str | None, loaders: Sequence[PolicyLoader]) -> Policy:
    """The policy of a panel (see :func:`render_rollout`)."""
    if spec == "zero" and action_mode is not None:
        return ZeroPolicy(action_mode=action_mode)
    if spec == "random" and action_mode is not None:
        return RandomPolicy(seed or 0, action_mode=action_mode)
    pol = make_policy(spec, seed=seed or 0, loaders=loaders)
    if action_mode is not None and action_mode != pol.action_mode:
        raise ValueError(
            f"policy {pol.name!r} acts in {pol.action_mode} mode; action_mode={action_mode!r} contradicts it"
        )
    return pol


def _rollout(
    scenario: str | Path | Scenario,
    policy: Policy,
    duration: float,
    every: int,
    seed: int | None,
) -> dict[str, Any]:
    """One episode of ``policy`` (see :func:`render_rollout`): its frames and summary."""
    policy.reset()
    env = parallel_env(
        scenario=scenario,
        action_mode=policy.action_mode,
        time_limit=duration,
        render_mode="rgb_array",
        **policy.env_kwargs,
    )
    try:
        obs, infos = env.reset(seed=seed)
        frames = [env.render()]
        steps = 0
        parked: list[str] = []
        failed: dict[str, str] = {}
        while env.agents:
            batch = np.stack([obs[a] for a in env.agents])
            raw = policy(batch[None])[0] if policy.joint else policy(batch)
            acts = np.asarray(raw, dtype=np.float32).reshape(len(env.agents), 4)
            obs, rew, term, trunc, infos = env.step({a: acts[k] for k, a in enumerate(env.agents)})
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
        "name": policy.name,
        "frames": frames,
        "steps": steps,
        "time": steps * dt,
        "dt": dt,
        "parked": parked,
        "failed": failed,
    }
