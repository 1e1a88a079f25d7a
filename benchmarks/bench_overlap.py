"""Env collection beside torch learning: two threads against one, side by side.

    python benchmarks/bench_overlap.py [--scenario random4] [--num-envs 64] [--steps 32]
        [--iterations 12] [--updates N] [--batch 512] [--rounds 3] [--quick]

The work of an off-policy iteration, done ``--iterations`` times:

* collection: ``--steps`` batch steps of ``mm_envs.batched_parallel_env`` (residual mode,
  the training presets' ``integrator_rtol=1e-4``, B = ``--num-envs``), the actions from a
  torch actor (an MLP 2 x 256, fixed) on every agent's observation;
* learning: ``--updates`` Adam steps of another MLP 2 x 256 (observation and action ->
  reward, mean squared error) on minibatches of ``--batch`` transitions of the latest
  rollout. Without ``--updates`` the count is calibrated so that learning takes as long as
  collection (where an overlap gains most).

One thread: collect, then learn, in turn (:func:`mm_envs.envs.collect_rollout`). Two threads:
:class:`mm_envs.envs.ThreadedCollector` collects rollout k + 1 while the calling thread
learns on rollout k (the env kernels and torch's operators release the GIL). Both with
``torch.set_num_threads(1)`` and single-threaded kernels, in interleaved rounds; each figure
is the best of the rounds. Prints both wall times, the cores kept busy (the process's CPU
time over the wall time: above 1 only if the threads ran at once), the speed-up and the
bound (collection + learning) / max(collection, learning).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import mm_envs
from mm_envs.envs import ThreadedCollector, collect_rollout


def mlp(inputs: int, outputs: int) -> torch.nn.Sequential:
    return torch.nn.Sequential(
        torch.nn.Linear(inputs, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, outputs),
    )


class Learner:
    """Adam steps of an MLP on minibatches of the latest rollout's transitions."""

    def __init__(self, obs_dim: int, batch: int, seed: int = 0) -> None:
        torch.manual_seed(seed)
        self.net = mlp(obs_dim + 4, 1)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=3e-4)
        self.batch = batch
        self.rng = np.random.default_rng(seed)

    def train(self, rollout: mm_envs.envs.Rollout, updates: int) -> float:
        valid = rollout.mask
        x = torch.from_numpy(np.concatenate([rollout.obs[valid], rollout.actions[valid]], axis=1))
        y = torch.from_numpy(rollout.rewards[valid].astype(np.float32))[:, None]
        loss = torch.zeros(())
        for _ in range(updates):
            idx = torch.from_numpy(self.rng.integers(0, x.shape[0], self.batch))
            loss = torch.nn.functional.mse_loss(self.net(x[idx]), y[idx])
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
        return float(loss.detach())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="random4")
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=32, help="batch steps per rollout")
    ap.add_argument("--iterations", type=int, default=12, help="rollouts per measurement")
    ap.add_argument("--updates", type=int, default=None, help="Adam steps per rollout (default: calibrated)")
    ap.add_argument("--batch", type=int, default=512, help="minibatch size")
    ap.add_argument("--rounds", type=int, default=3, help="measured rounds of each way (best of them)")
    ap.add_argument("--quick", action="store_true", help="2 rounds of 6 iterations")
    args = ap.parse_args()
    rounds, iterations = (2, 6) if args.quick else (args.rounds, args.iterations)
    torch.set_num_threads(1)

    def make_env() -> mm_envs.envs.BatchedParallelEnv:
        return mm_envs.batched_parallel_env(
            args.num_envs, scenario=args.scenario, action_mode="residual", integrator_rtol=1e-4
        )

    env = make_env()
    D = env.task.obs_dim
    torch.manual_seed(1)
    actor = mlp(D, 4)

    @torch.no_grad()
    def policy(obs: np.ndarray) -> np.ndarray:
        return torch.tanh(actor(torch.from_numpy(obs))).numpy()

    # warm-up and calibration, one thing at a time
    obs, _ = env.reset(seed=0)
    collect_rollout(env, policy, obs, 4)
    learner = Learner(D, args.batch)
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    rollout = collect_rollout(env, policy, obs, args.steps)
    t_collect = time.perf_counter() - t0
    learner.train(rollout, 5)
    t0 = time.perf_counter()
    learner.train(rollout, 20)
    t_update = (time.perf_counter() - t0) / 20
    updates = args.updates or max(1, round(t_collect / t_update))

    def one_thread() -> float:
        e, lrn = make_env(), Learner(D, args.batch)
        cpu[0] = time.process_time()
        t = time.perf_counter()
        o, _ = e.reset(seed=0)
        for _ in range(iterations):
            r = collect_rollout(e, policy, o, args.steps)
            o = r.next_obs[-1]
            lrn.train(r, updates)
        cpu[0] = time.process_time() - cpu[0]
        return time.perf_counter() - t

    def two_threads() -> float:
        e, lrn = make_env(), Learner(D, args.batch)
        collector = ThreadedCollector(e, policy, args.steps, seed=0)
        cpu[0] = time.process_time()
        t = time.perf_counter()
        collector.start()
        for _ in range(iterations):
            lrn.train(collector.get(), updates)
        wall = time.perf_counter() - t
        cpu[0] = time.process_time() - cpu[0]
        collector.close()  # (the rollout collected ahead meanwhile is not timed)
        return wall

    def alone() -> tuple[float, float]:
        e, lrn = make_env(), Learner(D, args.batch)
        o, _ = e.reset(seed=0)
        t = time.perf_counter()
        for _ in range(iterations):
            r = collect_rollout(e, policy, o, args.steps)
            o = r.next_obs[-1]
        tc = time.perf_counter() - t
        t = time.perf_counter()
        for _ in range(iterations):
            lrn.train(r, updates)
        return tc, time.perf_counter() - t

    cpu = [0.0]  # the process's CPU time over the last measurement (both threads)
    best = {"one": np.inf, "two": np.inf, "collect": np.inf, "learn": np.inf}
    use = {"one": 0.0, "two": 0.0}  # CPU time / wall time of the best round
    for k in range(rounds):
        order = (one_thread, two_threads) if k % 2 == 0 else (two_threads, one_thread)
        for fn in order:
            key = "one" if fn is one_thread else "two"
            wall = fn()
            if wall < best[key]:
                best[key], use[key] = wall, cpu[0] / wall
        tc, tl = alone()
        best["collect"], best["learn"] = min(best["collect"], tc), min(best["learn"], tl)
    robot_steps = iterations * args.steps * args.num_envs * env.n
    print(
        f"{args.scenario}, B = {args.num_envs}, {iterations} rollouts of {args.steps} steps, "
        f"{updates} Adam steps of batch {args.batch} each, best of {rounds} rounds"
    )
    print(f"collection alone: {best['collect']:.2f} s")
    print(f"learning alone: {best['learn']:.2f} s")
    for key, label in (("one", "one thread"), ("two", "two threads")):
        print(
            f"{label}: {best[key]:.2f} s wall, {robot_steps / best[key]:,.0f} robot-steps/s, "
            f"{use[key]:.2f} cores busy (CPU time / wall)"
        )
    print(f"speed-up two threads vs one: {best['one'] / best['two']:.2f} x")
    bound = (best["collect"] + best["learn"]) / max(best["collect"], best["learn"])
    print(f"bound (collection + learning) / max: {bound:.2f} x")


if __name__ == "__main__":
    main()
