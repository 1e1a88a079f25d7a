"""Soak run: random actions through every face, scenario and action mode, counting what breaks.

    python benchmarks/soak.py [--agent-steps N] [--seed S]

Runs uniform random actions in [-1, 1] over every bundled scenario and every action mode
(acceleration; residual; residual with the safety filter; residual with the speed guard),
through the PettingZoo ``ParallelEnv``, the batched vector env (``gym.make_vec``, 16
envs) and the batched multi-agent env (``batched_parallel_env``, 16 envs), with N
agent-steps split evenly over the configurations. A script, not a unit
test. It prints:

* the agent-steps run (one robot advanced by one control interval is one agent-step);
* NaN/inf counts in the observations, the rewards and the numeric infos;
* exceptions raised (an exception ends that configuration's run and is counted);
* how the robots' episodes ended: parked, truncated at the time limit, or a violation by
  family (``integration``: the integrator could not continue inside D(L));
* the resident set size (RSS) at the start and at the end.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import traceback
from collections import Counter
from typing import Any

import gymnasium as gym
import numpy as np

import mm_envs

MODES: dict[str, dict[str, Any]] = {
    "acceleration": {"action_mode": "acceleration"},
    "residual": {"action_mode": "residual"},
    "residual+safety_filter": {"action_mode": "residual", "safety_filter": True},
    "residual+speed_guard": {"action_mode": "residual", "speed_guard": 0.2},
}


def _rss_mb() -> float:
    """Current resident set size [MB] (Linux /proc; the peak from getrusage elsewhere)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _bad(a: Any) -> int:
    """Number of non-finite entries of a numeric value (0 for non-numeric ones)."""
    arr = np.asarray(a)
    return int((~np.isfinite(arr)).sum()) if arr.dtype.kind == "f" else 0


def soak_parallel(scenario: str, kw: dict[str, Any], budget: int, seed: int, stats: dict[str, Any]) -> int:
    """Random actions in the ParallelEnv until ``budget`` agent-steps; returns the steps run."""
    env = mm_envs.parallel_env(scenario=scenario, **kw)
    rng = np.random.default_rng(seed)
    done = 0
    episode = 0
    obs, infos = env.reset(seed=seed)
    while done < budget:
        if not env.agents:
            episode += 1
            obs, infos = env.reset(seed=seed + episode)
        acts = {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        done += len(acts)
        for a in acts:
            stats["nonfinite_obs"] += _bad(obs[a])
            stats["nonfinite_rewards"] += _bad(rew[a])
            stats["nonfinite_infos"] += sum(_bad(v) for k, v in infos[a].items() if k != "avoidance_minima")
            if term[a] or trunc[a]:
                info = infos[a]
                if info["is_success"]:
                    stats["ends"]["parked"] += 1
                elif info["violation"]:
                    stats["ends"][f"violation:{mm_envs.VIOLATIONS[info['violation_family']]}"] += 1
                elif trunc[a]:
                    stats["ends"]["truncated"] += 1
                else:
                    stats["ends"]["stopped (another robot failed)"] += 1
    env.close()
    return done


def soak_vector(scenario: str, kw: dict[str, Any], budget: int, seed: int, stats: dict[str, Any]) -> int:
    """Random actions in the vector env (16 envs) until ``budget`` agent-steps."""
    B = 16
    env = gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point", scenario=scenario, **kw)
    n = env.task.n
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    done = 0
    live = np.ones(B, dtype=bool)
    while done < budget:
        act = rng.uniform(-1.0, 1.0, (B, 4 * n)).astype(np.float32)
        obs, rew, term, trunc, infos = env.step(act)
        done += int(live.sum()) * n
        stats["nonfinite_obs"] += _bad(obs)
        stats["nonfinite_rewards"] += _bad(rew)
        stats["nonfinite_infos"] += sum(_bad(v) for k, v in infos.items() if k != "avoidance_minima")
        ended = (term | trunc) & live
        for b in np.flatnonzero(ended):
            parked = infos["parked"][b]
            viol = infos["violation_family"][b]
            for i in range(n):
                if parked[i]:
                    stats["ends"]["parked"] += 1
                elif viol >= 0:
                    stats["ends"][f"violation:{mm_envs.VIOLATIONS[viol]}"] += 1
                else:
                    stats["ends"]["truncated"] += 1
        live = ~ended  # NEXT_STEP autoreset: the next step of an ended env is its reset
    env.close()
    return done


def soak_batched(scenario: str, kw: dict[str, Any], budget: int, seed: int, stats: dict[str, Any]) -> int:
    """Random actions in the batched multi-agent env (16 envs) until ``budget`` agent-steps."""
    B = 16
    env = mm_envs.batched_parallel_env(B, scenario=scenario, **kw)
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    done = 0
    while done < budget:
        mask = env.agent_mask
        obs, rew, term, trunc, infos = env.step(rng.uniform(-1.0, 1.0, (B, env.n, 4)).astype(np.float32))
        done += int(mask.sum())  # NEXT_STEP: a row that resets on this step advances no robot
        stats["nonfinite_obs"] += _bad(obs)
        stats["nonfinite_rewards"] += _bad(rew)
        stats["nonfinite_infos"] += sum(_bad(v) for k, v in infos.items() if k != "avoidance_minima")
        ended = term | trunc  # every agent of an env, on its last step
        for b, i in zip(*np.nonzero(ended), strict=True):
            if infos["is_success"][b, i]:
                stats["ends"]["parked"] += 1
            elif infos["violation"][b, i]:
                stats["ends"][f"violation:{mm_envs.VIOLATIONS[infos['violation_family'][b, i]]}"] += 1
            elif trunc[b, i]:
                stats["ends"]["truncated"] += 1
            else:
                stats["ends"]["stopped (another robot failed)"] += 1
    env.close()
    return done


FACES = {"parallel": soak_parallel, "vector": soak_vector, "batched": soak_batched}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--agent-steps", type=int, default=200_000, help="agent-steps in all (default 200000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the actions and resets (default 0)")
    args = p.parse_args(argv)
    if args.agent_steps < 1:
        p.error(f"--agent-steps must be a positive integer, got {args.agent_steps}")
    configs = [(face, sc, mode) for face in FACES for sc in mm_envs.bundled_scenarios() for mode in MODES]
    share = max(1, args.agent_steps // len(configs))
    stats: dict[str, Any] = {"nonfinite_obs": 0, "nonfinite_rewards": 0, "nonfinite_infos": 0, "ends": Counter()}
    exceptions: list[str] = []
    rss0 = _rss_mb()
    t0 = time.time()
    total = 0
    for k, (face, sc, mode) in enumerate(configs):
        run = FACES[face]
        try:
            total += run(sc, MODES[mode], share, args.seed + 1000 * k, stats)
        except Exception:  # counted and shown: the point of a soak run
            exceptions.append(f"{face} {sc} {mode}: " + traceback.format_exc(limit=3).strip().splitlines()[-1])
    wall = time.time() - t0
    print(f"agent-steps: {total:,} over {len(configs)} configurations in {wall:.0f} s")
    print(
        f"non-finite values: observations {stats['nonfinite_obs']}, rewards {stats['nonfinite_rewards']}, "
        f"infos {stats['nonfinite_infos']}"
    )
    print(f"exceptions: {len(exceptions)}")
    for e in exceptions:
        print(f"  {e}")
    ends = stats["ends"]
    print(f"robot episode ends: {sum(ends.values()):,}")
    for key, count in sorted(ends.items(), key=lambda kv: -kv[1]):
        print(f"  {key:<36} {count:>9,}")
    print(f"RSS: {rss0:.0f} MB at the start, {_rss_mb():.0f} MB at the end")
    return 1 if exceptions else 0


if __name__ == "__main__":
    sys.exit(main())
