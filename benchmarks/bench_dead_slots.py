"""The share of dead slots in the shared SAC's learner data, with SB3's replay buffer and with
:class:`mm_envs.rl.sb3.LiveReplayBuffer`.

    PYTHONPATH=. python benchmarks/bench_dead_slots.py [--steps 4000] [--policy lyapunov|shipped] [--seed 0]

Steps the training env of the shipped shared SAC (``mm-envs train --algo sac --env
mm_parking_v1 --residual``: the ``mm_parking_v1`` entry of ``baselines/hyperparams/sac.yml``
with its ``residual_env_kwargs``, ``n_envs`` envs per scenario, the env seed consecutive as in
training) for random2, random4 and the mix random1,random2,random4, and feeds every step to
both buffers as SAC's ``_store_transition`` does. A row is dead when its slot was not live
before the step (``venv.live``: the agent had finished). Prints, per env, the rows the env
gave and the share of dead rows in each buffer ("before": SB3's ``ReplayBuffer``, which
stores every row; "after": the live buffer, its stored rows checked one by one against the
live rows).

``--policy lyapunov`` (default) steps with zero residuals (the LbCS, as early in training);
``--policy shipped`` with ``baselines/checkpoints/sac_shared_mix.zip``, sampled
(``deterministic=False``) as SAC collects.

``--benchmarl`` (the ``marl`` extra) measures the BenchMARL route instead: the MASAC task of
``baselines/hyperparams/masac.yml`` (random2, random4; 20 envs, the LbCS), the share of
agent rows whose ``(group, "mask")`` is False in the collected frames ("before": a loss
averages over them) and their share of the loss weights ``LiveAgents`` gives ("after").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer

from baselines.train.sb3 import resolve_hyperparams
from mm_envs.rl.sb3 import LiveReplayBuffer, make_vec_env

SHIPPED = Path(__file__).resolve().parent.parent / "baselines" / "checkpoints" / "sac_shared_mix.zip"


def measure(scenario: str | list[str], steps: int, policy: str, seed: int) -> dict[str, float]:
    """The dead-row shares of one training env.

    :param scenario: a scenario or a mix.
    :param steps: env steps (each gives one row per slot).
    :param policy: ``lyapunov`` or ``shipped``.
    :param seed: the env seed of the first reset.
    """
    hp = resolve_hyperparams("sac", "mm_parking_v1", residual=True)
    kw = {**hp["env_kwargs"], "action_mode": "residual", "scenario": scenario}
    venv = make_vec_env("mm_parking_v1", n_envs=int(hp["n_envs"]), seed=seed, **kw)
    slots = venv.num_envs
    space = {"observation_space": venv.observation_space, "action_space": venv.action_space}
    plain = ReplayBuffer(steps * slots, **space, device="cpu", n_envs=slots)
    live_buf = LiveReplayBuffer(steps * slots, **space, device="cpu", n_envs=slots)
    model = SAC.load(str(SHIPPED), device="cpu") if policy == "shipped" else None
    obs = venv.reset()
    live_rows, dead = [], 0
    for _ in range(steps):
        live = venv.live
        if model is None:
            actions = np.zeros((slots, 4), dtype=np.float32)
        else:
            actions, _ = model.predict(obs, deterministic=False)
        new_obs, rew, done, infos = venv.step(actions)
        next_obs = new_obs.copy()
        for k in np.flatnonzero(done):
            next_obs[k] = infos[k]["terminal_observation"]
        for buf in (plain, live_buf):
            buf.add(obs, next_obs, actions, rew, done, infos)
        dead += int((~live).sum())
        live_rows.append(obs[live])
        obs = new_obs
    rows = steps * slots
    stored = live_buf.observations[: live_buf.pos, 0]
    kept = np.concatenate(live_rows)
    # after: a stored row that is not the live row of its place would be a dead (or wrong) one
    n = min(len(stored), len(kept))
    wrong = abs(len(stored) - len(kept)) + int((stored[:n] != kept[:n]).any(axis=1).sum())
    return {
        "slots": slots,
        "rows": rows,
        "before": dead / rows,
        "after": wrong / max(len(stored), 1),
        "stored": len(stored),
    }


def measure_benchmarl(scenario: str, steps: int, seed: int) -> dict[str, float]:
    """The dead agent-row shares of the BenchMARL MASAC task of ``scenario`` (LbCS actions).

    :param scenario: a bundled scenario with a BenchMARL task.
    :param steps: frames per env.
    :param seed: the env seed of the first reset.
    """
    from baselines.train.common import load_entry
    from mm_envs.rl.benchmarl import GROUP, LiveAgents, MMParkingTask

    config = load_entry("masac.yml", scenario, "scenario")["task"]
    task = MMParkingTask[scenario.upper()].get_task(config)
    env = task.get_env_fun(20, True, seed, "cpu")()
    frames = env.rollout(steps, policy=lambda td: td.update(env.full_action_spec.zero()), break_when_any_done=False)
    batch = LiveAgents(GROUP)(frames.reshape(-1))
    mask, weight = batch.get((GROUP, "mask")), batch.get("priority_weight")
    return {
        "rows": mask.numel(),
        "before": float((~mask).float().mean()),
        "after": float(weight[~mask].sum() / weight.sum()),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=4000, help="env steps per env (default 4000: 5 episodes of 40 s)")
    p.add_argument("--policy", choices=("lyapunov", "shipped"), default="lyapunov")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--benchmarl", action="store_true", help="the BenchMARL MASAC route (LbCS actions) instead")
    args = p.parse_args()
    if args.benchmarl:
        print(f"BenchMARL MASAC tasks, the LbCS, {args.steps} frames of 20 envs, seed {args.seed}")
        print(f"{'task':<10} {'agent rows':>10} {'dead before':>12} {'weight on dead after':>21}")
        for scenario in ("random2", "random4"):
            m = measure_benchmarl(scenario, args.steps, args.seed)
            print(f"{scenario:<10} {m['rows']:>10} {m['before']:>11.1%} {m['after']:>20.1%}", flush=True)
        return
    print(f"policy {args.policy}, {args.steps} env steps each, seed {args.seed}")
    print(f"{'env':<26} {'slots':>5} {'rows':>8} {'dead before':>12} {'dead after':>11} {'rows stored':>12}")
    for scenario in ("random2", "random4", ["random1", "random2", "random4"]):
        m = measure(scenario, args.steps, args.policy, args.seed)
        name = scenario if isinstance(scenario, str) else ",".join(scenario)
        print(
            f"{name:<26} {m['slots']:>5} {m['rows']:>8} {m['before']:>11.1%} {m['after']:>10.1%} {m['stored']:>12}",
            flush=True,
        )


if __name__ == "__main__":
    main()
