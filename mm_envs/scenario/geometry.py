"""Scenario geometry in pure Python/numpy: platform centre <-> end effector, funnel bays.

Used by the loader (a start or target may give the platform centre, converted by (2.2))
and by scenario authors (:func:`funnel_bay` builds the bays of the paper's figures).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .schema import RobotGeometry

__all__ = ["end_effector_to_platform_center", "funnel_bay", "platform_center_to_end_effector"]


def platform_center_to_end_effector(center: Any, angles: Any, geom: RobotGeometry) -> Any:
    """End-effector position from the platform centre: (2.2) solved for ``e`` (docs/model.md, reading 12).

    ``e = c1 + (l0/2) a(th1) + l1 a(thQ) + l2 a(thT)``. Scalars in (``center`` (2,),
    ``angles`` (3,)) give a tuple ``(x, y)``; arrays ``(..., 2)`` and ``(..., 3)`` give an
    array ``(..., 2)``.
    """
    c = np.asarray(center, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    l0 = geom.platform_length
    l1, l2 = geom.link_lengths
    t1 = a[..., 0]
    tq = t1 + a[..., 1]
    tt = tq + a[..., 2]
    x = c[..., 0] + 0.5 * l0 * np.cos(t1) + l1 * np.cos(tq) + l2 * np.cos(tt)
    y = c[..., 1] + 0.5 * l0 * np.sin(t1) + l1 * np.sin(tq) + l2 * np.sin(tt)
    e = np.stack([x, y], axis=-1)
    if e.ndim == 1:
        return (float(e[0]), float(e[1]))
    return e


def end_effector_to_platform_center(
    end_effector: tuple[float, float], angles: tuple[float, float, float], geom: RobotGeometry
) -> tuple[float, float]:
    """Platform centre c1 of (2.2) from the end-effector position and the three angles."""
    l0 = geom.platform_length
    l1, l2 = geom.link_lengths
    t1 = angles[0]
    tq = t1 + angles[1]
    tt = tq + angles[2]
    x = end_effector[0] - 0.5 * l0 * math.cos(t1) - l1 * math.cos(tq) - l2 * math.cos(tt)
    y = end_effector[1] - 0.5 * l0 * math.sin(t1) - l1 * math.sin(tq) - l2 * math.sin(tt)
    return (x, y)


def funnel_bay(
    geom: RobotGeometry,
    end_effector: tuple[float, float],
    angles: tuple[float, float, float],
    *,
    clearance: float = 0.2,
    widen: float = 1.5,
    back: float = 3.5,
    ahead: float = 2.0,
) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float]]:
    """The two bay walls of the paper's figures around a target posture (docs/model.md, reading 14).

    Both walls run along the final platform heading th1, from ``back`` m behind to
    ``ahead`` m ahead of the final platform centre (from the target by (2.2)); their
    half-width is ``r1 + clearance`` at the front and ``widen`` m more at the mouth.
    Returns the left wall then the right wall, each ``(a1, b1, a2, b2)`` from mouth to front.
    """
    cx, cy = end_effector_to_platform_center(end_effector, angles, geom)
    dx, dy = math.cos(angles[0]), math.sin(angles[0])
    nx, ny = -dy, dx
    front = geom.protective_radii[0] + clearance
    mouth = front + widen
    walls = []
    for side in (1.0, -1.0):
        walls.append(
            (
                cx - back * dx + side * mouth * nx,
                cy - back * dy + side * mouth * ny,
                cx + ahead * dx + side * front * nx,
                cy + ahead * dy + side * front * ny,
            )
        )
    return walls[0], walls[1]
