"""RLlib multi-agent PPO sampling throughput on random2 with 1 and with N env runners.

    python benchmarks/bench_rllib.py [--runners 1 2] [--envs-per-runner 8] [--steps 8000] [--repeats 3]

The configuration of ``mm-envs train --backend rllib --algo ppo`` (baselines/hyperparams/
rllib_ppo.yml: residual mode, K = 3 neighbour slots, one module shared by both robots),
on a local Ray instance of this machine's CPUs. For each runner count it builds the
algorithm, warms up (one training iteration: kernel loading, torch), then times
``--repeats`` rounds in which every env runner samples ``--steps`` env steps at once
(``EnvRunnerGroup.foreach_env_runner``, the runners in parallel, the learner idle) and
prints the env steps and agent steps per second of the round (best and median), the
scaling efficiency against one runner (throughput / (runners x one runner's)), and one
PPO training iteration's learner time per env step (``timers/learner_update_timer`` of the
second, warm, iteration: 10 epochs over the batch), the figure that bounds a cluster with
many runners and one learner.
"""

from __future__ import annotations

import argparse
import statistics
import time

import ray

from baselines.train.rllib import build_config, load_hyperparams


def measure(runners: int, envs: int, steps: int, repeats: int) -> dict[str, float]:
    hp = load_hyperparams("ppo")
    env_config = {**hp["env_config"], "scenario": "random2"}
    config = build_config(
        "ppo",
        env_config,
        {"num_env_runners": runners, "num_envs_per_env_runner": envs},
        hp["training"],
        hp["model"],
        seed=0,
    )
    algo = config.build_algo()
    try:
        algo.train()  # warm-up: every runner steps its envs, the learner updates once
        t0 = time.perf_counter()
        result = algo.train()  # a warm iteration: its learner update is timed
        iteration_s = time.perf_counter() - t0
        learner_s = float(result["timers"]["learner_update_timer"])
        batch = int(hp["training"]["train_batch_size_per_learner"])
        group = algo.env_runner_group
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            episodes = group.foreach_env_runner(lambda r: r.sample(num_timesteps=steps), local_env_runner=False)
            dt = time.perf_counter() - t0
            sampled = sum(sum(e.env_steps() for e in eps) for eps in episodes)
            rates.append(sampled / dt)
        return {
            "iteration_s": iteration_s,
            "best": max(rates),
            "median": statistics.median(rates),
            "learner_s_per_env_step": learner_s / batch,
        }
    finally:
        algo.stop()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runners", type=int, nargs="+", default=[1, 2])
    p.add_argument("--envs-per-runner", type=int, default=8)
    p.add_argument("--steps", type=int, default=8000, help="env steps per runner per round")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    ray.init(num_cpus=max(args.runners), include_dashboard=False, log_to_driver=False)
    try:
        res = {n: measure(n, args.envs_per_runner, args.steps, args.repeats) for n in args.runners}
    finally:
        ray.shutdown()
    one = res[args.runners[0]]["best"] / args.runners[0]
    batch = load_hyperparams("ppo")["training"]["train_batch_size_per_learner"]
    print(
        f"RLlib PPO sampling, random2 (2 robots), {args.envs_per_runner} envs per runner, {args.steps} env steps each:"
    )
    for n, r in res.items():
        print(
            f"  {n} env runner(s): {r['best']:.0f} env steps/s best, {r['median']:.0f} median "
            f"({2 * r['best']:.0f} agent steps/s); scaling efficiency {r['best'] / (n * one):.2f}; "
            f"learner {1e6 * r['learner_s_per_env_step']:.0f} us per env step "
            f"({1 / r['learner_s_per_env_step']:.0f} env steps/s); a training iteration "
            f"({batch} env steps) {r['iteration_s']:.1f} s"
        )
    learner = min(r["learner_s_per_env_step"] for r in res.values())
    for cores in (64,):
        sampled = (cores - 1) * one
        print(
            f"  estimate, {cores} cores ({cores - 1} runners, one learner CPU): sampling {sampled:.0f} env steps/s; "
            f"one CPU learner {1 / learner:.0f} env steps/s -> bound by "
            f"{'the learner' if 1 / learner < sampled else 'sampling'}"
        )


if __name__ == "__main__":
    main()
