"""Geodesic guide: the distance an end effector still has to travel to its target,
around the obstacles, the bay lines and the workspace walls.

The Lyapunov function L of (3.12) measures the straight-line distance to the target, so
its descent traps a robot behind the outside of a bay wall: there every way to the bay
mouth first increases L. The guide distance G_i(x, y) does not have that minimum; its
decrease is the optional ``guide`` term of the reward (potential-based shaping,
:mod:`mm_envs.envs.rewards`). It is shaping only: the physics, the avoidance functions
and the controller never see it.

How it is computed (once per scenario, at env construction; with a layout family, once per
layout, beside the layout's generation):

* a square grid of spacing ``h = max(0.2, max(width, height) / 512)`` [m] over the
  workspace, nodes at (k h, j h);
* a node is blocked if it is within ``inflation`` [m] of a workspace wall, of the disc of
  a fixed obstacle or of any bay line segment (every robot's); ``inflation`` is half the
  platform width plus the platform's clearance eps1, so that the free nodes are roughly
  those where the platform's centre line fits;
* Dijkstra over the 8-connected free nodes from the four nodes around the robot's
  target (seeded with their straight-line distances to it);
* blocked nodes, and free nodes that cannot reach the target, then get the value of their
  nearest reachable node plus the distance to it (a second Dijkstra through every node),
  so the field is finite everywhere and continuous away from walls;
* G_i at a point is the bilinear interpolation of the node values (points outside the
  grid are clamped onto it).

Moving obstacles and the other robots are not in the grid: they move.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from mm_envs.core._jit import JIT, JIT_NOALLOC

from .records import NORM_DIAGONAL, NORM_PER_ROBOT, NORM_TARGET_TRIG

__all__ = ["GuideField", "guide_distance", "guide_observation"]


@njit(**JIT)
def _dijkstra(dist, passable, h):
    """In place: relax the infinite entries of ``dist`` (ny, nx) from its finite ones (the
    seeds, never changed) over the 8-connected nodes with ``passable`` True."""
    ny, nx = dist.shape
    seed = dist < math.inf
    heap = [(0.0, 0)]
    heap.pop()
    for j in range(ny):
        for k in range(nx):
            if dist[j, k] < math.inf:
                heap.append((dist[j, k], j * nx + k))
    heapq.heapify(heap)
    diag = h * math.sqrt(2.0)
    while len(heap) > 0:
        d, idx = heapq.heappop(heap)
        j = idx // nx
        k = idx - j * nx
        if d > dist[j, k]:
            continue
        for dj in range(-1, 2):
            for dk in range(-1, 2):
                if dj == 0 and dk == 0:
                    continue
                jj = j + dj
                kk = k + dk
                if jj < 0 or jj >= ny or kk < 0 or kk >= nx or not passable[jj, kk] or seed[jj, kk]:
                    continue
                nd = d + (diag if dj != 0 and dk != 0 else h)
                if nd < dist[jj, kk]:
                    dist[jj, kk] = nd
                    heapq.heappush(heap, (nd, jj * nx + kk))


def _blocked(width: float, height: float, h: float, obstacles, segments, inflation: float) -> np.ndarray:
    nx = int(math.floor(width / h + 1e-9)) + 1
    ny = int(math.floor(height / h + 1e-9)) + 1
    X, Y = np.meshgrid(np.arange(nx) * h, np.arange(ny) * h)
    blocked = (X < inflation) | (X > width - inflation) | (Y < inflation) | (Y > height - inflation)
    for (ox, oy), r in obstacles:
        blocked |= np.hypot(X - ox, Y - oy) < r + inflation
    for a1, b1, a2, b2 in segments:
        dx, dy = a2 - a1, b2 - b1
        ll = dx * dx + dy * dy
        t = np.clip(((X - a1) * dx + (Y - b1) * dy) / ll, 0.0, 1.0) if ll > 0 else np.zeros_like(X)
        blocked |= np.hypot(X - (a1 + t * dx), Y - (b1 + t * dy)) < inflation
    return blocked


class GuideField:
    """The guide distance fields of every robot of a scenario.

    :param scenario: the :class:`~mm_envs.scenario.Scenario`.
    :ivar values: (n, ny, nx) float64 node values [m].
    :ivar h: grid spacing [m].
    :ivar blocked: (ny, nx) bool, the blocked nodes.
    """

    def __init__(self, scenario) -> None:
        ws = scenario.workspace
        geom = scenario.robot
        self.h = h = max(0.2, max(ws.width, ws.height) / 512.0)
        self.inflation = 0.5 * geom.platform_width + geom.clearances[0]
        segments = list(scenario.segments)
        obstacles = [(o.center, o.radius) for o in scenario.obstacles]
        self.blocked = _blocked(ws.width, ws.height, h, obstacles, segments, self.inflation)
        ny, nx = self.blocked.shape
        self.values = np.empty((scenario.n_robots, ny, nx))
        everywhere = np.ones((ny, nx), dtype=np.bool_)
        for i, r in enumerate(scenario.robots):
            px, py = r.target.end_effector
            # seeds: the four nodes of the target's cell, at their straight-line distance
            k = min(nx - 2, max(0, int(math.floor(px / h))))
            j = min(ny - 2, max(0, int(math.floor(py / h))))
            d = np.full((ny, nx), np.inf)
            for jj in (j, j + 1):
                for kk in (k, k + 1):
                    d[jj, kk] = math.hypot(px - kk * h, py - jj * h)
            _dijkstra(d, ~self.blocked, h)
            # blocked / unreachable nodes from the reachable ones (which keep their values:
            # no shortcut through a wall)
            _dijkstra(d, everywhere, h)
            self.values[i] = d

    def __call__(self, i: int, x: float, y: float) -> float:
        """G_i(x, y) [m].

        :param i: robot index.
        :param x: end-effector x [m].
        :param y: end-effector y [m].
        """
        return guide_distance(self.values[None], self.h, 0, i, float(x), float(y))


@njit(**JIT_NOALLOC)
def _cell(values, h, b, i, x, y):
    """Robot i's grid cell around (x, y) in env b's fields (row 0 when ``values`` holds one
    row for every env), clamped onto the grid: the offsets (tx, ty) in [0, 1] and the node
    values v00, v01 (next in x), v10 (next in y), v11."""
    g = b if values.shape[0] > 1 else 0
    ny, nx = values.shape[2], values.shape[3]
    fx = min(max(x / h, 0.0), nx - 1.0)
    fy = min(max(y / h, 0.0), ny - 1.0)
    k = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    return (
        fx - k,
        fy - j,
        values[g, i, j, k],
        values[g, i, j, k + 1],
        values[g, i, j + 1, k],
        values[g, i, j + 1, k + 1],
    )


@njit(**JIT_NOALLOC)
def guide_distance(values, h, b, i, x, y):
    """Bilinear interpolation of robot i's node values of env b at (x, y) (clamped onto
    the grid). ``values`` is (1 or B, n, ny, nx): one row for every env (a fixed scenario)
    or one per env (a layout family)."""
    tx, ty, v00, v01, v10, v11 = _cell(values, h, b, i, x, y)
    return (1.0 - ty) * ((1.0 - tx) * v00 + tx * v01) + ty * ((1.0 - tx) * v10 + tx * v11)


@njit(**JIT_NOALLOC)
def guide_gradient(values, h, b, i, x, y):
    """Gradient (dG/dx, dG/dy) of the bilinear interpolant of robot i's node values of env
    b at (x, y); 0 along an axis on which the point is clamped onto the grid."""
    tx, ty, v00, v01, v10, v11 = _cell(values, h, b, i, x, y)
    inside_x = 0.0 <= x / h <= values.shape[3] - 1.0
    inside_y = 0.0 <= y / h <= values.shape[2] - 1.0
    gx = ((1.0 - ty) * (v01 - v00) + ty * (v11 - v10)) / h if inside_x else 0.0
    gy = ((1.0 - tx) * (v10 - v00) + tx * (v11 - v01)) / h if inside_y else 0.0
    return gx, gy


@njit(**JIT_NOALLOC)
def guide_observation(values, h, X, norm, obs, offset):
    """Write every agent's guide features into ``obs[:, :, offset:offset + 3]``:
    tanh(G_i / diagonal) and the unit vector of -grad G_i rotated into the frame of the
    target heading p3 ((0, 0) where the gradient vanishes, e.g. on a node's plateau at the
    target). ``norm`` is the world's (1 or B, size) ``NORM_*`` records, a row per env with
    a layout family."""
    B, n = X.shape[0], X.shape[1]
    for b in range(B):
        nb = b if norm.shape[0] > 1 else 0
        diag = norm[nb, NORM_DIAGONAL]
        for i in range(n):
            x = X[b, i, 0]
            y = X[b, i, 1]
            G = guide_distance(values, h, b, i, x, y)
            gx, gy = guide_gradient(values, h, b, i, x, y)
            c = norm[nb, NORM_TARGET_TRIG + NORM_PER_ROBOT * i]  # cos p3, sin p3
            s = norm[nb, NORM_TARGET_TRIG + NORM_PER_ROBOT * i + 1]
            g = math.sqrt(gx * gx + gy * gy)
            obs[b, i, offset] = math.tanh(G / diag)
            if g > 1e-9 and math.isfinite(g):
                dx = -gx / g
                dy = -gy / g
                obs[b, i, offset + 1] = c * dx + s * dy
                obs[b, i, offset + 2] = -s * dx + c * dy
            else:
                obs[b, i, offset + 1] = 0.0
                obs[b, i, offset + 2] = 0.0
