"""Start curricula: how a training run changes the start distribution as it progresses.

A :class:`StartCurriculum` is called by the batched faces (``BatchedParallelEnv``, the
Gymnasium vector env) for every start they draw, at reset and at each autoreset, with the
start the scenario's own sampler drew for that env (from the env's own seeded generator,
exactly as without a curriculum) and the training progress in [0, 1] the trainer last set
(``set_start_progress``). It returns the start to use; the env checks that it lies in D(L)
(:func:`mm_envs.core.domain.with_start`) and refuses one that does not, naming the
curriculum. A curriculum that draws no random numbers of its own (as :class:`TowardTarget`)
keeps the env's starts a function of its seeds and the progress alone.

:data:`CURRICULA` names the shipped ones (``mm-envs train --curriculum NAME``).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from mm_envs.core.avoidance import avoidance
from mm_envs.scenario import Scenario

__all__ = ["CURRICULA", "StartCurriculum", "TowardTarget", "check_progress"]


class StartCurriculum(Protocol):
    """The hook: ``curriculum(scenario, start, progress) -> start``.

    :param scenario: the env's scenario.
    :param start: (n, 9) the start the scenario's sampler drew (or its fixed start).
    :param progress: the training progress in [0, 1] (0: the run's start, 1: its end).
    :return: (n, 9) the start to use; it must lie in D(L).
    """

    def __call__(self, scenario: Scenario, start: np.ndarray, progress: float) -> np.ndarray: ...


def check_progress(progress: float) -> float:
    """``progress`` as a float in [0, 1], refused otherwise (naming the value).

    :param progress: the training progress.
    """
    if isinstance(progress, bool) or not isinstance(progress, (int, float)) or not 0.0 <= progress <= 1.0:
        raise ValueError(f"progress must be a number in [0, 1], got {progress!r}")
    return float(progress)


class TowardTarget:
    """Starts moved toward the targets early in training, widening to the scenario's own.

    The drawn start x_s becomes x_e + w (x_s - x_e), x_e the target state (every robot at
    rest at its target posture), with w growing linearly from ``begin`` at progress 0 to 1
    at progress ``full_at`` and after: the same posture, a ``w`` share of the way from the
    target. Every coordinate moves on the segment, so a start stays in the box of the
    scenario's ``[random_start]`` table only if the target does; what counts is D(L): a
    moved start is accepted when every avoidance function exceeds the scenario's
    ``random_start`` margin (as the scenario's own sampler accepts its draws; 0 for a
    scenario without one), else w is moved halfway to 1, up to ``tries`` times, and at
    last the drawn start itself is used. At w = 1 (progress >= ``full_at``) the start is the
    drawn one, unchanged: the scenario's distribution exactly. No random numbers are drawn.

    :param begin: w at progress 0, in (0, 1] (0 would start at the target, already parked).
    :param full_at: the progress from which the starts are the scenario's, in (0, 1].
    :param tries: how many times w is moved toward 1 before the drawn start is taken.
    """

    def __init__(self, begin: float = 0.3, full_at: float = 0.5, tries: int = 6) -> None:
        for name, value in (("begin", begin), ("full_at", full_at)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 1.0:
                raise ValueError(f"TowardTarget: {name} must be a number in (0, 1], got {value!r}")
        if isinstance(tries, bool) or not isinstance(tries, int) or tries < 0:
            raise ValueError(f"TowardTarget: tries must be an integer >= 0, got {tries!r}")
        self.begin, self.full_at, self.tries = float(begin), float(full_at), tries

    def weight(self, progress: float) -> float:
        """w, the share of the way from the target, at ``progress``.

        :param progress: the training progress in [0, 1].
        """
        p = check_progress(progress)
        return 1.0 if p >= self.full_at else self.begin + (1.0 - self.begin) * p / self.full_at

    def __call__(self, scenario: Scenario, start: np.ndarray, progress: float) -> np.ndarray:
        w = self.weight(progress)
        if w >= 1.0:
            return start
        target = scenario.target_state()
        margin = scenario.random_start.margin if scenario.random_start is not None else 0.0
        for _ in range(self.tries + 1):
            moved = target + w * (start - target)
            if _inside(scenario, moved, margin):
                return moved
            w = 0.5 * (1.0 + w)
        return start

    def __repr__(self) -> str:
        return f"TowardTarget(begin={self.begin:g}, full_at={self.full_at:g}, tries={self.tries})"


def _inside(scenario: Scenario, state: np.ndarray, margin: float) -> bool:
    """Every avoidance function of ``state`` (n, 9) exceeds ``margin`` (NaN does not)."""
    if not np.all(np.isfinite(state)):
        return False
    values = [v.min() for v in avoidance(scenario, state[None]).values() if v.size]
    return all(math.isfinite(v) and v > margin for v in values)


#: the shipped curricula, by the name ``--curriculum`` takes
CURRICULA: dict[str, StartCurriculum] = {"toward-target": TowardTarget()}
