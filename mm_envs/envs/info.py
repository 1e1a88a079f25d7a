"""The info keys of every face, defined once: key, dtype, shape and meaning.

* :data:`AGENT_INFO`: the per-agent keys. The ``ParallelEnv`` returns them in
  ``infos[agent]`` (scalars as Python numbers), the batched face as ``(B, n, ...)`` arrays,
  the SB3 adapters per slot and the TorchRL env under ``(group, "info")``.
* :data:`BATCHED_INFO`: :data:`AGENT_INFO` and ``agent_mask``, the batched face's numeric infos.
* :data:`VIOLATION_NAME`: ``violation_name``, added with ``violation_names=True``.
* :data:`CENTRAL_INFO`: the centralised view (``MMParking-v1``, its vector env with an env
  axis B): the per-agent quantities reduced over the robots, or per robot.

The functions below fill them from a :class:`~mm_envs.envs.task.StepBatch`; the table of
docs/environments.md (Info) lists the same keys (``tests/envs/test_info.py`` compares them).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from mm_envs.core.layout import CONTROL_SIZE, N_FAMILIES, VIOLATIONS

from .records import PHYS_L, PHYS_MINIMA, VIEW_ALL_PARKED, VIEW_COST, VIEW_LYAPUNOV, VIEW_VIOLATION
from .task import StepBatch

__all__ = [
    "AGENT_INFO",
    "BATCHED_INFO",
    "CENTRAL_INFO",
    "VIOLATION_NAME",
    "InfoField",
    "agent_arrays",
    "agent_infos",
    "central_arrays",
    "central_info",
    "central_outcome",
    "violation_name_array",
]

# how a centralised key holds its robots (InfoField.robots)
ONE_PER_ENV = ""  # reduced over the robots: ``shape``
STACKED = "stacked"  # one row per robot: (n, *shape)
CONCATENATED = "concatenated"  # the robots' values one after the other: (n * prod(shape),)


class InfoField(NamedTuple):
    """One info key.

    :param dtype: the numpy dtype of its arrays (a scalar of a per-agent dict is the
        matching Python number).
    :param shape: per agent (per robot for a key of the centralised view with ``robots``).
    :param meaning: one line.
    :param bounds: (low, high) of every value, inclusive; ``None``: unbounded.
    :param robots: centralised view: ``ONE_PER_ENV``, ``STACKED`` or ``CONCATENATED``.
    """

    dtype: type[np.generic]
    shape: tuple[int, ...]
    meaning: str
    bounds: tuple[float, float] | None = None
    robots: str = ONE_PER_ENV

    def shape_for(self, n_robots: int) -> tuple[int, ...]:
        """The shape of one env's value with ``n_robots`` robots (centralised keys; a
        per-agent key's shape is ``shape``).

        :param n_robots: robots of the scenario.
        """
        if self.robots == STACKED:
            return (n_robots, *self.shape)
        if self.robots == CONCATENATED:
            return (n_robots * int(np.prod(self.shape, dtype=np.int64)),)
        return self.shape


AGENT_INFO: dict[str, InfoField] = {
    "is_success": InfoField(np.bool_, (), "the agent has parked in this episode"),
    "violation": InfoField(np.bool_, (), "a violation ended the agent's episode (`if info['violation']:` reads it)"),
    "violation_family": InfoField(
        np.int64,
        (),
        "-1 none, else the index in mm_envs.VIOLATIONS of the family entered (or 'integration')",
        bounds=(-1, len(VIOLATIONS) - 1),
    ),
    "avoidance_minima": InfoField(
        np.float64, (N_FAMILIES,), "raw family minima m_f, FAMILIES order; +inf for a family without terms"
    ),
    "cost": InfoField(np.float64, (), "1 while a normalised avoidance value is below safety_margin, else 0"),
    "lyapunov": InfoField(np.float64, (), "L_i = H_i + F_i R_i"),
    "reference_action": InfoField(
        np.float32,
        (CONTROL_SIZE,),
        "acceleration mode: clip(u_LbCS / scale, -1, 1) at the observed state; residual mode: zeros",
        bounds=(-1.0, 1.0),
    ),
    "present": InfoField(
        np.bool_, (), "the robot takes part in the episode (False: dropped at the reset, robot_dropout)"
    ),
}

BATCHED_INFO: dict[str, InfoField] = {
    **AGENT_INFO,
    "agent_mask": InfoField(np.bool_, (), "the agent still acts in its env's episode"),
}

VIOLATION_NAME: dict[str, InfoField] = {
    "violation_name": InfoField(np.object_, (), "the name of the violation code (mm_envs.VIOLATIONS), '' for none"),
}

CENTRAL_INFO: dict[str, InfoField] = {
    "is_success": InfoField(np.bool_, (), "every present robot has parked"),
    "violation": InfoField(np.bool_, (), "a violation of some robot ended the episode"),
    "violation_family": InfoField(
        np.int64, (), "the first failing robot's violation code, or -1", bounds=(-1, len(VIOLATIONS) - 1)
    ),
    "parked": InfoField(np.bool_, (), "each robot has parked in this episode", robots=STACKED),
    "cost": InfoField(np.float64, (), "max of the robots' costs"),
    "lyapunov": InfoField(np.float64, (), "L = sum of the L_i"),
    "lyapunov_terms": InfoField(np.float64, (), "the L_i", robots=STACKED),
    "avoidance_minima": InfoField(np.float64, (N_FAMILIES,), "each robot's family minima", robots=STACKED),
    "reference_action": InfoField(
        np.float32, (CONTROL_SIZE,), "each robot's reference action, robot i at 4i..4i+3", robots=CONCATENATED
    ),
    "present": InfoField(np.bool_, (), "each robot takes part in the episode (robot_dropout)", robots=STACKED),
}


def agent_arrays(out: StepBatch) -> dict[str, np.ndarray]:
    """The :data:`AGENT_INFO` keys of B envs as (B, n, ...) arrays (views of ``out``).

    :param out: the results of one step.
    """
    return {
        "is_success": out.is_success,
        "violation": out.violation >= 0,
        "violation_family": out.violation,
        "avoidance_minima": out.avoidance_minima,
        "cost": out.cost,
        "lyapunov": out.lyapunov,
        "reference_action": out.reference,
        "present": out.present,
    }


def agent_infos(
    out: StepBatch, agents: list[str], index: dict[str, int], violation_names: bool = False
) -> dict[str, dict[str, Any]]:
    """``infos[agent]`` of env 0 (the ``ParallelEnv``'s): :data:`AGENT_INFO`, scalars as
    Python numbers, vectors as views of ``out``.

    :param out: the results of one step of a single env.
    :param agents: the agents to report.
    :param index: agent name -> robot index.
    :param violation_names: also report :data:`VIOLATION_NAME`.
    """
    # one tolist() per key instead of a numpy scalar per agent and key
    succ = out.is_success[0].tolist()
    viol = out.violation[0].tolist()
    cost = out.cost[0].tolist()
    phys = out.phys[0]
    lyap = phys[:, PHYS_L].tolist()
    minima = phys[:, PHYS_MINIMA]
    ref = out.reference[0]
    present = out.present[0].tolist()
    infos = {}
    for a in agents:
        i = index[a]
        info = {
            "is_success": succ[i],
            "violation": viol[i] >= 0,
            "violation_family": viol[i],
            "avoidance_minima": minima[i],
            "cost": cost[i],
            "lyapunov": lyap[i],
            "reference_action": ref[i],
            "present": present[i],
        }
        if violation_names:
            info["violation_name"] = VIOLATIONS[viol[i]] if viol[i] >= 0 else ""
        infos[a] = info
    return infos


def violation_name_array(violation: np.ndarray) -> np.ndarray:
    """:data:`VIOLATION_NAME` of an array of violation codes (object array of str, ``""`` for -1).

    :param violation: int64 codes, -1 none.
    """
    names = np.array([*VIOLATIONS, ""], dtype=object)
    return names[violation]  # -1: the last entry, ""


def central_outcome(out: StepBatch, b: int) -> tuple[bool, int]:
    """Env ``b``'s outcome so far, as the centralised view reads it: (every present robot
    has parked, the violation family of the first robot that failed or -1).

    Over Python scalars of the n robots: numpy's reductions cost microseconds each on (n,)
    arrays, and this runs on every step of a single env.

    :param out: the results of one step.
    :param b: the env.
    """
    family = next((c for c in out.violation[b].tolist() if c >= 0), -1)
    parked = all(s or not p for s, p in zip(out.is_success[b].tolist(), out.present[b].tolist(), strict=True))
    return parked, family


def central_info(out: StepBatch, b: int) -> dict[str, Any]:
    """The :data:`CENTRAL_INFO` of env ``b`` (``MMParking-v1``'s ``info``; fresh arrays,
    scalars as Python numbers).

    :param out: the results of one step.
    :param b: the env.
    """
    every_parked, family = central_outcome(out, b)
    phys = out.phys[b]
    return {
        "is_success": every_parked,
        "violation": family >= 0,
        "violation_family": family,
        "parked": out.is_success[b],
        "cost": max(out.cost[b].tolist()),
        "lyapunov": sum(phys[:, PHYS_L].tolist()),
        "lyapunov_terms": phys[:, PHYS_L],
        "avoidance_minima": phys[:, PHYS_MINIMA],
        "reference_action": out.reference[b].reshape(-1),
        "present": out.present[b],
    }


def central_arrays(out: StepBatch, view: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`CENTRAL_INFO` of B envs as (B, ...) arrays (the vector env's).

    :param out: the results of one step.
    :param view: (B, VIEW_SIZE) the ``VIEW_*`` record of the same step
        (:func:`mm_envs.envs.vector._centralised_view`).
    """
    B = view.shape[0]
    return {
        "is_success": view[:, VIEW_ALL_PARKED] > 0.5,
        "violation": view[:, VIEW_VIOLATION] >= 0,
        "violation_family": view[:, VIEW_VIOLATION].astype(np.int64),
        "parked": out.is_success,
        "cost": view[:, VIEW_COST].copy(),
        "lyapunov": view[:, VIEW_LYAPUNOV].copy(),
        "lyapunov_terms": out.lyapunov,
        "avoidance_minima": out.avoidance_minima,
        "reference_action": out.reference.reshape(B, -1),
        "present": out.present,
    }
