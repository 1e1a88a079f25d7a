"""The parking task over B environments: starts, actions, rewards and episode ends.

:class:`ParkingTask` sits between the physics (:class:`~mm_envs.envs.world.World`) and
the thin environment faces (PettingZoo ``ParallelEnv``, Gymnasium ``Env`` and
``VectorEnv``). Every array has a leading batch axis B and a robot axis n; the faces
only convert to their own conventions (dicts per agent, concatenated vectors).
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from numba import njit

from mm_envs.core._jit import JIT, JIT_NOALLOC
from mm_envs.core.approach import via_point_bound
from mm_envs.core.domain import check_scenario, load_scenario, sample_start, with_start
from mm_envs.core.generate import LayoutFamily, bundled_families, family_of
from mm_envs.core.layout import ROUTE_NODES, VIOLATIONS, pack_params, scenario_params
from mm_envs.scenario import Scenario, ScenarioError

from . import physics
from .actions import filter_observation, prepare_controls
from .config import EnvConfig, task_record
from .guide import GuideField, guide_distance, guide_observation
from .records import (
    NORM_PER_ROBOT,
    NORM_TARGET_TRIG,
    PHYS_CONTROLS,
    PHYS_L,
    PHYS_L_END,
    PHYS_MINIMA,
    PHYS_SIZE,
    PHYS_U_LBCS,
    TC_ACTION_SCALE,
    TC_COST_THRESHOLD,
    TC_DEADBAND,
    TC_END_ON_FAILURE,
    TC_FILTER_ALPHA,
    TC_FILTER_OFFSET,
    TC_GUIDE_OFFSET,
    TC_OBSERVE_GUIDE,
    TC_OBSERVE_TIME,
    TC_RESIDUAL,
    TC_SHAPING,
    TC_STEP_LIMIT,
    TC_TIME_OFFSET,
    TC_WEIGHTS,
    W_GUIDE,
    WR_CFG,
    WR_CONTROLS,
    WR_EVENT,
    WR_NORM,
    WR_OBS,
    WR_PARAMS,
    WR_PHYS,
    WR_PRESENT,
    WR_STATE,
    OutRec,
    TaskRec,
)
from .rewards import agent_cost, agent_reward
from .termination import agent_failed, agent_parked, env_failed, episode_end
from .world import World, world_records

__all__ = ["VIOLATIONS", "EpisodeState", "ParkingTask", "StepBatch", "UnknownScenarioError"]

# EnvConfig.layout_split -> LayoutFamily.split's name
_FAMILY_SPLITS = {"train": "train", "heldout": "test"}
# with a layout family, each env holds the guide fields of its layout: refused above this [bytes]
GUIDE_MEMORY = 2 * 2**30


# the one background thread that generates the layouts of upcoming episodes (every task's), and
# the process it belongs to: a forked child (multiprocessing, a subprocess vector env) has no
# copy of the thread, so it makes its own, and its tasks' pending layouts of the parent's
# thread are generated again (ParkingTask.set_layouts)
_PREFETCH: tuple[ThreadPoolExecutor, int] | None = None


def _prefetcher() -> ThreadPoolExecutor:
    """The background thread of this process (made on first use)."""
    global _PREFETCH
    if _PREFETCH is None or _PREFETCH[1] != os.getpid():
        _PREFETCH = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mm-envs-layouts"), os.getpid()
    return _PREFETCH[0]


class UnknownScenarioError(FileNotFoundError, ValueError):
    """A ``scenario`` that is no bundled scenario, no layout family and no file (an
    ``OSError`` as the scenario loader's, and a ``ValueError`` as every bad option)."""


class EpisodeState:
    """Mixin of the env faces: ``copy.deepcopy`` and ``pickle`` keep the episode.

    A copy holds the whole state of the face (its :class:`ParkingTask` arrays, generator,
    live agents and last results), not its constructor arguments (as Gymnasium's
    ``EzPickle`` would rebuild), so it continues step for step like the original. The
    renderer (a window or a figure) is not copied; the copy makes its own on demand.
    """

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


class StepBatch:
    """Fresh arrays of one step of B envs (safe to keep: nothing here is reused).

    :ivar obs: (B, n, D) float32 observations.
    :ivar rewards: (B, n) float64 (0 for robots that were not active).
    :ivar terminated: (B, n) bool, this step.
    :ivar truncated: (B, n) bool, this step.
    :ivar cost: (B, n) float64 in {0, 1}.
    :ivar reference: (B, n, 4) float32, ``info["reference_action"]``: clip(u_LbCS / scale,
        -1, 1) in acceleration mode, 0 in residual mode (docs/environments.md, Info).
    :ivar phys: (B, n, 13) float64: L_i, family minima (7), u_LbCS (4), L_i at the
        interval's end under the goal it began with.
    :ivar is_success: (B, n) bool, parked during this episode.
    :ivar violation: (B, n) int64, index into :data:`VIOLATIONS` or -1.
    :ivar present: (B, n) bool, the robot exists in this episode (False: dropped at the
        reset, docs/environments.md, Robot subsets and robot dropout).
    """

    __slots__ = (
        "obs",
        "rewards",
        "terminated",
        "truncated",
        "cost",
        "reference",
        "phys",
        "is_success",
        "violation",
        "present",
    )

    @property
    def lyapunov(self) -> np.ndarray:
        """(B, n) each robot's L_i = H_i + F_i R_i (a view of ``phys``)."""
        return self.phys[:, :, PHYS_L]

    @property
    def avoidance_minima(self) -> np.ndarray:
        """(B, n, 7) each robot's minimum of every family, FAMILIES order (a view of ``phys``)."""
        return self.phys[:, :, PHYS_MINIMA]

    @property
    def u_lbcs(self) -> np.ndarray:
        """(B, n, 4) u_LbCS at the state after the step, 0 for a stopped robot (a view of ``phys``)."""
        return self.phys[:, :, PHYS_CONTROLS]

    def record(self) -> tuple[np.ndarray, ...]:
        """The arrays as the task kernel's out record: a plain tuple in the field order of
        :class:`~mm_envs.envs.records.OutRec` (whose field names are these attributes)."""
        return (
            self.obs,
            self.phys,
            self.rewards,
            self.terminated,
            self.truncated,
            self.cost,
            self.reference,
            self.is_success,
            self.violation,
            self.present,
        )

    def __init__(self, B: int, n: int, D: int) -> None:
        self.obs = np.empty((B, n, D), dtype=np.float32)
        self.rewards = np.zeros((B, n))
        self.terminated = np.zeros((B, n), dtype=np.bool_)
        self.truncated = np.zeros((B, n), dtype=np.bool_)
        self.cost = np.zeros((B, n))
        self.reference = np.zeros((B, n, 4), dtype=np.float32)
        self.phys = np.empty((B, n, PHYS_SIZE))
        self.is_success = np.zeros((B, n), dtype=np.bool_)
        self.violation = np.full((B, n), -1, dtype=np.int64)
        self.present = np.ones((B, n), dtype=np.bool_)


@njit(**JIT_NOALLOC)
def _bookkeeping(advance, task, world, guide, out):
    """Rewards, costs, reference actions and episode ends of every env after the physics
    (in place on the task record's (B, n) arrays; writes the out record's rewards,
    terminated, truncated, cost and reference). Rows not advanced (just reset) get
    reward 0 and start their progress and guide potentials."""
    t = TaskRec(*task)
    o = OutRec(*out)
    active, clipped, L_prev, G_prev, steps = t.active, t.clipped, t.L_prev, t.G_prev, t.steps
    is_success, violation, tconst = t.is_success, t.violation, t.tconst
    X, phys, event = world[WR_STATE], world[WR_PHYS], world[WR_EVENT]
    values, gh = guide
    rewards, terminated, truncated, cost, reference = o.rewards, o.terminated, o.truncated, o.cost, o.reference
    weights = tconst[TC_WEIGHTS : TC_WEIGHTS + 6]
    shaping = tconst[TC_SHAPING : TC_SHAPING + 2]
    threshold = tconst[TC_COST_THRESHOLD : TC_COST_THRESHOLD + 7]
    residual = tconst[TC_RESIDUAL] > 0.5
    end_on_failure = tconst[TC_END_ON_FAILURE] > 0.5
    step_limit = int(tconst[TC_STEP_LIMIT])
    guided = weights[W_GUIDE] != 0.0
    B, n = phys.shape[0], phys.shape[1]
    for b in range(B):
        for i in range(n):
            cost[b, i] = agent_cost(phys[b, i], threshold)
            for k in range(4):
                reference[b, i, k] = (
                    0.0 if residual else min(1.0, max(-1.0, phys[b, i, PHYS_U_LBCS + k] / tconst[TC_ACTION_SCALE + k]))
                )
        if not advance[b]:
            for i in range(n):
                rewards[b, i] = 0.0
                terminated[b, i] = False
                truncated[b, i] = False
                L_prev[b, i] = phys[b, i, PHYS_L]  # a row just reset: the start of its episode
                if guided:
                    G_prev[b, i] = guide_distance(values, gh, b, i, X[b, i, 0], X[b, i, 1])
            continue
        steps[b] += 1
        env_fail = env_failed(event, active, b)
        at_limit = steps[b] >= step_limit
        for i in range(n):
            L = phys[b, i, PHYS_L]
            if not active[b, i]:
                rewards[b, i] = 0.0
                terminated[b, i] = False
                truncated[b, i] = False
                L_prev[b, i] = L
                continue
            ev = event[b, i]
            parked = agent_parked(ev)
            failed = agent_failed(ev)
            dG = 0.0
            if guided:
                G = guide_distance(values, gh, b, i, X[b, i, 0], X[b, i, 1])
                dG = G_prev[b, i] - G
                G_prev[b, i] = G
            term, trunc = episode_end(ev, env_fail, end_on_failure, at_limit)
            # the progress over the interval under one goal (PHYS_L_END: a staged approach's switch)
            L_end = phys[b, i, PHYS_L_END]
            rewards[b, i] = agent_reward(weights, shaping, L_prev[b, i], L_end, clipped[b, i], dG, parked, failed, term)
            if parked:
                is_success[b, i] = True
            if failed:
                violation[b, i] = ev
            terminated[b, i] = term
            truncated[b, i] = trunc
            if term or at_limit:
                active[b, i] = False
            L_prev[b, i] = L


@njit(**JIT_NOALLOC)
def time_observation(steps, step_limit, obs, offset):
    """Every agent's time-remaining entry ``obs[:, :, offset]``: 2 (step_limit - steps[b])
    / step_limit - 1, 1 at a reset and -1 on the step that reaches the limit.

    :param steps: (B,) control intervals of each env's episode.
    :param step_limit: the episode's step limit (``EnvConfig.step_limit``).
    :param obs: (B, n, D) observations, written in place.
    :param offset: index of the entry (``ObservationLayout.time``).
    """
    for b in range(obs.shape[0]):
        v = max(-1.0, min(1.0, 2.0 * (step_limit - steps[b]) / step_limit - 1.0))
        for i in range(obs.shape[1]):
            obs[b, i, offset] = v


@njit(**JIT)
def _step_kernel(physics_here, actions, advance, observe, task, guide, world, out):
    """One step of the task in one compiled call (a Python call into numba costs ~0.2 us
    per argument, so the stages are not called separately from Python): the actions
    (:func:`~mm_envs.envs.actions.prepare_controls`), the world's physics
    (:func:`mm_envs.envs.physics.step_world`), the bookkeeping (rewards, costs, episode
    ends), the guide features, then copies of the results into the fresh out record
    ``out``. ``task`` and ``out`` are plain tuples in the field order of
    :class:`~mm_envs.envs.records.TaskRec` and :class:`~mm_envs.envs.records.OutRec`
    (named on entry), ``guide`` is ``(values, h)``, ``world`` the world record.
    ``actions`` None: no new actions (a reset). ``physics_here`` False: the controls and
    the physics are already done (by the threaded physics kernel); only the bookkeeping
    runs. Returns False, with nothing changed, if an action is not finite.
    """
    t = TaskRec(*task)
    o = OutRec(*out)
    tconst = t.tconst
    if physics_here:
        if actions is not None:
            scale = tconst[TC_ACTION_SCALE : TC_ACTION_SCALE + 4]
            deadband, alpha = tconst[TC_DEADBAND], tconst[TC_FILTER_ALPHA]
            if not prepare_controls(
                actions, t.active, advance, scale, deadband, alpha, t.filtered, t.clipped, world[WR_CONTROLS]
            ):
                return False
        X = world[WR_STATE]
        scr = physics.make_scratch(X.shape[1], physics.obstacle_candidates(world[WR_PARAMS], world[WR_CFG]))
        physics.step_world(world, advance, observe, scr, 0, X.shape[0])
    _bookkeeping(advance, task, world, guide, out)
    obs = world[WR_OBS]
    if tconst[TC_OBSERVE_GUIDE] > 0.5:
        values, gh = guide
        guide_observation(values, gh, world[WR_STATE], world[WR_NORM], obs, int(tconst[TC_GUIDE_OFFSET]))
    if tconst[TC_FILTER_OFFSET] >= 0.0:
        filter_observation(t.filtered, obs, int(tconst[TC_FILTER_OFFSET]))
    if tconst[TC_OBSERVE_TIME] > 0.5:
        time_observation(t.steps, tconst[TC_STEP_LIMIT], obs, int(tconst[TC_TIME_OFFSET]))
    # an absent robot (robot dropout) observes the empty observation, the task's blocks too
    present = world[WR_PRESENT]
    for b in range(obs.shape[0]):
        for i in range(obs.shape[1]):
            if not present[b, i]:
                for k in range(obs.shape[2]):
                    obs[b, i, k] = 0.0
    o.obs[...] = obs
    o.phys[...] = world[WR_PHYS]
    o.is_success[...] = t.is_success
    o.violation[...] = t.violation
    o.present[...] = world[WR_PRESENT]
    return True


class ParkingTask:
    """B parking episodes of one scenario, stepped together: the batched task API.

    Every environment face is a thin view of one ParkingTask, and evaluation code (the
    benchmark) steps it directly: :meth:`reset` / :meth:`load` start episodes in chosen
    rows from given states, :meth:`step` advances the live rows with actions (B, n, 4)
    and returns a fresh :class:`StepBatch`; :attr:`active` (B, n) marks the agents whose
    episode goes on, :attr:`is_success` and :attr:`violation` (codes of
    :data:`~mm_envs.core.layout.VIOLATIONS`, -1 none) accumulate over the episode,
    :attr:`state` is the physical state and :attr:`layout` the observation layout.

    :param config: the environment configuration (:class:`EnvConfig`).
    :param num_envs: batch size B.
    :param parallel: passed to :class:`World` (numba threads over the batch).
    """

    def __init__(self, config: EnvConfig, num_envs: int = 1, parallel: bool = False) -> None:
        self.config = config
        self.num_envs = int(num_envs)
        self._parallel = parallel
        #: the layout family of ``config.scenario`` (None: a fixed scenario)
        self.family: LayoutFamily | None = family_of(config.scenario)
        if self.family is None:
            try:
                scenario = load_scenario(config.scenario)
            except FileNotFoundError as exc:
                if isinstance(config.scenario, str) and not str(config.scenario).endswith(".toml"):
                    raise UnknownScenarioError(
                        f"scenario: {exc}, nor one of the bundled layout families {bundled_families()}"
                    ) from None
                raise
            self.set_scenario(self._robots_of(scenario))
            return
        split = config.layout_split
        first = 0 if split == "all" else self.family.seeds(_FAMILY_SPLITS[split], 1)[0]
        # each env's layout stream (_episode_layout_seed): the generator it was drawn from, the
        # stream, the next episode's seed (-1: none drawn), and the layouts being generated
        B = self.num_envs
        self._layout_src: list[Any] = [None] * B
        self._layout_rngs: list[np.random.Generator | None] = [None] * B
        self._next_seed = np.full(B, -1, dtype=np.int64)
        self._pending: dict[int, tuple[Future, int]] = {}  # seed -> (its generation, the process)
        o = self.family.options
        q_max, K_max = o.obstacles, o.bays * max(len(r.bay) for r in self.family.scenario(first).robots)
        # refused once, by the family's settings, before any layout's records are made
        if config.approach_route and via_point_bound(q_max, K_max) > ROUTE_NODES:
            raise ValueError(
                f"approach_route=True: a layout of the family {self.family.name!r} ({q_max} obstacles, "
                f"{K_max} bay lines) may have {via_point_bound(q_max, K_max)} via-points, more than the "
                f"{ROUTE_NODES} a route holds; use fewer obstacles or bays, or approach_route=False"
            )
        self.set_scenario(*self._layout(first), layout_seed=first)

    # ------------------------------------------------------------------ layout families

    @property
    def guided(self) -> bool:
        """The config needs the guide field (the guide reward or its observation)."""
        return self.config.reward_weights.guide != 0.0 or self.config.observe_guide

    def _layout(self, layout_seed: int) -> tuple[Scenario, GuideField | None]:
        """Layout ``layout_seed`` of the family, with the config's ``robots``, its world records
        made, and its guide field when the config needs one (None otherwise)."""
        assert self.family is not None
        sc = self._robots_of(self.family.scenario(layout_seed))
        world_records(self.config, sc)
        return sc, (GuideField(sc) if self.guided else None)

    def _capacity(self, scenario: Scenario) -> tuple[int, int]:
        """The largest parameter and norm records of the family's layouts: ``scenario``'s, with
        room for every obstacle and every bay line the family's settings allow."""
        assert self.family is not None
        o = self.family.options
        head = int(scenario.n_robots), len(scenario.obstacles), len(scenario.segments)
        lines = o.bays * max(len(r.bay) for r in scenario.robots)
        q_max, K_max = max(o.obstacles, head[1]), max(lines, head[2])
        size = pack_params(scenario_params(scenario)).size + 3 * (q_max - head[1]) + 10 * (K_max - head[2])
        return size, NORM_TARGET_TRIG + NORM_PER_ROBOT * head[0] + K_max

    def scenario_of(self, env: int) -> Scenario:
        """The scenario (the current layout, with a family) of env ``env``.

        :param env: the env's row.
        """
        return self.scenarios[env]

    def draw_layout_seed(self, rng: np.random.Generator) -> int:
        """A layout seed of the config's ``layout_split``, drawn from ``rng``: uniform integers
        in [0, :data:`~mm_envs.core.generate.LAYOUT_SEEDS`) until one falls in the split (a single draw for ``"all"``).

        :param rng: the env's generator (its reset's).
        """
        split = self.config.layout_split
        return LayoutFamily.draw_seed(rng, "all" if split == "all" else _FAMILY_SPLITS[split])

    def _episode_layout_seed(self, env: int, rng: np.random.Generator) -> int:
        """The layout seed of env ``env``'s next episode: the next draw of its layout stream.

        The stream is a generator seeded by one draw from ``rng`` (the env's), at the first
        reset after ``rng`` was made or reseeded, so that the layouts of env ``env``'s episodes
        are a function of its reset seed alone; its next layout is drawn one episode ahead and
        generated in a background thread while the episode runs (the kernels release the GIL),
        which changes what runs when, never which layout an episode gets.
        """
        if self._layout_src[env] is not rng:  # a new or reseeded generator: a new stream
            self._layout_src[env] = rng
            self._layout_rngs[env] = np.random.default_rng(int(rng.integers(2**63)))
            self._next_seed[env] = -1
        stream = self._layout_rngs[env]
        s = self._next_seed[env]
        if s < 0:
            s = self.draw_layout_seed(stream)
        ahead = self.draw_layout_seed(stream)
        self._next_seed[env] = ahead
        if ahead not in self._pending:
            self._pending[ahead] = (_prefetcher().submit(self._layout, ahead), os.getpid())
        return s

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_pending"] = {}  # background generations: a copy generates its layouts itself
        return state

    def check_layout_seed(self, value: Any, where: str = "options['layout_seed']") -> int:
        """``value`` as a layout seed of the config's split, or one ``ValueError`` naming it.

        :param value: the layout seed asked for.
        :param where: the name of the value in the error.
        """
        if self.family is None:
            raise ValueError(
                f"{where}: a layout seed needs a layout family as the scenario (one of "
                f"{bundled_families()} or a family file), got scenario {self.scenario.name!r}"
            )
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{where} must be an integer >= 0, got {value!r}")
        s = int(value)
        split = self.config.layout_split
        if split != "all" and LayoutFamily.split(s) != _FAMILY_SPLITS[split]:
            other = "heldout" if split == "train" else "train"
            raise ValueError(
                f"{where}: layout {s} of {self.family.name!r} is a {other} layout, and this env has "
                f"layout_split={split!r}; pass layout_split={other!r} or 'all' to run it"
            )
        return s

    def set_layouts(self, rows: np.ndarray, layout_seeds: Any) -> None:
        """Give the envs ``rows`` (int indices) the family's layouts ``layout_seeds`` (one per
        row), from their next :meth:`load` on.

        :param rows: env indices (k,).
        :param layout_seeds: k layout seeds of the config's split (:meth:`check_layout_seed`).
        """
        for b, seed in zip(np.asarray(rows).tolist(), layout_seeds, strict=True):
            s = self.check_layout_seed(seed, "layout_seed")
            pending = self._pending.pop(s, None)
            if s == self.layout_seeds[b]:
                continue
            if pending is not None and pending[1] == os.getpid():
                sc, guide = pending[0].result()
            else:  # none, or one of a parent process's thread (never done here)
                sc, guide = self._layout(s)
            self.world.set_scenario(b, sc)
            if guide is not None:  # the family's workspace is fixed, so is its grid
                self._guide_values[b] = guide.values
            self.guides[b] = guide
            self.scenarios[b] = sc
            self.layout_seeds[b] = s

    def new_layouts(self, rows: np.ndarray, rng: Any, layout_seed: Any = None) -> None:
        """The layouts of the next episodes of the envs ``rows`` (bool (B,)): ``layout_seed``
        (None: the next of each env's layout stream, drawn from its generator,
        :meth:`_episode_layout_seed`; an int: that layout for every env; (B,) ints: one per
        env). Nothing happens without a family.

        :param rows: the envs that start an episode.
        :param rng: ``rng(b)`` is env b's generator.
        :param layout_seed: the reset option, or None.
        """
        if self.family is None:
            if layout_seed is not None:
                self.check_layout_seed(layout_seed)
            return
        idx = np.flatnonzero(rows)
        B = self.num_envs
        if layout_seed is None:
            seeds = [self._episode_layout_seed(int(b), rng(int(b))) for b in idx]
        elif isinstance(layout_seed, (list, tuple, np.ndarray)):
            arr = np.asarray(layout_seed)
            if arr.shape != (B,) or arr.dtype.kind not in "iu":
                raise ValueError(
                    f"options['layout_seed'] must be an integer >= 0 or {B} of them (one per env), got {layout_seed!r}"
                )
            seeds = [self.check_layout_seed(arr[b], f"options['layout_seed'][{b}]") for b in idx]
        else:
            seeds = [self.check_layout_seed(layout_seed)] * idx.size
        self.set_layouts(idx, seeds)

    def _robots_of(self, scenario: Scenario) -> Scenario:
        """The robots of ``scenario`` that the config's ``robots`` option keeps, its start
        and target posture checked in D(L) of the subset (stage 2 of loading)."""
        if self.config.robots is None:
            return scenario
        return check_scenario(scenario.subset(self.config.robots))

    # ------------------------------------------------------------------ scenario

    @property
    def scenario(self) -> Scenario:
        """The scenario of env 0 (with a layout family: its current layout; :meth:`scenario_of`)."""
        return self.scenarios[0]

    @scenario.setter
    def scenario(self, scenario: Scenario) -> None:
        # every env's (the records are :meth:`set_scenario`'s)
        self.scenarios = [scenario] * len(getattr(self, "scenarios", None) or [None])

    def set_scenario(self, scenario: Scenario, guide: GuideField | None = None, layout_seed: int = -1) -> None:
        """Use ``scenario`` from the next reset on (same number of robots once spaces exist).

        :param scenario: the scenario, in every env.
        :param guide: its guide field, if computed already (None: computed here when the
            config needs it).
        :param layout_seed: its layout seed in the family (-1: a fixed scenario).
        """
        if getattr(self, "scenarios", None) is not None and scenario.n_robots != self.n:
            raise ValueError(
                f"options['scenario']: {scenario.name!r} has {scenario.n_robots} robots but this environment was built "
                f"for {self.n}; the observation and action spaces cannot change. Make a new environment instead."
            )
        rs = self.config.random_start
        if rs and scenario.random_start is None:
            raise ValueError(f"random_start=True but scenario {scenario.name!r} has no [random_start] table")
        B = self.num_envs
        self.scenarios: list[Scenario] = [scenario] * B
        #: (B,) int64: each env's layout seed in the family (-1: a fixed scenario)
        self.layout_seeds = np.full(B, layout_seed, dtype=np.int64)
        self.random = scenario.random_start is not None if rs is None else rs
        self.n = n = scenario.n_robots
        capacity = None if self.family is None else self._capacity(scenario)
        self.world = World(scenario, self.config, B, parallel=self._parallel, capacity=capacity)
        self.layout = self.world.layout
        self.obs_dim = self.world.obs_dim
        self._tconst = task_record(self.config, n)
        self._scale = np.array(self.config.action_scale)
        self.active = np.zeros((B, n), dtype=np.bool_)
        self.is_success = np.zeros((B, n), dtype=np.bool_)
        self.violation = np.full((B, n), -1, dtype=np.int64)
        self.steps = np.zeros(B, dtype=np.int64)
        self.L_prev = np.zeros((B, n))
        self.G_prev = np.zeros((B, n))
        if self.guided:
            guide = guide if guide is not None else GuideField(scenario)
            if self.family is None:  # one row for every env (the kernels read row 0)
                self._guide_values, self._guide_h = guide.values[None], guide.h
            else:  # a row per env, each env's layout's (set_layouts)
                size = B * guide.values.size * guide.values.itemsize
                if size > GUIDE_MEMORY:
                    which = "observe_guide" if self.config.observe_guide else "reward_weights.guide"
                    raise ValueError(
                        f"{which}: the guide fields of {B} envs of the layout family {self.family.name!r} take "
                        f"{size / 2**30:.1f} GiB ({B} envs x {guide.values.shape[0]} robots x "
                        f"{guide.values.shape[1]} x {guide.values.shape[2]} nodes), more than "
                        f"{GUIDE_MEMORY / 2**30:g} GiB; use fewer envs, or switch {which} off"
                    )
                self._guide_values = np.empty((B, *guide.values.shape))
                self._guide_values[:] = guide.values
                self._guide_h = guide.h
            #: each env's guide field (:mod:`mm_envs.envs.guide`); None without the guide
            self.guides: list[GuideField | None] = [guide] * B
        else:  # not read by the kernel
            self.guides = [None] * B
            self._guide_values, self._guide_h = np.zeros((1, n, 2, 2)), 1.0
        self._clipped = np.zeros((B, n, 4))
        self._filtered = np.zeros((B, n, 4))  # the action filter's state, 0 at every reset
        self._all = np.ones(B, dtype=np.bool_)
        self._none = np.zeros(B, dtype=np.bool_)
        self._initial = scenario.initial_state()
        self._initial.setflags(write=False)
        # the task record (a plain tuple in TaskRec order, mm_envs.envs.records): every
        # array is updated in place, never rebound
        self._task_record = (
            self.active,
            self._clipped,
            self._filtered,
            self.L_prev,
            self.G_prev,
            self.steps,
            self.is_success,
            self.violation,
            self._tconst,
        )
        self._guide_record = (self._guide_values, float(self._guide_h))

    @property
    def guide(self) -> GuideField | None:
        """Env 0's guide field (:attr:`guides`: every env's), None without the guide."""
        return self.guides[0]

    # ------------------------------------------------------------------ starts

    def start_state(self, rng: np.random.Generator, env: int = 0) -> np.ndarray:
        """One start (n, 9) of env ``env``: a draw of its scenario's start distribution, or
        its fixed start."""
        sc = self.scenarios[env]
        if self.random:
            return np.asarray(sample_start(sc, rng), dtype=np.float64)
        return self._initial if self.family is None else sc.initial_state()

    def presence(self, rng: np.random.Generator) -> np.ndarray | None:
        """The robots of one new episode under ``robot_dropout`` p: (n,) bool, each robot
        absent with probability p, drawn from ``rng`` after the start; when every robot is
        dropped, one drawn uniformly stays, so that at least one is present. None with p = 0
        (every robot; ``rng`` is not touched, so the starts of a seed are those without
        dropout).

        :param rng: the episode's generator (the face's, seeded by its reset).
        """
        p = self.config.robot_dropout
        if p == 0.0:
            return None
        present = rng.random(self.n) >= p
        if not present.any():
            present[rng.integers(self.n)] = True
        return present

    def apply_options(
        self, options: dict[str, Any] | None, batch: bool = False, rows: np.ndarray | None = None, rng: Any = None
    ) -> np.ndarray | None:
        """Handle reset ``options``: ``"scenario"`` switches the scenario, ``"state"`` is
        an exact start (n, 9) (or (B, n, 9) when ``batch``), validated to lie in D(L).

        With a layout family, first the new layouts of the envs ``rows`` (bool (B,), None:
        every env): ``"layout_seed"`` (an int, or (B,) ints when ``batch``) or each env's
        draw from ``rng(b)``, its generator (:meth:`new_layouts`).

        Returns the validated start states (k, n, 9) or None. Other keys are ignored, as
        Gymnasium envs ignore the options they do not know (wrappers and test suites pass
        their own).
        """
        if options and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {options!r}")
        layout_seed = None if not options else options.get("layout_seed")
        if self.family is not None:
            if options and options.get("scenario") is not None:
                raise ValueError(
                    f"options['scenario']: this env draws the layouts of the family {self.family.name!r}; fix a layout "
                    f"with options['layout_seed'], or make an env of the scenario, got {options['scenario']!r}"
                )
            if layout_seed is not None and not batch and not isinstance(layout_seed, (int, np.integer)):
                self.check_layout_seed(layout_seed)  # one env: an int only
            self.new_layouts(self._all if rows is None else rows, rng, layout_seed)
        elif layout_seed is not None:
            self.check_layout_seed(layout_seed)
        if not options:
            return None
        if "scenario" in options and options["scenario"] is not None:
            sc = load_scenario(options["scenario"])
            if self.config.robots is not None:  # a fresh subset each time: the same one if equal
                sc = self.scenario if self._robots_of(sc) == self.scenario else self._robots_of(sc)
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
        envs = np.flatnonzero(self._all if rows is None else rows)
        for k in range(s.shape[0]):
            # checked in the layout of each env it starts (a fixed scenario: the one)
            if self.family is None:
                layouts = [self.scenario]
            else:
                layouts = [self.scenarios[b] for b in envs] if s.shape[0] == 1 else [self.scenarios[k]]
            for sc in {id(sc): sc for sc in layouts}.values():
                try:
                    with_start(sc, s[k])
                except ScenarioError as exc:
                    at = "" if s.shape[0] == 1 else f"[{k}]"
                    raise ScenarioError(exc.source, [f"options['state']{at}: {p}" for p in exc.problems]) from None
        return s

    # ------------------------------------------------------------------ reset / step

    def load(self, rows: np.ndarray | None, states: np.ndarray, present: np.ndarray | None = None) -> None:
        """Start new episodes in the rows ``rows`` (bool (B,), or None for every row) from
        ``states`` (k, n, 9); they are observed by the next :meth:`step` with ``observe=rows``
        (which, with ``wrap_heading`` ``"start"`` or ``"always"``, first shifts each start
        heading th1 by a multiple of 2 pi into [p3 - pi, p3 + pi): the same pose).

        :param rows: the rows, or None for every row.
        :param states: their start states (k, n, 9).
        :param present: (k, n) bool, the robots that exist in each new episode (robot
            dropout, :meth:`presence`); None: every robot. An absent robot is inactive from
            the start (reward 0, action ignored, never parked, never a violation) and no
            obstacle or neighbour of the others (:mod:`mm_envs.envs.physics`).
        """
        self.world.load(rows, states, present)
        if rows is None:
            rows = ...
        self.active[rows] = True if present is None else present
        self._filtered[rows] = 0.0
        self.is_success[rows] = False
        self.violation[rows] = -1
        self.steps[rows] = 0

    def reset(self, rows: np.ndarray | None, states: np.ndarray, present: np.ndarray | None = None) -> StepBatch:
        """Start new episodes in the rows ``rows`` (bool (B,), or None for every row) and
        observe them (``present``: as :meth:`load`)."""
        self.load(rows, states, present)
        return self.step(None, advance=self._none, observe=self._all if rows is None else rows)

    def step(
        self, actions: np.ndarray | None, advance: np.ndarray | None = None, observe: np.ndarray | None = None
    ) -> StepBatch:
        """One control interval for the rows ``advance`` (default all); actions (B, n, 4) in [-1, 1].

        Rows in ``observe`` (just :meth:`load`-ed) are observed, not advanced; their
        rewards are 0. Raises ``ValueError`` if an active robot's action is NaN or inf
        (inactive robots' actions are ignored); values outside [-1, 1] are clipped.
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
        out.present = np.empty((B, n), dtype=np.bool_)
        if w.parallel:
            # the threaded physics kernel is its own call; the bookkeeping stays serial
            tc = self._tconst
            if actions is not None and not prepare_controls(
                actions,
                self.active,
                advance,
                self._scale,
                tc[TC_DEADBAND],
                tc[TC_FILTER_ALPHA],
                self._filtered,
                self._clipped,
                w.controls,
            ):
                self._bad_action(actions)
            w.step(advance, observe)
        ok = _step_kernel(
            not w.parallel,
            actions,
            advance,
            observe,
            self._task_record,
            self._guide_record,
            w.record,
            out.record(),
        )
        if not ok:
            self._bad_action(actions)
        return out

    def check_actions(self, actions: np.ndarray, rows: np.ndarray) -> None:
        """Raise the error :meth:`step` would raise for a non-finite action of an active robot
        in the rows ``rows``, before anything changes (the faces call it before they load the
        next episodes of an autoreset step, whose rows' actions are ignored).

        :param actions: (B, n, 4) actions.
        :param rows: (B,) bool, the rows whose active robots' actions count.
        """
        if np.isfinite(np.sum(actions)):  # every entry finite: the step's usual case, one pass
            return
        live = self.active & rows[:, None]
        if not np.isfinite(actions[live]).all():
            self._bad_action(actions, live)

    def _bad_action(self, actions: np.ndarray, live: np.ndarray | None = None) -> None:
        live = self.active if live is None else live
        bad = np.argwhere(~np.isfinite(actions) & live[:, :, None])[0]
        raise ValueError(
            f"action contains NaN or inf (first at batch {bad[0]}, robot {bad[1]}, channel {bad[2]}): "
            f"{actions[tuple(bad[:2])]}"
        )

    @property
    def state(self) -> np.ndarray:
        """The physical state of every env (B, n, 9), rows (x, y, th1, th2, th3, v, w1, w2,
        w3): a read-only view, overwritten by every step (copy it to keep it)."""
        view = self.world.state.view()
        view.setflags(write=False)
        return view

    @property
    def time(self) -> np.ndarray:
        """Simulated time of every env (B,) [s]."""
        return self.steps * self.config.dt
