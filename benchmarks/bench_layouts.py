"""How often the LbCS parks every robot on generated layouts, from each layout's fixed start;
with ``--speed``, how fast a batched env of a layout family steps beside a fixed layout.

    python benchmarks/bench_layouts.py [--families layouts1 layouts2 layouts4] [--layouts 50] [--duration 60]
                                       [--split train|test|all] [--set KEY=VALUE ...]
    python benchmarks/bench_layouts.py --speed [--families layouts4] [--num-envs 1024] [--steps 8]
                                       [--episode-steps 100] [--rounds 6] [--fixed-layouts 3]

``--speed``: for each family, ``batched_parallel_env(num_envs, scenario=FAMILY)`` (a new layout
per env at every reset, drawn from the env's generator, generated one episode ahead in the
background) against the same env on ``--fixed-layouts`` fixed layouts of the family, one env
each (``family.scenario(seed)``: the same robot, obstacle and bay-line counts), all in residual
mode with small random residuals, next-step autoreset and episodes cut at ``--episode-steps``
(so that about num_envs / episode-steps envs reset per step), stepped side by side in
``--rounds`` alternating rounds (``--steps`` steps per fixed env, as many in all for the
family) after a warm-up that staggers the episodes, the order of the sides alternating. Prints
for each side the median over rounds of its env steps per second (the machines this runs on are
shared: a round of either side can be slowed by other load) with their range, env steps per CPU
second of the process (the background generation of the family's layouts included), the resets
per step and the integrator's right-hand-side evaluations per env step (a layout's own cost: its
geometry sets the step sizes), and the ratios family / fixed.

For each family (``mm_envs.load_family``), the first ``--layouts`` layout seeds of ``--split``
(``all``: 0, 1, 2, ...) are generated and simulated (``mm_envs.simulate``, ``--duration`` s);
a layout counts as parked when every robot is parked at the end. ``--set KEY=VALUE``
overrides one of the families' generator settings (``--set obstacles=3 --set facing=false``). Prints one line
per family: layouts parked, robots parked, integration failures, and the wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import tomllib

import mm_envs
from mm_envs.core.generate import LayoutFamily
from mm_envs.core.layout import ST_EVALS
from mm_envs.scenario import parse_layout_options


def measure(family: LayoutFamily, layouts: int, duration: float, split: str) -> dict[str, float]:
    seeds = list(range(layouts)) if split == "all" else family.seeds(split, layouts)
    parked_layouts = parked_robots = failed = 0
    t0 = time.perf_counter()
    for s in seeds:
        sc = family.scenario(s)
        try:
            tr = mm_envs.simulate(sc, duration)
        except mm_envs.IntegrationError:
            failed += 1
            continue
        final = tr.parked
        parked_layouts += int(final.all())
        parked_robots += int(final.sum())
    return {
        "layouts": len(seeds),
        "parked_layouts": parked_layouts,
        "robots": len(seeds) * family.robots,
        "parked_robots": parked_robots,
        "integration_failures": failed,
        "wall_time": time.perf_counter() - t0,
    }


def _speed_round(env, steps: int, rng) -> tuple[float, int, float]:
    """Seconds for ``steps`` steps of ``env`` with small random residuals, the resets seen, and
    the right-hand-side evaluations of the integrator (a layout's own cost: its geometry sets
    the step sizes), counted outside the timing."""
    B, n = env.num_envs, env.n
    actions = (0.2 * rng.uniform(-1.0, 1.0, (steps, B, n, 4))).astype(np.float32)
    stats = env.task.world.stats
    resets = 0
    evals = 0.0
    took = 0.0
    for k in range(steps):
        before = stats[:, ST_EVALS].copy()
        loaded = env._autoreset.copy()  # the envs this step resets (their counters start at 0)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(actions[k])
        took += time.perf_counter() - t0
        evals += float((stats[:, ST_EVALS] - np.where(loaded, 0.0, before)).sum())
        resets += int((term | trunc).any(axis=1).sum())
    return took, resets, evals


def speed(name: str, num_envs: int, steps: int, episode_steps: int, rounds: int, fixed_layouts: int) -> None:
    """Print the env steps per second of a batched family and of fixed layouts of it, side by side."""
    fam = mm_envs.load_family(name)
    kw = {"action_mode": "residual", "max_episode_steps": episode_steps, "num_envs": num_envs}
    # the fixed side: one env per fixed layout (the first training seeds), so that no single
    # layout's difficulty (its integrator steps) sets the comparison; the family side steps as
    # many env steps per round as all of them together
    fixed = [fam.scenario(s) for s in fam.seeds("train", fixed_layouts)]
    envs = {sc.name: mm_envs.batched_parallel_env(scenario=sc, **kw) for sc in fixed}
    envs[name] = mm_envs.batched_parallel_env(scenario=name, **kw)
    rng = np.random.default_rng(0)
    zero = np.zeros((num_envs, envs[name].n, 4), dtype=np.float32)
    for env in envs.values():
        env.reset(seed=0)
        # staggered episodes: env b restarts at warm-up step b mod episode_steps, so that from
        # then on about num_envs / episode_steps envs reset at every step, as in a long run
        for k in range(episode_steps):
            mask = np.arange(num_envs) % episode_steps == k
            if mask.any():
                env.reset(options={"reset_mask": mask})
            env.step(zero)
    sides = {"fixed": [sc.name for sc in fixed], "family": [name]}
    counts = {k: steps * (fixed_layouts if k == name else 1) for k in envs}
    # per round and side: wall seconds, CPU seconds (every thread of the process: the family's
    # background generation included), resets, evaluations; the order alternates per round
    rows: dict[str, list[tuple[float, float, int, float]]] = {side: [] for side in sides}
    order = list(sides)
    for r in range(rounds):
        for side in order if r % 2 == 0 else order[::-1]:
            wall = cpu = evals = 0.0
            resets = 0
            for key in sides[side]:
                c0 = time.process_time()
                dt, n_resets, e = _speed_round(envs[key], counts[key], rng)
                cpu += time.process_time() - c0
                wall, resets, evals = wall + dt, resets + n_resets, evals + e
            rows[side].append((wall, cpu, resets, evals))
    per_round = steps * fixed_layouts * num_envs  # env steps of one side in one round
    rate = {side: float(np.median([per_round / w for w, _, _, _ in rows[side]])) for side in sides}
    cpu_rate = {side: per_round * rounds / sum(c for _, c, _, _ in rows[side]) for side in sides}
    per_step = {side: sum(e for _, _, _, e in rows[side]) / (per_round * rounds) for side in sides}
    per_reset = {side: sum(n for _, _, n, _ in rows[side]) / (steps * fixed_layouts * rounds) for side in sides}
    spread = {
        side: (min(per_round / w for w, *_ in rows[side]), max(per_round / w for w, *_ in rows[side])) for side in sides
    }
    print(
        f"{name} speed, B = {num_envs}, residual, next-step autoreset, episodes <= {episode_steps} steps, "
        f"{rounds} rounds:\n"
        f"  fixed layouts {', '.join(sides['fixed'])}: {rate['fixed']:,.0f} env steps/s (median of rounds, "
        f"{spread['fixed'][0]:,.0f}-{spread['fixed'][1]:,.0f}), {cpu_rate['fixed']:,.0f} per CPU s, "
        f"{per_reset['fixed']:.1f} resets/step, {per_step['fixed']:.1f} rhs evaluations per env step\n"
        f"  family {name}: {rate['family']:,.0f} env steps/s (median of rounds, {spread['family'][0]:,.0f}-"
        f"{spread['family'][1]:,.0f}), {cpu_rate['family']:,.0f} per CPU s, {per_reset['family']:.1f} resets/step "
        f"(a new layout each), {per_step['family']:.1f} rhs evaluations per env step\n"
        f"  family / fixed = {rate['family'] / rate['fixed']:.3f} in env steps/s, "
        f"{cpu_rate['family'] / cpu_rate['fixed']:.3f} in env steps per CPU s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["layouts1", "layouts2", "layouts4"])
    ap.add_argument("--layouts", type=int, default=50)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--split", choices=("train", "test", "all"), default="all")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a generator setting (TOML value)")
    ap.add_argument("--speed", action="store_true", help="measure a batched family against a fixed layout")
    ap.add_argument("--num-envs", type=int, default=1024, help="--speed: batch size B")
    ap.add_argument("--steps", type=int, default=8, help="--speed: steps per round and fixed env")
    ap.add_argument("--episode-steps", type=int, default=100, help="--speed: the episodes' step limit")
    ap.add_argument("--rounds", type=int, default=6, help="--speed: alternating rounds")
    ap.add_argument("--fixed-layouts", type=int, default=3, help="--speed: fixed layouts (one env each)")
    args = ap.parse_args()
    if args.speed:
        for name in args.families if args.families != ap.get_default("families") else ["layouts4"]:
            speed(name, args.num_envs, args.steps, args.episode_steps, args.rounds, args.fixed_layouts)
        return
    extra = tomllib.loads("\n".join(args.set))
    for name in args.families:
        fam = mm_envs.load_family(name)
        if extra:
            opts = parse_layout_options({**dataclasses.asdict(fam.options), **extra})
            fam = dataclasses.replace(fam, options=opts)
        r = measure(fam, args.layouts, args.duration, args.split)
        print(
            f"{name} ({fam.options.robots} robots, {fam.options.obstacles} obstacles, {fam.options.bays} bays): "
            f"{r['parked_layouts']}/{r['layouts']} layouts parked, {r['parked_robots']}/{r['robots']} robots, "
            f"{r['integration_failures']} integration failures, {r['wall_time']:.0f} s"
        )


if __name__ == "__main__":
    main()
