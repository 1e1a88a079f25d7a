"""Speed of the batched multi-agent face, side by side with its peers in one run.

    python benchmarks/bench_multi_agent.py [--seconds 5] [--rounds 3] [--only env,sb3,benchmarl,obs]

Prints, after warm-ups that compile the numba kernels, each figure once per round (the
VM's speed drifts, so peers are measured alternately within each round):

* ``env``: robot-steps/s (agent-steps/s) with random actions at B = 1024:
  VMAS ``navigation`` (4 agents, CPU, torch's default threads, ``pip install vmas``; in a
  fresh process; skipped with a note if it is not installed) and ``batched_parallel_env`` on scenario2 (4 robots) in acceleration
  mode with one thread and with ``parallel=True`` (two threads, as torch uses both
  cores for VMAS), and in residual mode under the default options;
* ``sb3``: SB3 PPO on random2 with the ``mm_parking_v1`` hyperparameters of
  ``baselines/hyperparams/ppo.yml`` (residual mode, as ``mm-envs train`` runs it, and
  acceleration mode), env-steps/s of ``learn`` through the batched adapter
  (``make_vec_env("mm_parking_v1")``) and through ``ParallelEnvAdapter`` over the same
  number of ``ParallelEnv`` copies;
* ``benchmarl``: BenchMARL MAPPO collection frames/s on random2 through the native
  TorchRL env and through TorchRL's ``PettingZooWrapper`` (the ``marl`` extra);
* ``obs`` (only when asked for): the cost of the opt-in obstacle blocks, robot-steps/s
  of the batched task (:class:`mm_envs.envs.task.ParkingTask`, the one compiled call per
  step under every face) on random4 (4 robots, 13 obstacle candidates) at B = 1024 with
  ``observe_obstacles`` 0 and 8, alternately, in both action modes, under zero actions
  (the LbCS in residual mode, coasting in acceleration mode). Ended episodes restart
  from a pool of B random starts drawn once: drawing starts (rejection sampling in
  Python) would otherwise dominate the figure. Also the observation alone (every row
  observed, none advanced: L, its gradient, u_LbCS and the observation vectors).

Episodes that end are reset inside the timed loops (as in training).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

import mm_envs

B = 1024


def _timed(step: Callable[[int], None], seconds: float, per_call: int, warmup: int = 20) -> float:
    """Units per second of ``step`` (``per_call`` units per call), after ``warmup`` calls."""
    for k in range(warmup):
        step(k)
    calls = 0
    t0 = time.perf_counter()
    while True:
        step(calls)
        calls += 1
        if time.perf_counter() - t0 > seconds:
            break
    return calls * per_call / (time.perf_counter() - t0)


def bench_batched(mode: str, seconds: float, parallel: bool = False) -> float:
    """batched_parallel_env, scenario2, random actions: robot-steps/s."""
    env = mm_envs.batched_parallel_env(B, scenario="scenario2", action_mode=mode, parallel=parallel)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1.0, 1.0, (B, env.n, 4)).astype(np.float32) for _ in range(8)]
    return _timed(lambda k: env.step(acts[k % 8]), seconds, B * env.n)


def bench_observe_obstacles(mode: str, seconds: float, blocks: int, advance: bool = True) -> float:
    """ParkingTask on random4, zero actions, ``observe_obstacles=blocks``: robot-steps/s.

    :param mode: the action mode.
    :param seconds: timed seconds.
    :param blocks: the obstacle blocks per observation.
    :param advance: step the rows; False: only observe them (robot observations/s).
    """
    from mm_envs.envs.config import EnvConfig
    from mm_envs.envs.task import ParkingTask

    starts = mm_envs.sample_starts(mm_envs.load_scenario("random4"), B, 0)
    task = ParkingTask(EnvConfig(scenario="random4", action_mode=mode, observe_obstacles=blocks), B)
    task.reset(None, starts)
    zero = np.zeros((B, starts.shape[1], 4))
    none, every = np.zeros(B, dtype=bool), np.ones(B, dtype=bool)

    def step(_: int) -> None:
        if not advance:
            task.step(None, advance=none, observe=every)
            return
        ended = ~task.active.any(axis=1)
        if ended.any():  # restart them from their pool starts, observed in the same call
            task.load(ended, starts[ended])
            task.step(zero, advance=~ended, observe=ended)
        else:
            task.step(zero)

    return _timed(step, seconds, B * starts.shape[1])


def _vmas_figure(seconds: float) -> float:
    """VMAS navigation, 4 agents, CPU, random actions: agent-steps/s (in this process)."""
    import vmas

    env = vmas.make_env("navigation", num_envs=B, device="cpu", continuous_actions=True, n_agents=4, seed=0)
    env.reset()
    acts = [[env.get_random_action(a) for a in env.agents] for _ in range(8)]
    # navigation's episodes do not end on their own (no max_steps given), as in VMAS's benchmarks
    return _timed(lambda k: env.step(acts[k % 8]), seconds, B * 4)


def bench_vmas(seconds: float) -> float | None:
    """VMAS navigation in a fresh process (None: not installed). Its torch gets the
    OpenMP settings of a process without mm-envs: the passive wait that ``parallel=True``
    sets here would halve VMAS's speed."""
    if importlib.util.find_spec("vmas") is None:
        return None
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "KMP_BLOCKTIME")}
    cmd = [sys.executable, __file__, "--vmas-only", "--seconds", str(seconds)]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return float(done.stdout.split()[-1])


def _free_vec_env(template):
    """A VecEnv of ``template``'s slots and spaces whose step costs nothing: PPO's own
    time per step, the bound on any adapter's env-steps/s."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class FreeVecEnv(VecEnv):
        def __init__(self) -> None:
            super().__init__(template.num_envs, template.observation_space, template.action_space)
            self._obs = np.zeros((self.num_envs, *self.observation_space.shape), np.float32)
            self._rew = np.zeros(self.num_envs, np.float32)
            self._done = np.zeros(self.num_envs, bool)

        def reset(self):
            return self._obs.copy()

        def step_async(self, actions):
            pass

        def step_wait(self):
            return self._obs.copy(), self._rew.copy(), self._done.copy(), [{} for _ in range(self.num_envs)]

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * self.num_envs

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

    return FreeVecEnv()


def _sb3_venv(adapter: str, n_envs: int, kw: dict):
    """The SB3 VecEnv of ``n_envs`` multi-agent envs: ``"batched"`` (make_vec_env) or
    ``"copies"`` (ParallelEnvAdapter over ParallelEnv copies)."""
    from mm_envs.rl.sb3 import ParallelEnvAdapter, make_vec_env

    if adapter == "batched":
        return make_vec_env("mm_parking_v1", n_envs=n_envs, seed=0, **kw)
    return ParallelEnvAdapter(
        [lambda: mm_envs.parallel_env(finished_agents="leave", **kw) for _ in range(n_envs)], seed=0
    )


def bench_sb3(adapter: str, mode: str, timesteps: int) -> float:
    """SB3 PPO learn() on random2 with the mm_parking_v1 hyperparameters: env-steps/s.

    ``adapter``: ``"batched"`` (make_vec_env), ``"copies"`` (ParallelEnvAdapter) or
    ``"free"`` (an env that costs nothing: PPO's own speed, the bound).
    """
    import torch
    from stable_baselines3 import PPO

    from baselines.train.common import parse_policy_kwargs
    from baselines.train.sb3 import resolve_hyperparams

    torch.set_num_threads(1)
    hp = resolve_hyperparams("ppo", "mm_parking_v1", residual=mode == "residual")
    n_envs = int(hp.pop("n_envs"))
    hp.pop("n_timesteps")
    kw = dict(hp.pop("env_kwargs"))
    kw.update(scenario="random2", action_mode=mode)
    policy_kwargs = parse_policy_kwargs(hp.pop("policy_kwargs"), torch.nn)
    venv = _sb3_venv("batched" if adapter == "free" else adapter, n_envs, kw)
    if adapter == "free":
        venv = _free_vec_env(venv)
    model = PPO(hp.pop("policy"), venv, policy_kwargs=policy_kwargs, seed=0, device="cpu", verbose=0, **hp)
    model.learn(2 * model.n_steps * venv.num_envs)  # warm-up: two rollouts and updates
    t0 = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    # env-steps: one per env (each of n agents) per vector step
    return timesteps / venv.num_envs * n_envs / (time.perf_counter() - t0)


def bench_adapter(adapter: str, mode: str, seconds: float, n_envs: int = 4) -> float:
    """The SB3 VecEnv alone on random2, random actions, no learner: env-steps/s."""
    venv = _sb3_venv(adapter, n_envs, {"scenario": "random2", "action_mode": mode})
    venv.reset()
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1.0, 1.0, (venv.num_envs, 4)).astype(np.float32) for _ in range(8)]
    return _timed(lambda k: venv.step(acts[k % 8]), seconds, n_envs)


def bench_benchmarl(native: bool, iterations: int) -> float:
    """BenchMARL MAPPO on random2: collected frames/s over ``iterations`` iterations."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from mm_envs.rl import benchmarl as mm_benchmarl

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = iterations
    cfg.max_n_frames = None
    cfg.on_policy_collected_frames_per_batch = 6000
    cfg.on_policy_n_envs_per_worker = 10
    cfg.on_policy_n_minibatch_iters = 1
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.save_folder = tempfile.mkdtemp()
    task = mm_benchmarl.MMParkingTask.RANDOM2.get_task()
    if not native:
        task = mm_benchmarl.pettingzoo_task(task)
    exp = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )
    collector = exp.collector
    frames = 0
    t0 = time.perf_counter()
    for k, batch in enumerate(collector):
        if k == 0:  # warm-up batch
            t0 = time.perf_counter()
            continue
        frames += batch.numel()
        if k >= iterations:
            break
    collector.shutdown()
    return frames / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0, help="timed seconds per env figure")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--only", default="env,sb3,benchmarl", help="comma-separated sections: env, sb3, benchmarl, obs")
    p.add_argument("--sb3-timesteps", type=int, default=16384, help="timed PPO timesteps per figure")
    p.add_argument("--benchmarl-iterations", type=int, default=3, help="timed collection iterations")
    p.add_argument("--vmas-only", action="store_true", help=argparse.SUPPRESS)  # the VMAS subprocess
    args = p.parse_args(argv)
    if args.vmas_only:
        print(_vmas_figure(args.seconds))
        return 0
    sections = set(args.only.split(","))
    unknown = sections - {"env", "sb3", "benchmarl", "obs"}
    if unknown or args.seconds <= 0 or args.rounds < 1 or args.sb3_timesteps < 1 or args.benchmarl_iterations < 1:
        p.error(f"bad arguments: unknown sections {sorted(unknown)}" if unknown else "values must be positive")
    for r in range(1, args.rounds + 1):
        print(f"round {r}")
        if "env" in sections:
            vm = bench_vmas(args.seconds)
            one = bench_batched("acceleration", args.seconds)
            two = bench_batched("acceleration", args.seconds, parallel=True)
            res = bench_batched("residual", args.seconds)
            vm_s = "not installed (pip install vmas)" if vm is None else f"{vm / 1e6:.3f} M"
            print(f"  VMAS navigation, 4 agents, B={B}: {vm_s} agent-steps/s")
            for name, v in (("one thread", one), ("parallel=True", two)):
                ratio = "" if vm is None else f" = {v / vm:.1f}x VMAS"
                print(f"  batched_parallel_env scenario2 acceleration, {name}: {v / 1e6:.3f} M robot-steps/s{ratio}")
            print(f"  batched_parallel_env scenario2 residual (defaults), one thread: {res / 1e3:.1f} k robot-steps/s")
        if "sb3" in sections:
            for mode in ("residual", "acceleration"):
                new = bench_sb3("batched", mode, args.sb3_timesteps)
                old = bench_sb3("copies", mode, args.sb3_timesteps)
                free = bench_sb3("free", mode, args.sb3_timesteps)
                alone_new = bench_adapter("batched", mode, args.seconds)
                alone_old = bench_adapter("copies", mode, args.seconds)
                print(
                    f"  SB3 PPO random2 {mode}: batched adapter {new:.0f} env-steps/s, "
                    f"ParallelEnvAdapter {old:.0f} env-steps/s = {new / old:.2f}x; "
                    f"a free env {free:.0f} env-steps/s = {free / old:.2f}x (PPO's own bound)"
                )
                print(
                    f"  SB3 VecEnv alone, random2 {mode}, 4 envs: batched adapter {alone_new:.0f} env-steps/s, "
                    f"ParallelEnvAdapter {alone_old:.0f} = {alone_new / alone_old:.2f}x"
                )
        if "obs" in sections:
            for mode in ("acceleration", "residual"):
                off = bench_observe_obstacles(mode, args.seconds, 0)
                on = bench_observe_obstacles(mode, args.seconds, 8)
                cost = 1e6 * (1.0 / on - 1.0 / off)
                print(
                    f"  ParkingTask random4 {mode}, zero actions, B={B}: observe_obstacles=0 {off / 1e3:.1f} k "
                    f"robot-steps/s, observe_obstacles=8 {on / 1e3:.1f} k robot-steps/s = {on / off:.3f}x; "
                    f"cost {cost:.3f} us per robot-step"
                )
            off = bench_observe_obstacles("acceleration", args.seconds, 0, advance=False)
            on = bench_observe_obstacles("acceleration", args.seconds, 8, advance=False)
            print(
                f"  ParkingTask random4 observation alone, B={B}: observe_obstacles=0 {1e6 / off:.3f} us, "
                f"observe_obstacles=8 {1e6 / on:.3f} us per robot observation"
            )
        if "benchmarl" in sections:
            nat = bench_benchmarl(True, args.benchmarl_iterations)
            pz = bench_benchmarl(False, args.benchmarl_iterations)
            print(
                f"  BenchMARL MAPPO random2 collection: native {nat:.0f} frames/s, PettingZooWrapper {pz:.0f} = {nat / pz:.2f}x"
            )
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
