"""Command-line interface: ``mm-envs <command> ...`` (also ``python -m mm_envs``).

Commands:

* ``mm-envs simulate SCENARIO [--duration S] [--dt S] [--out DIR] [--no-plot]``: run the
  closed-loop LbCS, print the per-robot table, and with ``--out`` write
  ``trajectory.npz``, ``summary.json`` and four PNG figures.
* ``mm-envs scenarios``: list the bundled scenarios.
* ``mm-envs render SCENARIO [--policy P] [--compare P2 ...] [--out run.gif]``: roll out a
  policy in the environment and write an animation.
* ``mm-envs results DIR... [--into FILE]``: merge benchmark runs into one leaderboard;
  ``mm-envs plot-training RUN...``: learning curves (:mod:`baselines.results`).
* ``mm-envs roa SCENARIO [--robot R] [--policy P] [--vs B] [--grid N] [--headings K]``:
  region-of-attraction maps (:mod:`baselines.roa`).
* ``mm-envs train [--algo ppo|sac] [--env ID] [--residual/--no-residual] ...``: train an
  SB3 policy (:mod:`baselines.train`; needs the ``rl`` extra); ``--backend benchmarl
  --algo masac|mappo --scenario S``: a centralised-critic MARL policy (the ``marl`` extra);
  ``--backend rllib``: RLlib on Ray (the ``ray`` extra); ``--from RUN_DIR``: repeat a run.
* ``mm-envs benchmark [POLICY ...] [--episodes N] [--seed S] [--out DIR]``: evaluate
  policies against the Lyapunov controller (:mod:`baselines.benchmark`).

Exit codes: 0 success, 1 a simulation that ran but left some robot unparked (only with
``simulate --strict``), 2 a usage or input error (bad scenario, failed integration,
unwritable output), reported as one message on stderr without a traceback.

Adding a command: write ``_add_<name>(subparsers)`` that creates its subparser and sets
``func`` (a callable ``(args) -> int``) with ``set_defaults``, then append it to
:data:`COMMANDS`. ``func`` may raise :class:`CommandError` (or any of the errors in
:func:`_user_errors`) to fail with exit code 2. Only ``argparse`` is imported at module
level so that ``--help`` stays fast; import the package inside ``func``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["COMMANDS", "CommandError", "build_parser", "main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


class CommandError(Exception):
    """An error to report as one line on stderr with exit code 2."""


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return v


# --------------------------------------------------------------------------- simulate


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the closed-loop Lyapunov controller on a scenario",
        description="Run the closed-loop LbCS (2.1) + (3.11) on a scenario and print the per-robot summary.",
    )
    p.add_argument(
        "scenario", metavar="SCENARIO", help="bundled scenario name (see 'mm-envs scenarios') or path to a .toml file"
    )
    p.add_argument(
        "--duration", type=_positive_float, default=60.0, metavar="S", help="simulated time [s] (default: 60)"
    )
    p.add_argument(
        "--dt",
        type=_positive_float,
        default=0.05,
        metavar="S",
        help="sampling interval of the record [s] (default: 0.05)",
    )
    p.add_argument(
        "--out", metavar="DIR", default=None, help="write trajectory.npz, summary.json and the figures into DIR"
    )
    p.add_argument("--no-plot", action="store_true", help="with --out, skip the PNG figures")
    p.add_argument("--strict", action="store_true", help="exit with code 1 unless every robot parks")
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args: argparse.Namespace) -> int:
    import mm_envs

    from .core.simulate import MAX_SAMPLES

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
            if not args.no_plot:
                try:
                    from .viz import plotting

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


# --------------------------------------------------------------------------- scenarios


def _add_scenarios(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "scenarios", help="list the bundled scenarios", description="List the scenarios bundled with the package."
    )
    p.add_argument("-v", "--verbose", action="store_true", help="also print each scenario's robots and description")
    p.set_defaults(func=_cmd_scenarios)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    import mm_envs

    for name in mm_envs.bundled_scenarios():
        if args.verbose:
            sc = mm_envs.load_scenario(name)
            print(
                f"{name}: {sc.n_robots} robots ({', '.join(sc.robot_names)}), {len(sc.obstacles)} obstacles; {sc.description}"
            )
        else:
            print(name)
    return EXIT_OK


# --------------------------------------------------------------------------- render


def _add_render(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render",
        help="roll out a policy in the environment and write an animation",
        description="Roll out a policy in the PettingZoo environment (mm_envs.parallel_env) and write an animation "
        "(GIF, or MP4 with imageio-ffmpeg). Policy 'lyapunov' is the LbCS itself (residual mode, zero action).",
    )
    p.add_argument("scenario", help="bundled scenario name or path to a TOML file")
    p.add_argument(
        "--policy",
        default="lyapunov",
        help="lyapunov (default), zero, random, or any policy the benchmark takes: lyapunov-wrapped, "
        "lyapunov-held, an SB3 checkpoint .zip, a TorchRL policy .pt, an RLlib checkpoint directory, a callable "
        "module:attr (rl / marl / ray extras)",
    )
    p.add_argument(
        "--compare",
        nargs="+",
        default=(),
        metavar="POLICY",
        help="more policies from the same start, drawn side by side with --policy in one animation",
    )
    p.add_argument("--out", default="run.gif", help="output file (default: run.gif)")
    p.add_argument("--duration", type=_positive_float, default=60.0, help="episode time limit [s] (default: 60)")
    p.add_argument("--every", type=int, default=2, help="keep every k-th frame (default: 2)")
    p.add_argument("--fps", type=_positive_float, default=None, help="animation frame rate (default: real time)")
    p.add_argument("--seed", type=_seed, default=None, help="reset seed >= 0 (random starts, random policy)")
    p.add_argument("--action-mode", choices=("acceleration", "residual"), default=None, help="environment action mode")
    p.set_defaults(func=_cmd_render)


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .eval.video import VIDEO_SUFFIXES, render_rollout

    if args.every < 1:
        raise CommandError(f"--every must be a positive integer, got {args.every}")
    if Path(args.out).suffix.lower() not in VIDEO_SUFFIXES:
        raise CommandError(f"--out must end in one of {', '.join(VIDEO_SUFFIXES)} (the format), got {args.out!r}")
    try:
        policy = _render_policy(args.policy)
        compare = [_render_policy(p) for p in args.compare]
        res = render_rollout(
            args.scenario,
            args.out,
            policy=policy,
            compare=compare,
            duration=args.duration,
            fps=args.fps,
            every=args.every,
            seed=args.seed,
            action_mode=args.action_mode,
        )
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    for r in res.get("panels", [res]):
        failed = ", ".join(f"{a} ({f})" for a, f in r["failed"].items()) or "none"
        label = f"{r['name']}: " if "panels" in res else ""
        print(
            f"{label}{r['steps']} steps ({r['time']:.2f} s); parked: {', '.join(r['parked']) or 'none'}; failed: {failed}"
        )
    print(f"wrote {res['out']}: {res['frames']} frames")
    return EXIT_OK


def _render_policy(spec: str) -> Any:
    """A policy of ``mm-envs render``: the names of :mod:`mm_envs.eval.policy` as they are
    (``render_rollout`` builds them), anything else through the benchmark's
    :func:`baselines.policies.make_policy`."""
    from .eval.policy import POLICY_NAMES

    if spec in POLICY_NAMES:
        return spec
    import importlib

    try:  # the baselines package needs the rl extra for checkpoints, nothing for names
        policies = importlib.import_module("baselines.policies")
    except ImportError as exc:
        raise CommandError(f"--policy {spec}: {exc}") from None
    try:
        return policies.make_policy(spec)
    except (FileNotFoundError, ValueError) as exc:
        raise CommandError(f"--policy {spec}: {exc}") from None


# --------------------------------------------------------------------------- train / benchmark


def _add_baselines_command(
    sub: argparse._SubParsersAction,
    name: str,
    help: str,
    description: str,
    module_name: str | None = None,
    add: str = "add_arguments",
    run: str = "run",
) -> None:
    """Subcommand ``name`` backed by ``baselines.<module_name or name>``: its ``add`` and
    ``run`` functions (imported when the command runs, so the core CLI never needs the
    ``rl`` extra)."""
    import importlib

    module = importlib.import_module(f"baselines.{module_name or name}")
    p = sub.add_parser(name, help=help, description=description)
    getattr(module, add)(p)

    def cmd(args: argparse.Namespace) -> int:
        try:
            return getattr(module, run)(args)
        except (KeyError, ValueError) as exc:
            raise CommandError(str(exc)) from None

    p.set_defaults(func=cmd)


def _add_train(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "train",
        help="train an SB3 PPO/SAC, a BenchMARL MASAC/MAPPO or an RLlib PPO/APPO/SAC policy (residual on the "
        "Lyapunov controller by default)",
        description="Train a stable-baselines3 PPO or SAC policy on MMParkingRandom-v0, MMParking-v0 or the multi-agent "
        "mm_parking_v0 (one shared policy; 'rl' extra), with --backend benchmarl a MASAC or MAPPO policy with a "
        "centralised critic on a BenchMARL task ('marl' extra), or with --backend rllib an RLlib PPO, APPO or SAC "
        "module shared by every robot, on a local Ray instance or a cluster ('ray' extra); hyperparameters from "
        "baselines/hyperparams/<algo>.yml (rllib_<algo>.yml). --from RUN_DIR repeats a run from its run_spec.json.",
        module_name="train.cli",
    )


def _add_benchmark(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "benchmark",
        help="evaluate policies against the Lyapunov controller on a fixed seeded suite",
        description="Evaluate policies (lyapunov, zero, random, checkpoints) on scenario1, scenario2 and random starts "
        "of 1, 2 and 4 robots; writes benchmark.json, benchmark.md and plots.",
    )


def _add_results(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "results",
        help="merge benchmark runs into one leaderboard (Markdown and a figure)",
        description="Merge the benchmark.json of several runs into one leaderboard: OUT/leaderboard.md and "
        "OUT/leaderboard.png; --into FILE rewrites the generated section of FILE (docs/results.md).",
    )


def _add_plot_training(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "plot-training",
        help="learning curves of training runs (validation success against agent steps)",
        description="Draw the validation success of training runs (their evaluations.json) against agent steps, "
        "one line per run, seeds of one configuration (NAME_s0, NAME_s1, ...) in one colour.",
        module_name="results",
        add="add_plot_arguments",
        run="run_plot",
    )


def _add_roa(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "roa",
        help="region-of-attraction map of a policy: which starts on a grid of positions and headings park",
        description="Map from which starts a policy parks: a grid of one robot's platform positions x headings, the "
        "others at the scenario's start; writes roa.npz, roa.json and PNG maps (--vs B: the difference map).",
    )


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    _add_baselines_command(
        sub,
        "sweep",
        help="a grid of seeds x hyperparameters, each trial a training run on Ray Tune, then a seed-aggregated benchmark",
        description="Run a sweep file (baselines/sweeps/): every seed x grid point is one Ray Tune trial of the "
        "package's training function (sb3, benchmarl or rllib backend, with its time limit); then every trial's best model is "
        "benchmarked and the seeds aggregated ('ray' extra). --address joins a running Ray cluster.",
    )


# --------------------------------------------------------------------------- parser and entry point

#: Functions that each add one subcommand to the parser; extend to add commands.
COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    _add_simulate,
    _add_scenarios,
    _add_render,
    _add_train,
    _add_benchmark,
    _add_results,
    _add_plot_training,
    _add_roa,
    _add_sweep,
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="mm-envs",
        description="Multiple 2-link mobile manipulators parking under a Lyapunov-based controller.",
    )
    parser.add_argument("--version", action="store_true", help="print the package version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that are the user's input problem: one message, exit code 2."""
    from .core._extras import MissingExtraError
    from .core.integrator import IntegrationError
    from .scenario import ScenarioError

    return (CommandError, ScenarioError, IntegrationError, MissingExtraError, OSError)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    :param argv: arguments without the program name; default ``sys.argv[1:]``.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from importlib.metadata import PackageNotFoundError, version

        try:
            print(f"mm-envs {version('mm-envs')}")
        except PackageNotFoundError:
            print("mm-envs (not installed)")
        return EXIT_OK
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except BrokenPipeError:
        # stdout closed early (e.g. "| head"): stop quietly, as Unix tools do
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("mm-envs: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if isinstance(exc, _user_errors()):
            print(f"mm-envs {args.command}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        raise


if __name__ == "__main__":
    sys.exit(main())
