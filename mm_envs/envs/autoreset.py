"""What the batched faces share: per-env seeding and starts, reset masks, autoreset modes.

Both batched faces (the Gymnasium vector env and the batched multi-agent env) hold B
episodes of one :class:`~mm_envs.envs.task.ParkingTask`. Env i draws its starts from its
own generator, seeded with ``seed + i`` by ``reset(seed=seed)``, so that its episodes are
those of a separate env reset with that seed. ``AutoresetMode`` is Gymnasium's:
``NEXT_STEP`` resets an ended env on the step after it ended, ``SAME_STEP`` on the step
itself (the last observation and infos go to ``final_obs`` / ``final_info``), and
``DISABLED`` leaves it to ``reset(options={"reset_mask": mask})``. A start curriculum
(:mod:`mm_envs.envs.curriculum`) may move each drawn start, after the draw.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from mm_envs.core.domain import with_start
from mm_envs.scenario import ScenarioError

from .curriculum import StartCurriculum, check_progress
from .task import ParkingTask

__all__ = ["BatchLayouts", "BatchStarts", "StartCurriculumHooks", "autoreset_mode", "final_infos", "same_step_infos"]


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def autoreset_mode(value: Any) -> AutoresetMode:
    """An ``AutoresetMode`` from itself, its value (``"NextStep"``) or its name (``"next_step"``)."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        key = value.replace("_", "").lower()
        for mode in AutoresetMode:
            if key in (mode.value.lower(), mode.name.replace("_", "").lower()):
                return mode
    raise ValueError(f"autoreset_mode must be one of {[m.name for m in AutoresetMode]}, got {value!r}")


def check_num_envs(num_envs: Any) -> int:
    """``num_envs`` as a positive int, or ``ValueError`` naming the value."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    return int(num_envs)


class BatchStarts:
    """The start states of B envs of ``task``: one generator per env.

    :param task: the batched task (its ``num_envs``, scenario and start distribution).
    """

    def __init__(self, task: ParkingTask) -> None:
        self.task = task
        self.num_envs = task.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self.all = np.ones(self.num_envs, dtype=np.bool_)
        self.none = np.zeros(self.num_envs, dtype=np.bool_)
        self.started = np.zeros(self.num_envs, dtype=np.bool_)  # envs that have had a first episode
        self.curriculum: StartCurriculum | None = None
        self.progress = 0.0

    def set_curriculum(self, curriculum: StartCurriculum | None) -> None:
        """Move every drawn start through ``curriculum`` (``None``: the scenario's starts).

        :param curriculum: a :class:`~mm_envs.envs.curriculum.StartCurriculum`.
        """
        if curriculum is not None and not callable(curriculum):
            raise TypeError(f"curriculum must be a StartCurriculum (callable) or None, got {curriculum!r}")
        self.curriculum = curriculum

    def set_progress(self, progress: float) -> None:
        """The training progress in [0, 1] the curriculum is called with from now on.

        :param progress: the share of the run done.
        """
        self.progress = check_progress(progress)

    def rng(self, i: int) -> np.random.Generator:
        """Env i's generator (unseeded until a seed is given)."""
        if self._rngs[i] is None:
            self._rngs[i] = seeding.np_random()[0]
        return self._rngs[i]

    def seed(self, seed: int | list[int | None] | None, mask: np.ndarray) -> None:
        """Seed the envs of ``mask``: an int s seeds env i with s + i; a list gives one
        seed (or None) per env; None keeps the generators."""
        B = self.num_envs
        if seed is None:
            return
        if _is_int(seed):
            seeds: list[int | None] = [int(seed) + i for i in range(B)]
        elif isinstance(seed, (list, tuple)) and all(s is None or _is_int(s) for s in seed):
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"seed: a list of seeds must have num_envs = {B} entries, got {len(seeds)}")
        else:
            raise TypeError(f"seed must be None, an int or a list of num_envs = {B} ints (or None), got {seed!r}")
        for i, s in enumerate(seeds):
            if s is not None and mask[i]:
                self._rngs[i] = seeding.np_random(s)[0]

    @staticmethod
    def options(options: Any) -> dict[str, Any]:
        """A fresh copy of a reset's ``options`` (a mapping or None), refused otherwise."""
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {options!r}")
        return dict(options)

    def reset_mask(self, options: dict[str, Any]) -> np.ndarray:
        """Pop ``options["reset_mask"]`` (bool (B,), at least one True); every env if absent."""
        mask = options.pop("reset_mask", None)
        B = self.num_envs
        if mask is None:
            return self.all.copy()
        mask = np.asarray(mask)
        if mask.shape != (B,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(
                f"options['reset_mask'] must be a bool array of shape ({B},) with at least one True, got {mask!r}"
            )
        if not mask.all():
            # the envs outside the mask keep their episodes: they must have one, of this layout
            fresh = np.flatnonzero(~mask & ~self.started)
            if fresh.size:
                raise ValueError(
                    f"options['reset_mask'] leaves out env(s) {fresh.tolist()}, which have no episode yet: the first "
                    "reset starts every env (reset without a mask first)"
                )
            if "scenario" in options:
                raise ValueError(
                    "options['scenario'] changes the layout of every env, so it needs a reset of every env: "
                    "leave out options['reset_mask'] (or give one that is all True)"
                )
        return mask

    def starts(self, rows: np.ndarray, new_layouts: bool = True) -> np.ndarray:
        """Start states (k, n, 9) of the k envs of ``rows``, each from its own generator;
        with a layout family each env first draws its next layout (``new_layouts``,
        :meth:`~mm_envs.envs.task.ParkingTask.new_layouts`), then its start in it."""
        task = self.task
        idx = np.flatnonzero(rows)
        if task.family is not None:
            if new_layouts:
                task.new_layouts(rows, self.rng)
            drawn = np.stack([task.start_state(self.rng(int(i)), int(i)) for i in idx])
        elif not task.random:
            drawn = np.broadcast_to(task.start_state(self.rng(0)), (idx.size, task.n, 9))
        else:
            drawn = np.stack([task.start_state(self.rng(int(i))) for i in idx])
        if self.curriculum is None:
            return drawn
        return np.stack([self._moved(s, int(b)) for s, b in zip(drawn, idx, strict=True)]) if idx.size else drawn

    def _moved(self, start: np.ndarray, env: int) -> np.ndarray:
        """``start`` through the curriculum, checked to be a start of env ``env``'s scenario inside D(L)."""
        sc = self.task.scenario_of(env)
        moved = np.asarray(self.curriculum(sc, start.copy(), self.progress), dtype=np.float64)
        try:
            with_start(sc, moved)
        except (ValueError, ScenarioError) as exc:
            raise ValueError(
                f"start curriculum {self.curriculum!r} at progress {self.progress:g}: not a start of {sc.name!r} "
                f"inside D(L) ({exc})"
            ) from None
        return moved

    def presence(self, rows: np.ndarray) -> np.ndarray | None:
        """The robots (k, n) bool of the new episodes of the k envs of ``rows`` under robot
        dropout, each drawn from its env's generator after its start
        (:meth:`~mm_envs.envs.task.ParkingTask.presence`); None without dropout."""
        task = self.task
        if task.config.robot_dropout == 0.0:
            return None
        return np.stack([task.presence(self.rng(int(i))) for i in np.flatnonzero(rows)])

    def reset_states(self, options: dict[str, Any] | None, mask: np.ndarray) -> np.ndarray:
        """The start states of the envs of ``mask``: ``options["state"]`` ((n, 9) for
        all, or (B, n, 9)), else each env's own draw; ``options["scenario"]`` applied, and
        with a layout family each env's next layout (``options["layout_seed"]``: an int for
        every env or (B,) ints, else a draw from the env's generator before its start)."""
        states = self.task.apply_options(options, batch=True, rows=mask, rng=self.rng)
        self.started |= mask
        k = int(mask.sum())
        if states is None:
            return self.starts(mask, new_layouts=False)
        if states.shape[0] == 1:
            return np.broadcast_to(states, (k, self.task.n, 9))
        return states[mask]


def final_infos(infos: dict[str, Any], ended: np.ndarray) -> dict[str, Any]:
    """The ``final_info`` of a ``SAME_STEP`` autoreset: every info array kept where an
    env ended (zeros elsewhere), each with its ``_key`` mask (Gymnasium's vector layout)."""
    final: dict[str, Any] = {}
    for key in [k for k in infos if not k.startswith("_")]:
        value = infos[key]
        if isinstance(value, dict):
            continue
        filled = np.zeros_like(value)
        filled[ended] = value[ended]
        final[key], final["_" + key] = filled, ended.copy()
    return final


def same_step_infos(
    infos: dict[str, Any], fresh: dict[str, Any], ended: np.ndarray, final_obs: np.ndarray
) -> dict[str, Any]:
    """The infos a ``SAME_STEP`` autoreset returns: ``fresh`` (the new episodes' first
    infos) where an env ended, ``infos`` elsewhere, with ``final_obs`` and ``final_info``
    (the ended episodes' last ones) under their ``_key`` masks. ``_key`` masks of
    ``infos`` are kept as they are."""
    merged: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            merged[key] = value
            continue
        merged[key] = value.copy()
        merged[key][ended] = fresh[key][ended]
    merged["final_obs"], merged["_final_obs"] = final_obs, ended.copy()
    merged["final_info"], merged["_final_info"] = final_infos(infos, ended), ended.copy()
    return merged


class StartCurriculumHooks:
    """The start-curriculum methods of the batched faces, whose starts a :class:`BatchStarts`
    (``self._starts``) draws."""

    _starts: BatchStarts

    def set_start_curriculum(self, curriculum: StartCurriculum | None) -> None:
        """Move every start drawn from now on (reset and autoreset) through ``curriculum``, called
        with the progress of :meth:`set_start_progress` (docs/environments.md, Start curricula);
        ``None``: the scenario's starts. Starts given as ``options["state"]`` are kept as given.

        :param curriculum: a :class:`~mm_envs.envs.curriculum.StartCurriculum`, or None.
        """
        self._starts.set_curriculum(curriculum)

    def set_start_progress(self, progress: float) -> None:
        """The training progress in [0, 1] the start curriculum is called with from now on.

        :param progress: the share of the training run done.
        """
        self._starts.set_progress(progress)


class BatchLayouts:
    """The layout accessors of the batched faces, whose :class:`~mm_envs.envs.task.ParkingTask`
    (``self.task``) may run a layout family (docs/scenarios.md)."""

    task: Any

    @property
    def layout_seeds(self) -> np.ndarray | None:
        """(B,) int64: each env's current layout seed in the layout family of ``scenario`` (a
        copy; None: a fixed scenario)."""
        return None if self.task.family is None else self.task.layout_seeds.copy()

    def scenario_of(self, env: int) -> Any:
        """The current :class:`~mm_envs.scenario.Scenario` of env ``env`` (its layout, with a family).

        :param env: the env's index.
        """
        return self.task.scenario_of(env)
