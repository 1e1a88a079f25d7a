"""The parking task over B environments: starts, actions, rewards and episode ends.

:class:`ParkingTask` sits between the physics (:class:`~mm_envs.envs.world.World`) and
the thin environment faces (PettingZoo ``ParallelEnv``, Gymnasium ``Env`` and
``VectorEnv``). Every array has a leading batch axis B and a robot axis n; the faces
only convert to their own conventions (dicts per agent, concatenated vectors).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from mm_envs._jit import JIT
from mm_envs.avoidance import FAMILIES
from mm_envs.lyapunov import unpack_params
from mm_envs.scenario import Scenario, ScenarioError, load_scenario

from . import _kernels
from .config import EnvConfig
from .guide import GuideField, guide_observation
from .rewards import cost_thresholds, prepare_controls, task_step
from .world import World

__all__ = ["VIOLATIONS", "ParkingTask", "StepBatch"]

# names of the ``violation`` codes: the avoidance families, then a numerical failure
VIOLATIONS: tuple[str, ...] = (*FAMILIES, "integration")


class StepBatch:
    """Fresh arrays of one step of B envs (safe to keep: nothing here is reused).

    :ivar obs: (B, n, D) float32 observations.
    :ivar rewards: (B, n) float64 (0 for robots that were not active).
    :ivar terminated: (B, n) bool, this step.
    :ivar truncated: (B, n) bool, this step.
    :ivar cost: (B, n) float64 in {0, 1}.
    :ivar reference: (B, n, 4) float32, the action that follows the LbCS.
    :ivar phys: (B, n, 12) float64: L_i, family minima (7), u_LbCS (4).
    :ivar is_success: (B, n) bool, parked during this episode.
    :ivar violation: (B, n) int64, index into :data:`VIOLATIONS` or -1.
    """

    __slots__ = ("obs", "rewards", "terminated", "truncated", "cost", "reference", "phys", "is_success", "violation")

    def __init__(self, B: int, n: int, D: int) -> None:
        self.obs = np.empty((B, n, D), dtype=np.float32)
        self.rewards = np.zeros((B, n))
        self.terminated = np.zeros((B, n), dtype=np.bool_)
        self.truncated = np.zeros((B, n), dtype=np.bool_)
        self.cost = np.zeros((B, n))
        self.reference = np.zeros((B, n, 4), dtype=np.float32)
        self.phys = np.empty((B, n, 12))
        self.is_success = np.zeros((B, n), dtype=np.bool_)
        self.violation = np.full((B, n), -1, dtype=np.int64)


@njit(**JIT)
def _step_kernel(
    physics,
    actions,
    advance,
    observe,
    active,
    clipped,
    L_prev,
    guide,
    guide_h,
    G_prev,
    steps,
    is_success,
    violation,
    tconst,
    X,
    controls,
    frozen,
    flat,
    cfg,
    norm,
    opts,
    H,
    K1,
    stats,
    phys,
    event,
    obs,
    out_obs,
    out_phys,
    rewards,
    terminated,
    truncated,
    cost,
    reference,
    out_success,
    out_violation,
):
    """One step of the task in one compiled call (a Python call into numba costs ~0.2 us
    per argument, so the three stages are not called separately from Python):
    :func:`~mm_envs.envs.rewards.prepare_controls`, the world's physics
    (:func:`mm_envs.envs._kernels.step_batch`), then
    :func:`~mm_envs.envs.rewards.task_step`, and copies of the results into the fresh
    ``out_*`` arrays. ``actions`` None: no new actions (a reset). ``tconst`` =
    (scale (4), reward weights (6), cost thresholds (7), step limit, end_on_failure,
    residual, action dead band, observe_guide (0/1), offset of the guide features).
    ``physics`` False: the controls and the physics are already done (by the threaded
    physics kernel); only the bookkeeping runs. Returns False, with nothing changed, if
    an action is not finite.
    """
    scale = tconst[0:4]
    if physics:
        if actions is not None:
            if not prepare_controls(actions, active, scale, tconst[20], clipped, controls):
                return False
        P = unpack_params(flat)
        scr = _kernels._scratch(X.shape[1])
        _kernels._step_rows(
            0,
            X.shape[0],
            X,
            controls,
            frozen,
            advance,
            observe,
            P,
            cfg,
            norm,
            opts,
            H,
            K1,
            stats,
            phys,
            event,
            obs,
            scr,
        )
    task_step(
        advance,
        active,
        clipped,
        phys,
        event,
        L_prev,
        X,
        guide,
        guide_h,
        G_prev,
        steps,
        int(tconst[17]),
        tconst[4:10],
        tconst[18] > 0.5,
        tconst[19] > 0.5,
        scale,
        tconst[10:17],
        rewards,
        terminated,
        truncated,
        is_success,
        violation,
        cost,
        reference,
    )
    if tconst[21] > 0.5:
        guide_observation(guide, guide_h, X, norm, obs, int(tconst[22]))
    out_obs[...] = obs
    out_phys[...] = phys
    out_success[...] = is_success
    out_violation[...] = violation
    return True


class ParkingTask:
    """B parking episodes of one scenario, stepped together.

    :param config: the environment configuration (:class:`EnvConfig`).
    :param num_envs: batch size B.
    :param parallel: passed to :class:`World` (numba threads over the batch).
    """

    def __init__(self, config: EnvConfig, num_envs: int = 1, parallel: bool = False) -> None:
        self.config = config
        self.num_envs = int(num_envs)
        self._parallel = parallel
        self._weights = np.array(
            [
                config.reward_weights.progress,
                config.reward_weights.parking,
                config.reward_weights.violation,
                config.reward_weights.effort,
                config.reward_weights.guide,
                config.reward_weights.progress_offset,
            ]
        )
        self._scale = np.array(config.action_scale)
        self._cost_threshold = cost_thresholds(config.avoidance_scales, config.safety_margin)
        self._residual = config.action_mode == "residual"
        self._tconst = np.concatenate(
            [
                self._scale,
                self._weights,
                self._cost_threshold,
                [
                    config.step_limit,
                    float(config.end_on_failure),
                    float(self._residual),
                    config.action_deadband,
                    float(config.observe_guide),
                    float(_kernels.own_obs_size(config.observe_reference)),
                ],
            ]
        )
        self.set_scenario(load_scenario(config.scenario))

    # ------------------------------------------------------------------ scenario

    def set_scenario(self, scenario: Scenario) -> None:
        """Use ``scenario`` from the next reset on (same number of robots once spaces exist)."""
        if hasattr(self, "scenario") and scenario.n_robots != self.n:
            raise ValueError(
                f"options['scenario']: {scenario.name!r} has {scenario.n_robots} robots but this environment was built "
                f"for {self.n}; the observation and action spaces cannot change. Make a new environment instead."
            )
        rs = self.config.random_start
        if rs and scenario.random_start is None:
            raise ValueError(f"random_start=True but scenario {scenario.name!r} has no [random_start] table")
        self.scenario = scenario
        self.random = scenario.random_start is not None if rs is None else rs
        self.n = n = scenario.n_robots
        self.world = World(scenario, self.config, self.num_envs, parallel=self._parallel)
        self.obs_dim = self.world.obs_dim
        B = self.num_envs
        self.active = np.zeros((B, n), dtype=np.bool_)
        self.is_success = np.zeros((B, n), dtype=np.bool_)
        self.violation = np.full((B, n), -1, dtype=np.int64)
        self.steps = np.zeros(B, dtype=np.int64)
        self.L_prev = np.zeros((B, n))
        self.G_prev = np.zeros((B, n))
        if self.config.reward_weights.guide != 0.0 or self.config.observe_guide:
            self.guide: GuideField | None = GuideField(scenario)
            self._guide_values, self._guide_h = self.guide.values, self.guide.h
        else:  # not read by the kernel
            self.guide = None
            self._guide_values, self._guide_h = np.zeros((n, 2, 2)), 1.0
        self._clipped = np.zeros((B, n, 4))
        self._all = np.ones(B, dtype=np.bool_)
        self._none = np.zeros(B, dtype=np.bool_)
        self._initial = scenario.initial_state()
        self._initial.setflags(write=False)

    # ------------------------------------------------------------------ starts

    def start_state(self, rng: np.random.Generator) -> np.ndarray:
        """One start (n, 9): a draw of the scenario's start distribution, or its fixed start."""
        if self.random:
            return np.asarray(self.scenario.sample_start(rng), dtype=np.float64)
        return self._initial

    def apply_options(self, options: dict[str, Any] | None, batch: bool = False) -> np.ndarray | None:
        """Handle reset ``options``: ``"scenario"`` switches the scenario, ``"state"`` is
        an exact start (n, 9) (or (B, n, 9) when ``batch``), validated to lie in D(L).

        Returns the validated start states (k, n, 9) or None. Unknown keys warn.
        """
        if not options:
            return None
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {options!r}")
        unknown = sorted(set(options) - {"state", "scenario", "reset_mask"})
        if unknown:
            import warnings

            warnings.warn(
                f"reset options: ignoring unknown key(s) {unknown}; known: ['scenario', 'state']", stacklevel=3
            )
        if "scenario" in options and options["scenario"] is not None:
            sc = load_scenario(options["scenario"])
            if sc is not self.scenario:
                self.set_scenario(sc)
        if "state" not in options or options["state"] is None:
            return None
        s = np.asarray(options["state"], dtype=np.float64)
        n = self.n
        if s.shape == (n, 9):
            s = s[None]
        elif not (batch and s.shape == (self.num_envs, n, 9)):
            want = f"({n}, 9)" + (f" or ({self.num_envs}, {n}, 9)" if batch else "")
            raise ValueError(
                f"options['state'] must have shape {want} (rows x, y, th1, th2, th3, v, w1, w2, w3), got {s.shape}"
            )
        if not np.isfinite(s).all():
            raise ValueError("options['state'] contains NaN or inf")
        for k in range(s.shape[0]):
            try:
                self.scenario.with_start(s[k])
            except ScenarioError as exc:
                raise ScenarioError(
                    exc.source, [f"options['state']{'' if s.shape[0] == 1 else f'[{k}]'}: {p}" for p in exc.problems]
                ) from None
        return s

    # ------------------------------------------------------------------ reset / step

    def load(self, rows: np.ndarray | None, states: np.ndarray) -> None:
        """Start new episodes in the rows ``rows`` (bool (B,), or None for every row) from
        ``states`` (k, n, 9); they are observed by the next :meth:`step` with ``observe=rows``
        (which, with ``wrap_heading`` ``"start"`` or ``"always"``, first shifts each start
        heading th1 by a multiple of 2 pi into [p3 - pi, p3 + pi): the same pose)."""
        self.world.load(rows, states)
        if rows is None:
            rows = ...
        self.active[rows] = True
        self.is_success[rows] = False
        self.violation[rows] = -1
        self.steps[rows] = 0

    def reset(self, rows: np.ndarray | None, states: np.ndarray) -> StepBatch:
        """Start new episodes in the rows ``rows`` (bool (B,), or None for every row) and observe them."""
        self.load(rows, states)
        return self.step(None, advance=self._none, observe=self._all if rows is None else rows)

    def step(
        self, actions: np.ndarray | None, advance: np.ndarray | None = None, observe: np.ndarray | None = None
    ) -> StepBatch:
        """One control interval for the rows ``advance`` (default all); actions (B, n, 4) in [-1, 1].

        Rows in ``observe`` (just :meth:`load`-ed) are observed, not advanced; their
        rewards are 0. Raises ``ValueError`` if an action is NaN or inf; values outside
        [-1, 1] are clipped.
        """
        w = self.world
        if advance is None:
            advance = self._all
        if observe is None:
            observe = self._none
        B, n = self.num_envs, self.n
        out = StepBatch.__new__(StepBatch)
        out.obs = np.empty(w.obs.shape, dtype=np.float32)
        out.phys = np.empty(w.phys.shape)
        out.rewards = np.empty((B, n))
        out.terminated = np.empty((B, n), dtype=np.bool_)
        out.truncated = np.empty((B, n), dtype=np.bool_)
        out.cost = np.empty((B, n))
        out.reference = np.empty((B, n, 4), dtype=np.float32)
        out.is_success = np.empty((B, n), dtype=np.bool_)
        out.violation = np.empty((B, n), dtype=np.int64)
        if w.parallel:
            # the threaded physics kernel is its own call; the bookkeeping stays serial
            if actions is not None and not prepare_controls(
                actions, self.active, self._scale, self.config.action_deadband, self._clipped, w.controls
            ):
                self._bad_action(actions)
            w.step(advance, observe)
        ok = _step_kernel(
            not w.parallel,
            actions,
            advance,
            observe,
            self.active,
            self._clipped,
            self.L_prev,
            self._guide_values,
            self._guide_h,
            self.G_prev,
            self.steps,
            self.is_success,
            self.violation,
            self._tconst,
            *w.kernel_args,
            out.obs,
            out.phys,
            out.rewards,
            out.terminated,
            out.truncated,
            out.cost,
            out.reference,
            out.is_success,
            out.violation,
        )
        if not ok:
            self._bad_action(actions)
        return out

    @staticmethod
    def _bad_action(actions: np.ndarray) -> None:
        bad = np.argwhere(~np.isfinite(actions))[0]
        raise ValueError(
            f"action contains NaN or inf (first at batch {bad[0]}, robot {bad[1]}, channel {bad[2]}): "
            f"{actions[tuple(bad[:2])]}"
        )

    @property
    def time(self) -> np.ndarray:
        """Simulated time of every env (B,) [s]."""
        return self.steps * self.config.dt


def violation_name(code: int) -> str | None:
    """The name in :data:`VIOLATIONS` of a violation code, None for -1."""
    return None if code < 0 else VIOLATIONS[code]
