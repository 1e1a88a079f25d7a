"""``mm-envs simulate SCENARIO``: the closed-loop LbCS (2.1) + (3.11) on a scenario, its per-robot
table, and with ``--out`` ``trajectory.npz``, ``summary.json`` and four PNG figures."""

from __future__ import annotations

import argparse
import sys

from . import EXIT_FAILED, EXIT_OK, CommandError
from .argtypes import add_deprecated, positive_float

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs simulate``.

    :param p: the parser to add them to.
    """
    p.add_argument(
        "scenario", metavar="SCENARIO", help="bundled scenario name (see 'mm-envs scenarios') or path to a .toml file"
    )
    p.add_argument(
        "--duration", type=positive_float, default=60.0, metavar="S", help="simulated time [s] (default: 60)"
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=0.05,
        metavar="S",
        help="sampling interval of the record [s] (default: 0.05)",
    )
    p.add_argument(
        "--out", metavar="DIR", default=None, help="write trajectory.npz, summary.json and the figures into DIR"
    )
    p.add_argument("--no-plots", action="store_true", help="with --out, skip the PNG figures")
    add_deprecated(p, "--no-plot", "--no-plots", "no_plots", flag=True)
    p.add_argument("--strict", action="store_true", help="exit with code 1 unless every robot parks")


def run(args: argparse.Namespace) -> int:
    import mm_envs
    from mm_envs.core.simulate import MAX_SAMPLES

    if args.dt > args.duration:
        raise CommandError(f"--dt ({args.dt:g} s) must not exceed --duration ({args.duration:g} s)")
    if args.duration / args.dt > MAX_SAMPLES + 0.5:
        raise CommandError(
            f"--duration / --dt = {args.duration:g} / {args.dt:g} gives {args.duration / args.dt:.3g} samples; "
            f"at most {MAX_SAMPLES:,} (raise --dt or shorten --duration)"
        )
    scenario = mm_envs.load_scenario(args.scenario)
    traj = mm_envs.simulate(scenario, duration=args.duration, dt=args.dt)
    report = (
        f"{scenario.name}: {scenario.n_robots} robots, {args.duration:g} s simulated, "
        f"sampled every {args.dt:g} s (from {scenario.source})\n{traj.table()}"
    )
    # write the files before printing, so that a closed stdout (| head) cannot lose them
    written = []
    try:
        if args.out is not None:
            written += traj.save(args.out)
            if not args.no_plots:
                try:
                    from mm_envs.viz import plotting

                    written += plotting.save_all(traj, args.out)
                except ImportError as exc:
                    raise CommandError(
                        f"cannot draw the figures ({exc}); install the plot extra: "
                        "pip install 'mm-envs[plot]', or pass --no-plot"
                    ) from None
    except OSError as exc:
        print(report)
        raise CommandError(f"cannot write the results into {args.out!r}: {exc}") from None
    except CommandError:
        print(report)
        for p in written:
            print(f"wrote {p}")
        raise
    print(report)
    for p in written:
        print(f"wrote {p}")
    if args.strict and not bool(traj.parked.all()):
        names = [r.name for r, ok in zip(scenario.robots, traj.parked, strict=True) if not ok]
        print(f"mm-envs: not parked: {', '.join(names)}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
