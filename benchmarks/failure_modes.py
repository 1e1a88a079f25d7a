"""How episodes end, by failure mode, for the LbCS and any other policy.

    python benchmarks/failure_modes.py                      # the LbCS on random1, suite seed 0
    python benchmarks/failure_modes.py lyapunov baselines/checkpoints/sac_residual_random1.zip --seed 1 --episodes 60

Runs each policy on the benchmark's random-start suite of one scenario
(:func:`baselines.benchmark.suite_starts`, the same starts as ``python -m
baselines.benchmark``) and sorts every robot's end into one mode, the first that applies:

* ``parked``: reached the parking posture;
* ``violation:<family>``: entered an avoidance region (or ``integration``);
* ``at target, posture off``: stopped with the end effector within 2x the position
  tolerance of its target, some angle or rate outside its tolerance;
* ``heading wound``: the platform heading th1 ends more than pi from its prescribed p3
  (unwrapped): L of (3.12) penalises (th1 - p3)^2 unwrapped, so the LbCS tries to unwind
  a full turn that the parking check (wrapped angles) does not need;
* ``behind a bay wall``: the end effector ends on the outer side of one of its bay lines,
  within the line's extent (where L has a local minimum);
* ``elsewhere``: anything else (typically still moving at the time limit).

Prints a table of counts per policy and the pairs (LbCS mode -> policy mode) when the
first policy is ``lyapunov``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from anywhere in the repository

from baselines.benchmark import suite_starts  # noqa: E402
from baselines.policies import make_policy  # noqa: E402
from mm_envs.envs.config import EnvConfig  # noqa: E402
from mm_envs.envs.task import VIOLATIONS, ParkingTask  # noqa: E402

MODES = ("parked", "at target, posture off", "heading wound", "behind a bay wall", "elsewhere")


def behind_bay_wall(p: np.ndarray, target: np.ndarray, bay: tuple[tuple[float, float, float, float], ...]) -> bool:
    """The point ``p`` lies on the other side of a bay line than the target, within the
    line's extent.

    :param p: end-effector position (2,) [m].
    :param target: its target (2,) [m].
    :param bay: the robot's bay segments [a1, b1, a2, b2] [m].
    """
    for a1, b1, a2, b2 in bay:
        d = np.array([a2 - a1, b2 - b1])
        ll = float(d @ d)
        if ll == 0.0:
            continue
        t = float((p - (a1, b1)) @ d) / ll
        side_p = d[0] * (p[1] - b1) - d[1] * (p[0] - a1)
        side_t = d[0] * (target[1] - b1) - d[1] * (target[0] - a1)
        if 0.0 <= t <= 1.0 and side_p * side_t < 0.0:
            return True
    return False


def classify(policy_spec: str, scenario: str, starts: np.ndarray, time_limit: float) -> list[str]:
    """The end mode of every robot of every episode (episode-major).

    :param policy_spec: a policy name or checkpoint (:func:`baselines.policies.make_policy`).
    :param scenario: bundled scenario name.
    :param starts: start states (E, n, 9).
    :param time_limit: episode length [s].
    """
    pol = make_policy(policy_spec)
    cfg = EnvConfig(
        scenario=scenario,
        action_mode=pol.action_mode,
        random_start=False,
        time_limit=time_limit,
        **pol.env_kwargs,
    )
    E = starts.shape[0]
    task = ParkingTask(cfg, E)
    out = task.reset(None, starts)
    pol.reset()
    actions = np.zeros((E, task.n, 4))
    while task.active.any():
        act = task.active.copy()
        actions[:] = 0.0
        actions[act] = pol(out.obs[act])
        out = task.step(actions)
    sc = task.scenario
    tgt = sc.target_state()
    x = task.world.state
    modes = []
    for k in range(E):
        for i, robot in enumerate(sc.robots):
            if task.is_success[k, i]:
                modes.append("parked")
            elif task.violation[k, i] >= 0:
                modes.append(f"violation:{VIOLATIONS[task.violation[k, i]]}")
            elif math.hypot(*(x[k, i, :2] - tgt[i, :2])) <= 2.0 * cfg.position_tolerance:
                modes.append("at target, posture off")
            elif abs(x[k, i, 2] - tgt[i, 2]) > math.pi:
                modes.append("heading wound")
            elif behind_bay_wall(x[k, i, :2], tgt[i, :2], robot.bay):
                modes.append("behind a bay wall")
            else:
                modes.append("elsewhere")
    return modes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policies", nargs="*", default=["lyapunov"], help="policy names or checkpoints (default lyapunov)")
    p.add_argument("--scenario", default="random1", help="random-start scenario (default random1)")
    p.add_argument("--episodes", type=int, default=100, help="random starts (default 100)")
    p.add_argument("--seed", type=int, default=0, help="suite seed (default 0, the benchmark's)")
    p.add_argument("--time-limit", type=float, default=60.0, help="episode length [s] (default 60, the benchmark's)")
    args = p.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit(f"--episodes must be positive, got {args.episodes}")
    starts = suite_starts(args.scenario, args.episodes, args.seed)
    results = {spec: classify(spec, args.scenario, starts, args.time_limit) for spec in args.policies}
    total = len(next(iter(results.values())))
    keys = list(MODES) + sorted({m for r in results.values() for m in r if m not in MODES})
    print(f"{args.scenario}, suite seed {args.seed}, {args.episodes} starts, {total} robot-episodes")
    print(f"{'mode':<28}" + "".join(f"{Path(s).stem[:24]:>26}" for s in results))
    for key in keys:
        print(f"{key:<28}" + "".join(f"{Counter(r)[key]:>26}" for r in results.values()))
    specs = list(results)
    if specs[0] == "lyapunov":
        for spec in specs[1:]:
            pairs = Counter(zip(results["lyapunov"], results[spec], strict=True))
            print(f"\nlyapunov -> {Path(spec).stem}:")
            for (a, b), c in sorted(pairs.items(), key=lambda kv: -kv[1]):
                print(f"  {a:<26} -> {b:<26} {c}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
