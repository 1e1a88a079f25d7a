"""``mm-envs render SCENARIO``: roll out a policy in the environment and write an animation
(:func:`mm_envs.envs.rollout.render_rollout`); ``--compare`` draws more policies from the same start."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mm_envs.commands import EXIT_OK, CommandError
from mm_envs.commands.argtypes import add_deprecated, positive_float, positive_int, seed

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs render``.

    :param p: the parser to add them to.
    """
    p.add_argument("scenario", help="bundled scenario name, path to a TOML file, or a layout family (--layout-seed)")
    p.add_argument(
        "--policy",
        default="lyapunov",
        help="lyapunov (default), zero, random, or any policy the benchmark takes: lyapunov-wrapped, lyapunov-staged, "
        "lyapunov-routed, "
        "lyapunov-held, an SB3 checkpoint .zip, a TorchRL policy .pt, an RLlib checkpoint directory, a callable "
        "module:attr (rl / marl / ray extras); a checkpoint is unpickled, which can run code stored in it: load only "
        "files you trust",
    )
    p.add_argument(
        "--compare",
        nargs="+",
        default=(),
        metavar="POLICY",
        help="more policies from the same start, drawn side by side with --policy in one animation",
    )
    p.add_argument("--out", default="run.gif", help="output file (default: run.gif)")
    p.add_argument(
        "--time-limit", type=positive_float, default=60.0, metavar="S", help="episode time limit [s] (default: 60)"
    )
    add_deprecated(p, "--duration", "--time-limit", "time_limit", type=positive_float)
    p.add_argument("--every", type=positive_int, default=2, help="keep every k-th frame (default: 2)")
    p.add_argument("--fps", type=positive_float, default=None, help="animation frame rate (default: real time)")
    p.add_argument("--seed", type=seed, default=None, help="reset seed >= 0 (random starts, random policy)")
    p.add_argument("--action-mode", choices=("acceleration", "residual"), default=None, help="environment action mode")
    p.add_argument(
        "--layout-seed",
        type=seed,
        default=None,
        metavar="N",
        help="with a layout family as the scenario (layouts1, layouts2, layouts4, a family file): its layout N, of "
        "either split (default: a training layout drawn from --seed, as an env's reset draws it)",
    )


def run(args: argparse.Namespace) -> int:
    """Roll out and write the animation (:func:`mm_envs.eval.video.render_rollout`).

    :param args: the parsed flags.
    """
    from pathlib import Path

    from baselines.policies import CHECKPOINT_LOADERS
    from mm_envs.eval.video import VIDEO_SUFFIXES, render_rollout

    if Path(args.out).suffix.lower() not in VIDEO_SUFFIXES:
        raise CommandError(f"--out must end in one of {', '.join(VIDEO_SUFFIXES)} (the format), got {args.out!r}")
    scenario: Any = args.scenario
    if args.layout_seed is not None:  # the family's layout N, as a fixed scenario
        from mm_envs.core.generate import bundled_families, family_of

        family = family_of(args.scenario)
        if family is None:
            raise CommandError(
                f"--layout-seed {args.layout_seed}: {args.scenario!r} is not a layout family (one of "
                f"{bundled_families()} or a family file)"
            )
        scenario = family.scenario(args.layout_seed)
    policy = _policy("--policy", args.policy)
    compare = [_policy("--compare", p) for p in args.compare]
    try:
        res = render_rollout(
            scenario,
            args.out,
            policy=policy,
            compare=compare,
            duration=args.time_limit,
            fps=args.fps,
            every=args.every,
            seed=args.seed,
            action_mode=args.action_mode,
            loaders=CHECKPOINT_LOADERS,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
        )
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    for r in res.get("panels", [res]):
        name = r["robot_names"]  # the scenario's names of the robots, as the other commands print them
        failed = ", ".join(f"{name[a]} ({f})" for a, f in r["failed"].items()) or "none"
        # the others: where each stopped (or still drove) at the end, as the last frame shows
        rest = [f"{name[a]} ({m})" for a, m in r["end_modes"].items() if a not in r["parked"] and a not in r["failed"]]
        parked = ", ".join(name[a] for a in r["parked"]) or "none"
        label = f"{r['name']}: " if "panels" in res else ""
        print(
            f"{label}{r['steps']} steps ({r['time']:.2f} s); parked: {parked}; "
            f"failed: {failed}" + (f"; not parked: {', '.join(rest)}" if rest else "")
        )
    print(f"wrote {res['out']}: {res['frames']} frames")
    return EXIT_OK


def _policy(flag: str, spec: str) -> Any:
    """The policy of a ``--policy`` or ``--compare`` spec: a name of :mod:`mm_envs.eval.policy`
    as it is (``render_rollout`` builds it with the action mode), anything else through
    :func:`baselines.policies.make_policy`; a bad spec names its flag."""
    from baselines.policies import make_policy
    from mm_envs.eval.policy import POLICY_NAMES

    if spec in POLICY_NAMES:
        return spec
    try:
        return make_policy(spec)
    except (FileNotFoundError, ValueError) as exc:
        raise CommandError(f"{flag} {spec}: {exc}") from None
