"""Where the robots of multi-robot episodes fail: per robot (bay), how its episodes end, when it
parks, and how many more would park with more time.

    python benchmarks/diagnose_robots.py lyapunov baselines/checkpoints/sac_shared_mix.zip \
        --suite random4 --episodes 50 --suite-seed 1 --time-limits 40 60 120

Diagnosis runs on validation starts (suite seed 1 by default), not on the held-out ones. For every
policy and robot it prints the share parked by each time limit (one rollout at the longest, the
park times read off it), the quartiles of the park times and the end modes at the benchmark's
60 s (or the nearest limit given), and the share of episodes in which every robot parked by each
limit. Alone (``--alone``), each robot also runs from its own column of the same starts with the
others removed (the suite ``random4[mm1]`` and so on): what the others' presence costs it.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from baselines.policies import make_policy
from mm_envs.envs.config import EnvConfig
from mm_envs.eval.rollout import episode_end_modes, run_episodes
from mm_envs.eval.suites import suite_scenario, suite_starts


def _report(name: str, suite: str, starts: np.ndarray, limits: list[float], policy, robot_names) -> None:
    longest = max(limits)
    ep = run_episodes(policy, suite, starts, record=0, time_limit=longest)
    dt = EnvConfig().dt
    park_t = np.where(ep.park_step >= 0, ep.park_step * dt, np.inf)  # (E, n) [s]
    bench = min(limits, key=lambda t: abs(t - 60.0))
    # the end modes at the benchmark's limit: rerun there, so that a robot still moving at 60 s counts
    ep60 = ep if bench == longest else run_episodes(policy, suite, starts, record=0, time_limit=bench)
    modes = episode_end_modes(ep60)
    head = " | ".join(f"<= {t:g} s" for t in limits)
    print(f"\n{name} on {suite} ({starts.shape[0]} episodes): robots parked by")
    print(f"| robot | {head} | park time q25 / q50 / q75 [s] | end modes at {bench:g} s |")
    print("|" + " --- |" * (len(limits) + 3))
    for i, robot in enumerate(robot_names):
        by = " | ".join(f"{np.mean(park_t[:, i] <= t):.0%}" for t in limits)
        done = park_t[np.isfinite(park_t[:, i]), i]
        q = " / ".join(f"{x:.1f}" for x in np.quantile(done, [0.25, 0.5, 0.75])) if done.size else "-"
        counts = Counter(m[i] for m in modes)
        print(f"| {robot} | {by} | {q} | {', '.join(f'{k} {v}' for k, v in counts.most_common())} |")
    every = " | ".join(f"{np.mean((park_t <= t).all(axis=1)):.0%}" for t in limits)
    print(f"| every robot | {every} | | |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policies", nargs="+", help="policies, as the benchmark takes them (NAME=SPEC to name one)")
    p.add_argument("--suite", default="random4", help="a random suite (default random4)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--suite-seed", type=int, default=1, help="default 1, the validation starts")
    p.add_argument("--time-limits", type=float, nargs="+", default=[40.0, 60.0, 120.0], metavar="SECONDS")
    p.add_argument("--alone", action="store_true", help="also each robot alone, from its column of the starts")
    args = p.parse_args()
    sc = suite_scenario(args.suite)
    starts = suite_starts(args.suite, args.episodes, args.suite_seed)
    for spec in args.policies:
        name, _, path = spec.rpartition("=") if "=" in spec else (spec, "", spec)
        policy = make_policy(path)
        _report(name, args.suite, starts, args.time_limits, policy, sc.robot_names)
        if args.alone:
            for i, robot in enumerate(sc.robot_names):
                alone = f"{args.suite}[{robot}]"
                _report(f"{name}, {robot} alone", alone, starts[:, i : i + 1], args.time_limits, policy, [robot])


if __name__ == "__main__":
    main()
