"""The simulation under every environment face: B independent copies of one scenario, or
with a layout family B envs of a layout each (per-env parameter records, :class:`World`).

:class:`World` owns the physical state of B environments of n robots each and advances
all of them with one compiled call per control interval
(:func:`mm_envs.envs.physics.step_world`). It knows physics only: states, frozen
(parked or failed) robots, the per-robot Lyapunov terms L_i = H_i + F_i R_i, the
avoidance-family minima, the reference u_LbCS, events (entered a region / parked) and
the observation vectors. Rewards, terminations and seeding belong to
:class:`mm_envs.envs.task.ParkingTask`.
"""

from __future__ import annotations

import numba
import numpy as np

from mm_envs.core._threads import PARALLEL_LOCK, prepare_threads
from mm_envs.core.approach import approach_records, route_records
from mm_envs.core.integrator import IntegratorOptions
from mm_envs.core.layout import (
    APPROACH_SIZE,
    EVENT_NONE,
    OPT_SIZE,
    P_TARGET,
    ST_SIZE,
    T_ROUTE,
    T_WAYPOINT,
    pack_params,
    scenario_params,
)
from mm_envs.scenario import Scenario

from . import physics
from .actions import applied_controls
from .config import EnvConfig, physics_records
from .records import OPTS_EVENTS, OPTS_EXACT, PHYS_SIZE

__all__ = ["World", "world_records"]

# integrator of residual mode: the core's defaults (rtol: EnvConfig.integrator_rtol), but a
# step budget per control interval that fails an interval in well under a second instead of
# running for minutes.
# With a nonzero residual (no safety filter) the interval also ends at a located event
# once a step leaving D(L) shrinks below 1 us: the residual is driving the state out (in
# practice across a speed barrier, where the closed loop turns singular), and creeping up
# to the boundary with steps of 1e-12 s would cost about 40% more evaluations. The LbCS
# alone, and the filtered residual, cannot leave D(L): their intervals run without it
# (mm_envs.envs.physics._advance_residual).
_RESIDUAL_MAX_STEPS = 20_000
_H_EVENT = 1e-6


def world_records(config: EnvConfig, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The packed parameter record and the norm record of ``scenario`` under ``config``, kept
    in ``scenario.derived`` (computed once per layout; a layout family's background thread
    computes them with the layout, :class:`~mm_envs.envs.task.ParkingTask`).

    :param config: the env's configuration (the norm record reads its scales).
    :param scenario: the scenario.
    """
    key = (
        "world_records",
        config.action_scale,
        config.avoidance_scales,
        config.approach_waypoint,
        config.approach_route,
    )
    cached = scenario.derived.get(key)
    if cached is None:
        P = scenario_params(scenario)
        if config.approach_waypoint is not None:  # the staged approach's columns (mm_envs.core.approach)
            target = P[P_TARGET].copy()
            approach = approach_records(scenario, config.approach_waypoint)
            target[:, T_WAYPOINT : T_WAYPOINT + APPROACH_SIZE] = approach
            if config.approach_route:
                target[:, T_ROUTE:] = route_records(scenario, approach)
            P = (*P[:P_TARGET], target, *P[P_TARGET + 1 :])
        cached = pack_params(P), physics_records(config, scenario)[1]
        scenario.derived[key] = cached
    return cached


class World:
    """Batched physics of B environments.

    :param scenario: the scenario (loaded).
    :param config: the environment configuration.
    :param num_envs: batch size B.
    :param parallel: split the batch over numba threads (opt-in: on a machine whose
        cores are busy the thread pool costs more than it gains); results do not depend on it.
    :param capacity: None (default): every env runs ``scenario``, and :attr:`params` /
        :attr:`norm` are one row (1, P) / (1, N) that every env reads. ``(P_max, N_max)``:
        every env has a row of its own, (B, P_max) / (B, N_max), each a
        :func:`~mm_envs.core.layout.pack_params` record with its own header (n, q, K) and
        the norm record of its layout, zero-padded (a layout family, :meth:`set_scenario`).

    Arrays (views owned by the world, overwritten by every call):
    ``state`` (B, n, 9), ``frozen`` (B, n) bool, ``present`` (B, n) bool (the robots that
    exist, :meth:`load`), ``phys`` (B, n, 13) the ``PHYS_*`` record (L_i, family minima
    (7), u_LbCS (4), L_i at the interval's end under the goal it began with), ``event``
    (B, n) int64 ``EVENT_*`` codes, ``obs`` (B, n, D) float32 (:attr:`layout`);
    :attr:`record` is all of them as the world record of :mod:`mm_envs.envs.physics`.
    """

    def __init__(
        self,
        scenario: Scenario,
        config: EnvConfig,
        num_envs: int = 1,
        parallel: bool = False,
        capacity: tuple[int, int] | None = None,
    ) -> None:
        self.scenario = scenario
        self.config = config
        self.num_envs = B = int(num_envs)
        self.n = n = scenario.n_robots
        self.layout = config.observation_layout(n)
        self.obs_dim = self.layout.size
        self.cfg = physics_records(config, scenario)[0]
        params, norm = world_records(config, scenario)
        # per_env: every env has parameter and norm records of its own (set_scenario): a layout
        # family's, or a staged approach's (each env's goals change in its own row)
        if capacity is None and config.approach_waypoint is not None:
            capacity = (params.size, norm.size)
        self.per_env = capacity is not None
        if capacity is None:  # one record for every env
            self.params = params[None].copy()
            self.norm = norm[None].copy()
        else:  # a record per env, each padded with zeros to the capacity
            self.params = np.zeros((B, int(capacity[0])))
            self.norm = np.zeros((B, int(capacity[1])))
            self.set_scenario(None, scenario)
        kw = {
            "max_steps": _RESIDUAL_MAX_STEPS,
            "rtol": config.integrator_rtol,
            "safety_kappa": config.safety_kappa,
            "safety_epsilon": config.safety_epsilon,
            "speed_guard": config.speed_guard,
        }
        # OPTS_EXACT: as simulate (no event location); OPTS_EVENTS: events located within _H_EVENT
        exact = IntegratorOptions(**kw)
        self.opts = np.empty((2, OPT_SIZE))
        self.opts[OPTS_EXACT] = exact.as_array()
        self.opts[OPTS_EVENTS] = IntegratorOptions(h_event=_H_EVENT, **kw).as_array()
        self.h_init = exact.h_init
        self.state = np.zeros((B, n, 9))
        self.frozen = np.zeros((B, n), dtype=np.bool_)
        self.H = np.full(B, self.h_init)
        self.K1 = np.zeros((B, n, 9))
        self.stats = np.zeros((B, ST_SIZE))
        self.phys = np.zeros((B, n, PHYS_SIZE))
        self.event = np.full((B, n), EVENT_NONE, dtype=np.int64)
        self.obs = np.zeros((B, n, self.obs_dim), dtype=np.float32)
        self.controls = np.zeros((B, n, 4))
        self.present = np.ones((B, n), dtype=np.bool_)
        self._none = np.zeros(B, dtype=np.bool_)
        self.parallel = bool(parallel)
        # the world record (mm_envs.envs.records.WR_*): every array is updated in place,
        # never rebound
        self.record = (
            self.state,
            self.controls,
            self.frozen,
            self.params,
            self.cfg,
            self.norm,
            self.opts,
            self.H,
            self.K1,
            self.stats,
            self.phys,
            self.event,
            self.obs,
            self.present,
        )
        if self.parallel:
            prepare_threads()  # before get_num_threads starts numba's pool
        self._chunks = max(1, min(B, 4 * numba.get_num_threads())) if self.parallel else 1

    def set_scenario(self, rows: int | np.ndarray | None, scenario: Scenario) -> None:
        """Give the envs ``rows`` (an index, int indices, or None for every env) the layout ``scenario``
        (as many robots; its records no longer than the capacity), from their next
        :meth:`load` on: the rows of :attr:`params` and :attr:`norm`, zero-padded.

        :param rows: the env, the envs, or None for all.
        :param scenario: the layout (loaded).
        """
        if scenario.n_robots != self.n:
            raise ValueError(f"scenario {scenario.name!r} has {scenario.n_robots} robots, this world {self.n}")
        params, norm = world_records(self.config, scenario)
        if params.size > self.params.shape[1] or norm.size > self.norm.shape[1]:
            raise ValueError(
                f"scenario {scenario.name!r} needs records of {params.size} and {norm.size} entries, more than this "
                f"world's capacity {self.params.shape[1]} and {self.norm.shape[1]}"
            )
        if rows is not None and not self.per_env:
            raise ValueError("this world holds one scenario for every env: set it for all (rows=None)")
        idx = slice(None) if rows is None else rows
        self.params[idx, : params.size] = params
        self.params[idx, params.size :] = 0.0
        self.norm[idx, : norm.size] = norm
        self.norm[idx, norm.size :] = 0.0

    def load(self, rows: np.ndarray | None, states: np.ndarray, present: np.ndarray | None = None) -> None:
        """Put ``states`` (k, n, 9) into the rows ``rows`` (bool mask (B,), or None for
        every row); observe them with the next :meth:`step` (``observe=rows``) or :meth:`reset`.

        :param rows: the rows, or None for every row.
        :param states: their start states (k, n, 9).
        :param present: (k, n) bool, the robots that exist in each (robot dropout); None:
            every robot. An absent robot stays frozen where it was loaded and is in nobody's
            L (:mod:`mm_envs.envs.physics`).
        """
        if rows is None:
            rows = ...  # a basic index: much cheaper than a boolean mask of all True
        self.state[rows] = states
        if present is None:
            self.present[rows] = True
            self.frozen[rows] = False
        else:
            self.present[rows] = present
            self.frozen[rows] = ~np.asarray(present, dtype=np.bool_)
        self.H[rows] = self.h_init
        self.stats[rows] = 0.0
        self.event[rows] = EVENT_NONE

    def step(self, advance: np.ndarray, observe: np.ndarray | None = None) -> None:
        """Advance the rows ``advance`` (bool (B,)) by one control interval with the
        ``controls`` buffer (B, n, 4); also observe the rows ``observe`` (just loaded).

        ``controls`` are the accelerations (acceleration mode) or the offsets added to
        u_LbCS (residual mode), in physical units. The task's compiled step
        (:mod:`mm_envs.envs.task`) calls the same kernel, :func:`~mm_envs.envs.physics.step_world`,
        inside its own single call.
        """
        observe = self._none if observe is None else observe
        if self.parallel:
            with PARALLEL_LOCK:  # the threading layer is not thread-safe (mm_envs.core._threads)
                physics.step_batch_parallel(self.record, advance, observe, self._chunks)
        else:
            physics.step_batch(self.record, advance, observe)

    def applied_controls(self, states: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The accelerations (B, n, 4) that the last step applied at the start of its
        interval (:func:`mm_envs.envs.actions.applied_controls`): the controls buffer, in
        residual mode added to u_LbCS after the safety filter and the speed guard.

        :param states: the states (B, n, 9) that interval started from.
        :param rows: bool (B,): the rows it advanced (the others read 0).
        """
        out = np.empty((self.num_envs, self.n, 4))
        applied_controls(self.record, np.ascontiguousarray(states, dtype=np.float64), rows, out)
        return out
