"""How far random residuals move the robots off the LbCS's path, with and without the action filter.

    python benchmarks/bench_explore.py [--envs 32] [--steps 100]

On random4 with the shared SAC's residual options (``baselines/hyperparams/sac.yml``,
mm_parking_v1 with ``--residual``), from the first ``--envs`` starts of suite seed 0, for
``--steps`` control intervals (100: 5 s, the horizon 1 / (1 - gamma) of gamma = 0.99 at 20 Hz):
the distance of each platform centre from where zero residuals (the LbCS alone) take it, for
uniform residuals drawn every interval (white noise) and held for 8 intervals (as gSDE holds
its exploration matrix with ``sde_sample_freq=8``), each with ``action_filter`` 0 and 0.5 s.
The draws are the same for both filter settings.
"""

from __future__ import annotations

import argparse

import numpy as np

from mm_envs.envs.config import EnvConfig
from mm_envs.envs.task import ParkingTask
from mm_envs.eval import suite_starts

RESIDUAL = {
    "scenario": "random4",
    "action_mode": "residual",
    "action_scale": (1.0, 30.0, 0.6, 0.6),
    "action_deadband": 0.1,
    "speed_guard": 0.2,
    "wrap_heading": "always",
}


def final_positions(tau: float, starts: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, int]:
    """Platform centres (B, n, 2) after the ``actions`` (T, B, n, 4), and the violations.

    :param tau: the action filter's time constant [s].
    :param starts: the start states (B, n, 9).
    :param actions: one action per interval.
    """
    T = actions.shape[0]
    task = ParkingTask(EnvConfig(**RESIDUAL, action_filter=tau, time_limit=T * 0.05), starts.shape[0])
    task.reset(None, starts)
    for a in actions:
        task.step(a)
    return task.state[:, :, :2].copy(), int((task.violation >= 0).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--steps", type=int, default=100)
    args = parser.parse_args()
    B, T = args.envs, args.steps
    starts = suite_starts("random4", B, 0)
    n = starts.shape[1]
    lbcs, _ = final_positions(0.0, starts, np.zeros((T, B, n, 4)))
    rng = np.random.default_rng(0)
    white = rng.uniform(-1, 1, (T, B, n, 4))
    held = np.repeat(rng.uniform(-1, 1, (-(-T // 8), B, n, 4)), 8, axis=0)[:T]
    print(f"random4, {B} starts, {T} intervals: platform distance from the LbCS-only position [m]")
    for name, actions in (("white noise", white), ("held 8 intervals", held)):
        for tau in (0.0, 0.5):
            p, violations = final_positions(tau, starts, actions)
            d = np.linalg.norm(p - lbcs, axis=-1)
            print(
                f"  {name:16s} action_filter={tau:<4}: median {np.median(d):.3f}, mean {d.mean():.3f}, "
                f"90th percentile {np.quantile(d, 0.9):.3f}; violations {violations}/{B * n}"
            )


if __name__ == "__main__":
    main()
