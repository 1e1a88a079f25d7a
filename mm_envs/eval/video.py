"""Rollout videos: a policy run in the ParallelEnv, written as an animation (``mm-envs render``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs._io import atomic_path, writable_parent
from mm_envs.core._extras import require
from mm_envs.core.layout import VIOLATIONS
from mm_envs.core.parking import Tolerances, end_modes
from mm_envs.envs.mm_parking_v1 import parallel_env
from mm_envs.scenario import Scenario
from mm_envs.viz import plotting

from .policy import Policy, PolicyLoader, RandomPolicy, ZeroPolicy, call_policy, make_policy

__all__ = ["VIDEO_SUFFIXES", "render_rollout"]

# the animation formats imageio writes (MP4 and the other video formats need imageio-ffmpeg)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm", ".avi", ".mkv", ".mov")
# seconds of wall time between two progress lines of a rollout
REPORT_EVERY_S = 5.0
# frame rates an animation may have: slower is a slide show, faster than GIF's 10 ms delays can hold
MIN_FPS, MAX_FPS = 0.1, 100.0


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
    progress: Callable[[str], None] | None = None,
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
    :param progress: called with a line of progress (the simulated time of each rollout, every
        few seconds of wall time, and the encoding); None: silent.
    :returns: summary dict (frames, steps, parked and failed agents, each agent's end mode
        as the last frame labels it, each agent's robot name in the scenario, output path); with
        ``compare``, ``"panels"`` holds one such summary per policy.
    """
    imageio = require("imageio.v2", "plot", "writing a rollout video")

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    if Path(out).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out: the file name must end in one of {VIDEO_SUFFIXES} (the format), got {str(out)!r}")
    if fps is not None and not (MIN_FPS <= fps <= MAX_FPS):
        raise ValueError(f"fps: at least {MIN_FPS:g} and at most {MAX_FPS:g} frames per second, got {fps!r}")
    out = Path(out)
    writable_parent(out, "out")  # before the rollouts: an unusable path must not cost the whole run
    pols = [_policy(p, seed, action_mode, loaders) for p in (policy, *compare)]
    say = progress if progress is not None else _silent
    runs = [_rollout(scenario, pol, duration, every, seed, say) for pol in pols]
    # the video's clock: the first panel's recorded interval; every panel shows, at each video
    # time, its latest frame recorded at or before it (panels of other dt play at the same speed)
    step = runs[0]["dt"] * every
    end = max(r["times"][-1] for r in runs)
    clock = np.arange(int(np.floor(end / step + 1e-9)) + 1) * step
    if compare:  # panels side by side, each under its label; shorter runs hold their last frame
        width = runs[0]["frames"][0].shape[1]
        banners = [plotting.text_banner(r["name"], width) for r in runs]
        picks = [np.searchsorted(np.asarray(r["times"]), clock + 1e-9, side="right") - 1 for r in runs]
        frames = [
            np.concatenate(
                [np.concatenate([b, r["frames"][pick[k]]]) for b, r, pick in zip(banners, runs, picks, strict=True)],
                axis=1,
            )
            for k in range(clock.size)
        ]
    else:
        frames = runs[0]["frames"]
    rate = fps if fps is not None else 1.0 / step
    if not (MIN_FPS <= rate <= MAX_FPS):
        raise ValueError(
            f"the real-time frame rate 1 / (dt x every) = {rate:g} is outside [{MIN_FPS:g}, {MAX_FPS:g}]; "
            "set fps (--fps) or every (--every)"
        )
    say(f"encoding {len(frames)} frames into {out}")
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            imageio.mimsave(tmp, frames, duration=1000.0 / rate, loop=0)
        else:
            # WebM holds VP8/VP9 only: the writer's default codec (H.264) gives an unreadable file
            codec = {"codec": "libvpx-vp9"} if out.suffix.lower() == ".webm" else {}
            imageio.mimsave(tmp, frames, fps=rate, **codec)
    keys = ("steps", "time", "parked", "failed", "end_modes", "robot_names")
    summaries = [{k: r[k] for k in ("name", *keys)} for r in runs]
    result = {
        "out": str(out),
        "frames": len(frames),
        **{k: summaries[0][k] for k in keys},
    }
    if compare:
        result["panels"] = summaries
    return result


def _silent(line: str) -> None:
    """No progress lines."""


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
    say: Callable[[str], None],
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
        times = [0.0]
        steps = 0
        next_report = time.monotonic() + REPORT_EVERY_S
        parked: list[str] = []
        failed: dict[str, str] = {}
        while env.agents:
            batch = np.stack([obs[a] for a in env.agents])
            raw = call_policy(policy, batch[None])[0] if policy.joint else call_policy(policy, batch)
            acts = np.asarray(raw, dtype=np.float32).reshape(len(env.agents), 4)
            obs, rew, term, trunc, infos = env.step({a: acts[k] for k, a in enumerate(env.agents)})
            steps += 1
            for a, info in infos.items():
                if term[a] and info["is_success"] and a not in parked:
                    parked.append(a)
                if info["violation"]:
                    failed[a] = VIOLATIONS[info["violation_family"]]
            if steps % every == 0 or not env.agents:
                frames.append(env.render())
                times.append(steps * env.config.dt)
            if time.monotonic() >= next_report or not env.agents:
                say(
                    f"render {policy.name}: {steps * env.config.dt:.1f} / {duration:g} s simulated, {len(frames)} frames"
                )
                next_report = time.monotonic() + REPORT_EVERY_S
        dt = env.config.dt
        # the last frame says how each robot ended (parked, or where it stopped and why),
        # the modes the benchmark reports (mm_envs.core.parking.end_modes)
        task, cfg = env.task, env.config
        tol = Tolerances(cfg.position_tolerance, cfg.angle_tolerance, cfg.speed_tolerance)
        modes = end_modes(task.scenario, task.state[:1], task.is_success[:1], task.violation[:1], tol)[0]
        names = [r.name for r in task.scenario.robots]
        labels = [f"{name}: {mode}" for name, mode in zip(names, modes, strict=True)]
        frames[-1] = plotting.render_frame(task.scenario, task.state[0], time=steps * dt, labels=labels)
    finally:
        env.close()
    return {
        "name": policy.name,
        "frames": frames,
        "times": times,
        "steps": steps,
        "time": steps * dt,
        "dt": dt,
        "parked": parked,
        "failed": failed,
        "end_modes": dict(zip(env.possible_agents, modes, strict=True)),
        # agent mm_<i> is robot i of the scenario: the names its file gives, which outputs show
        "robot_names": dict(zip(env.possible_agents, names, strict=True)),
    }
