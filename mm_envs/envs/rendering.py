"""Rendering of the environments (frames of one env); rollout videos are :mod:`mm_envs.eval.video`.

matplotlib is imported only when a frame is drawn, and always through its
object-oriented API on an Agg canvas (:func:`mm_envs.viz.plotting.render_frame`), so
rendering works headless. ``render_mode="human"`` shows the same frames in a pyplot
window when a display is available.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from mm_envs.core._extras import require
from mm_envs.core.layout import VIOLATIONS
from mm_envs.scenario import Scenario
from mm_envs.viz import plotting

__all__ = ["Renderer", "render_task", "renderer_for", "robot_labels"]


class Renderer:
    """Draws frames of one scenario for an environment.

    :param scenario: the scenario whose workspace, bays, obstacles and targets are drawn.
    :param render_mode: ``"rgb_array"`` (return frames) or ``"human"`` (show them).
    :param fps: frames per second of ``"human"`` playback.
    """

    def __init__(self, scenario: Scenario, render_mode: str, fps: float) -> None:
        self.scenario = scenario
        self.render_mode = render_mode
        self.fps = fps
        self._fig: Any = None
        self._window: Any = None

    def frame(
        self,
        state: np.ndarray,
        time: float | None = None,
        labels: list[str] | None = None,
        present: np.ndarray | None = None,
    ) -> np.ndarray:
        """An RGB frame (H, W, 3) uint8 of ``state`` (n, 9), each robot under its label, the
        robots absent from the episode (``present`` (n,) False: robot dropout) not drawn."""
        if self._fig is None:
            Figure = require("matplotlib.figure", "plot", "rendering").Figure

            self._fig = Figure(figsize=(5.0, 5.0), dpi=100)  # Agg canvas, no pyplot: headless
        # the same figure every call: render_frame keeps the static workspace as a bitmap
        return plotting.render_frame(self.scenario, state, time=time, labels=labels, present=present, fig=self._fig)

    def render(
        self,
        state: np.ndarray,
        time: float | None = None,
        labels: list[str] | None = None,
        present: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Frame for ``"rgb_array"``; for ``"human"`` show it and return None."""
        img = self.frame(state, time, labels, present)
        if self.render_mode == "rgb_array":
            return img
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots(num="mm-envs")
            ax.set_axis_off()
            self._window = (fig, ax.imshow(img))
        else:
            self._window[1].set_data(img)
        self._window[0].canvas.draw_idle()
        plt.pause(1.0 / self.fps)
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        self._fig = None


def robot_labels(task: Any, row: int) -> list[str]:
    """What each robot of env ``row`` of a :class:`~mm_envs.envs.task.ParkingTask` has done
    so far, as a frame shows it, after its name in the scenario: ``"mm1: parked"``,
    ``"mm1: failed: <family>"`` (the avoidance family it entered, or ``integration``), or
    ``""`` while it drives.

    :param task: the task.
    :param row: the env's row.
    """
    labels = []
    for i, robot in enumerate(task.scenario.robots):
        if task.is_success[row, i]:
            labels.append(f"{robot.name}: parked")
        elif task.violation[row, i] >= 0:
            labels.append(f"{robot.name}: failed: {VIOLATIONS[task.violation[row, i]]}")
        else:
            labels.append("")
    return labels


def render_task(
    renderer: Renderer | None, task: Any, render_mode: str | None, fps: float, time: float
) -> tuple[Renderer | None, np.ndarray | None]:
    """``render()`` of a single-world environment face: ``(renderer, frame)``.

    :param renderer: the face's renderer so far (None: none yet); replaced when the
        task's scenario changed (``reset(options={"scenario": ...})``).
    :param task: the face's :class:`~mm_envs.envs.task.ParkingTask` (row 0 is drawn).
    :param render_mode: ``"rgb_array"``, ``"human"`` or None (warns, draws nothing).
    :param fps: playback rate of ``"human"`` frames.
    :param time: simulated time shown on the frame [s].
    """
    if render_mode is None:
        gymnasium.logger.warn(
            "render() called without a render_mode; pass render_mode='rgb_array' or 'human' when making the env"
        )
        return renderer, None
    renderer = renderer_for(renderer, task.scenario, render_mode, fps)
    return renderer, renderer.render(task.state[0], time, robot_labels(task, 0), task.world.present[0])


def renderer_for(renderer: Renderer | None, scenario: Scenario, render_mode: str, fps: float) -> Renderer:
    """``renderer`` if it draws ``scenario``, else a new :class:`Renderer` of it (the old one
    closed): a face's scenario changes with ``reset(options={"scenario": ...})`` and, in a
    layout family, at every episode.

    :param renderer: the face's renderer so far (None: none yet).
    :param scenario: the scenario (layout) to draw.
    :param render_mode: ``"rgb_array"`` or ``"human"``.
    :param fps: playback rate of ``"human"`` frames.
    """
    if renderer is not None and renderer.scenario is not scenario:
        renderer.close()
        renderer = None
    return Renderer(scenario, render_mode, fps) if renderer is None else renderer
