"""Closed-loop simulation of the LbCS and its trajectory record."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mm_envs._io import atomic_path, write_text
from mm_envs.scenario import Scenario

from .domain import load_scenario, with_start
from .integrator import IntegrationError, IntegratorOptions, integrate_grid
from .layout import FAMILIES, MODE_LBCS, ST_ACCEPTED, ST_EVALS, ST_REJECTED, ST_SIZE, scenario_params
from .lyapunov import LyapunovController, lyapunov_terms
from .parking import DEFAULT_TOLERANCES, Tolerances, parked_mask, posture_errors

__all__ = ["MAX_SAMPLES", "Trajectory", "simulate"]

# the record holds about 0.5 kB per sample and robot: a bound checked before anything is allocated
MAX_SAMPLES = 1_000_000


@dataclass
class Trajectory:
    """Record of one closed-loop run; arrays sampled at ``times``.

    :ivar times: (M,) [s]
    :ivar states: (M, n, 9)
    :ivar controls: (M, n, 4) u = (dv/dt, dw1/dt, dw2/dt, dw3/dt)
    :ivar lyapunov: (M,) L (3.12)
    :ivar lyapunov_rate: (M,) dL/dt = grad L . f along the closed loop
    :ivar lyapunov_terms: (M, n) each robot's L_i = H_i + F_i R_i
    :ivar avoidance_minima: (M, n, 7) per-robot minimum of each family, :data:`FAMILIES` order
    :ivar parked: (n,) parked (:mod:`mm_envs.core.parking`: position, wrapped angles and
        speeds within tolerance) at the end and from ``parking_times`` on
    :ivar parking_times: (n,) first sample time from which the robot stays parked; NaN if never
    :ivar stats: integrator counters and wall time
    """

    scenario: Scenario
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    lyapunov: np.ndarray
    lyapunov_rate: np.ndarray
    lyapunov_terms: np.ndarray
    avoidance_minima: np.ndarray
    parked: np.ndarray
    parking_times: np.ndarray
    stats: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """Per-robot final errors, parking time and trajectory minimum of every family."""
        pos, ang = posture_errors(self.scenario, self.states[-1])
        mins = self.avoidance_minima.min(axis=0)
        robots = []
        for i, r in enumerate(self.scenario.robots):
            robots.append(
                {
                    "name": r.name,
                    "parked": bool(self.parked[i]),
                    "parking_time": None if math.isnan(self.parking_times[i]) else float(self.parking_times[i]),
                    "position_error": float(pos[i]),
                    "angle_errors": [float(a) for a in ang[i]],
                    "avoidance_minima": {
                        f: (None if math.isinf(mins[i, k]) else float(mins[i, k])) for k, f in enumerate(FAMILIES)
                    },
                }
            )
        dL = np.diff(self.lyapunov)
        return {
            "scenario": self.scenario.name,
            "duration": float(self.times[-1] - self.times[0]),
            "samples": int(self.times.size),
            "all_parked": bool(self.parked.all()),
            "lyapunov_initial": float(self.lyapunov[0]),
            "lyapunov_final": float(self.lyapunov[-1]),
            "lyapunov_max_increase": float(max(0.0, dL.max())) if dL.size else 0.0,
            "min_avoidance": float(mins.min()),
            "robots": robots,
            "stats": self.stats,
        }

    def table(self) -> str:
        """The per-robot summary as a fixed-width text table."""
        s = self.summary()
        short = {
            "walls": "W",
            "obstacles": "FO",
            "bay_lines": "LS",
            "antitargets": "TO",
            "moving": "MO",
            "singularities": "S",
            "speeds": "U",
        }
        head = f"{'robot':<8}{'parked':>7}{'t_park[s]':>10}{'|e|[m]':>9}{'dth1':>9}{'dth2':>9}{'dth3':>9}" + "".join(
            f"{'min ' + short[f]:>10}" for f in FAMILIES
        )
        lines = [head, "-" * len(head)]
        for r in s["robots"]:
            tp = "-" if r["parking_time"] is None else f"{r['parking_time']:.2f}"
            mins = "".join(f"{'-' if v is None else f'{v:.4g}':>10}" for v in r["avoidance_minima"].values())
            a = r["angle_errors"]
            lines.append(
                f"{r['name']:<8}{'yes' if r['parked'] else 'no':>7}{tp:>10}{r['position_error']:>9.4f}{a[0]:>9.4f}{a[1]:>9.4f}{a[2]:>9.4f}{mins}"
            )
        lines.append(
            f"L: {s['lyapunov_initial']:.6g} -> {s['lyapunov_final']:.6g}, largest increase {s['lyapunov_max_increase']:.3g}; "
            f"min avoidance {s['min_avoidance']:.4g}; {self.stats.get('accepted', 0)} steps, "
            f"{self.stats.get('rejected', 0)} rejected, {self.stats.get('wall_time', float('nan')):.3f} s wall"
        )
        return "\n".join(lines)

    def save(self, directory: str | Path) -> tuple[Path, Path]:
        """Write ``trajectory.npz`` (all arrays) and ``summary.json`` into ``directory``."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        npz = d / "trajectory.npz"
        with atomic_path(npz) as tmp:  # no half-written record if interrupted
            np.savez_compressed(
                tmp,
                times=self.times,
                states=self.states,
                controls=self.controls,
                lyapunov=self.lyapunov,
                lyapunov_rate=self.lyapunov_rate,
                lyapunov_terms=self.lyapunov_terms,
                avoidance_minima=self.avoidance_minima,
                families=np.array(FAMILIES),
                parked=self.parked,
                parking_times=self.parking_times,
                robot_names=np.array(self.scenario.robot_names),
            )
        js = d / "summary.json"
        write_text(js, json.dumps(self.summary(), indent=2) + "\n")
        return npz, js


def simulate(
    scenario: Scenario | str | Path,
    duration: float = 60.0,
    *,
    dt: float = 0.05,
    x0: np.ndarray | None = None,
    options: IntegratorOptions | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Trajectory:
    """Run the closed-loop LbCS (2.1) + (3.11) from the scenario's start.

    :param scenario: a Scenario, a bundled name or a path to a TOML file.
    :param duration: simulated time [s].
    :param dt: sampling interval of the record [s]; the integrator adapts its own step
        inside each interval.
    :param x0: start state (n, 9) instead of the scenario's (must lie in D(L)).
    :param options: integrator tolerances (:class:`~mm_envs.core.integrator.IntegratorOptions`).
    :param tolerances: the parking tolerances of the record's ``parked`` and ``parking_times``.
    :raises ValueError: for a duration or dt out of range (at most :data:`MAX_SAMPLES` samples).
    :raises IntegrationError: if the integrator cannot make progress inside D(L).
    """
    sc = load_scenario(scenario)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must lie in (0, duration], got {dt!r}")
    if x0 is not None:
        sc = with_start(sc, x0)
    steps = int(round(duration / dt))
    if steps > MAX_SAMPLES:
        raise ValueError(
            f"duration / dt = {duration:g} / {dt:g} gives {steps:.3g} samples; at most {MAX_SAMPLES:,} "
            "(raise dt or shorten duration)"
        )
    opts = options or IntegratorOptions()
    times = np.linspace(0.0, steps * dt, steps + 1)
    n = sc.n_robots
    states = np.full((times.size, n, 9), np.nan)
    counters = np.zeros(ST_SIZE)
    t_wall = time.perf_counter()
    status, last = integrate_grid(
        sc.initial_state(),
        times,
        opts.h_init,
        scenario_params(sc),
        MODE_LBCS,
        np.zeros((n, 4)),
        opts.as_array(),
        states,
        counters,
    )
    wall = time.perf_counter() - t_wall
    if status != 0:
        raise IntegrationError(status, float(times[last]), states[last].copy(), f"scenario {sc.name!r}")
    ctrl = LyapunovController(sc)
    terms, fam_min = lyapunov_terms(sc, states)
    parked_at = parked_mask(sc, states, tolerances)
    # parking time: first sample after which the robot is parked at every sample
    stays = np.flip(np.logical_and.accumulate(np.flip(parked_at, axis=0), axis=0), axis=0)
    first = np.argmax(stays, axis=0)
    parked = stays[-1]
    parking_times = np.where(parked, times[first], np.nan)
    stats = {
        "rhs_evaluations": int(counters[ST_EVALS]),
        "accepted": int(counters[ST_ACCEPTED]),
        "rejected": int(counters[ST_REJECTED]),
        "wall_time": wall,
        "rtol": opts.rtol,
        "atol": opts.atol,
    }
    return Trajectory(
        scenario=sc,
        times=times,
        states=states,
        controls=ctrl.accelerations(states),
        lyapunov=terms.sum(axis=-1),
        lyapunov_rate=ctrl.lyapunov_rate(states),
        lyapunov_terms=terms,
        avoidance_minima=fam_min,
        parked=parked,
        parking_times=parking_times,
        stats=stats,
    )
