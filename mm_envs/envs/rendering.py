"""Rendering of the environments and of whole rollouts (``mm-envs render``).

matplotlib is imported only when a frame is drawn, and always through its
object-oriented API on an Agg canvas (:func:`mm_envs.plotting.render_frame`), so
rendering works headless. ``render_mode="human"`` shows the same frames in a pyplot
window when a display is available.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.scenario import Scenario

__all__ = ["Renderer", "render_rollout", "render_task"]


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

    def frame(self, state: np.ndarray, time: float | None = None) -> np.ndarray:
        """An RGB frame (H, W, 3) uint8 of ``state`` (n, 9)."""
        from mm_envs import plotting

        if self._fig is None:
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=(5.0, 5.0), dpi=100)  # Agg canvas, no pyplot: headless
        # the same figure every call: render_frame keeps the static workspace as a bitmap
        return plotting.render_frame(self.scenario, state, time=time, fig=self._fig)

    def render(self, state: np.ndarray, time: float | None = None) -> np.ndarray | None:
        """Frame for ``"rgb_array"``; for ``"human"`` show it and return None."""
        img = self.frame(state, time)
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
        import gymnasium

        gymnasium.logger.warn(
            "render() called without a render_mode; pass render_mode='rgb_array' or 'human' when making the env"
        )
        return renderer, None
    if renderer is not None and renderer.scenario is not task.scenario:
        renderer.close()
        renderer = None
    if renderer is None:
        renderer = Renderer(task.scenario, render_mode, fps)
    return renderer, renderer.render(task.world.state[0], time)


def render_rollout(
    scenario: str | Path | Scenario,
    out: str | Path,
    *,
    policy: str = "lyapunov",
    duration: float = 60.0,
    fps: float | None = None,
    every: int = 1,
    seed: int | None = None,
    action_mode: str | None = None,
) -> dict[str, Any]:
    """Roll out a policy in the ParallelEnv and write an animation (GIF, MP4, ...).

    :param scenario: bundled name, TOML path or Scenario.
    :param out: output file; the format follows the suffix (imageio).
    :param policy: ``"lyapunov"`` (the LbCS itself: residual mode, zero action),
        ``"zero"`` (zero action in ``action_mode``) or ``"random"``.
    :param duration: episode time limit [s].
    :param fps: frames per second of the animation; default real time / ``every``.
    :param every: keep every ``every``-th frame.
    :param seed: reset seed (random starts, random policy).
    :param action_mode: env action mode; default ``"residual"`` for the lyapunov
        policy, ``"acceleration"`` otherwise.
    :returns: summary dict (frames, steps, parked and failed agents, output path).
    """
    import imageio.v2 as imageio

    from .mm_parking_v0 import parallel_env

    if policy not in ("lyapunov", "zero", "random"):
        raise ValueError(f"policy must be 'lyapunov', 'zero' or 'random', got {policy!r}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    mode = action_mode or ("residual" if policy == "lyapunov" else "acceleration")
    if policy == "lyapunov" and mode != "residual":
        raise ValueError("policy 'lyapunov' is the LbCS itself: it needs action_mode='residual'")
    env = parallel_env(scenario=scenario, action_mode=mode, time_limit=duration, render_mode="rgb_array")
    try:
        obs, infos = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        frames = [env.render()]
        steps = 0
        parked: list[str] = []
        failed: dict[str, str] = {}
        while env.agents:
            if policy == "random":
                actions = {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in env.agents}
            else:
                actions = {a: np.zeros(4, dtype=np.float32) for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            for a, info in infos.items():
                if term[a] and info["is_success"]:
                    parked.append(a)
                if info["violation"] is not None:
                    failed[a] = info["violation"]
            if steps % every == 0 or not env.agents:
                frames.append(env.render())
        dt = env.config.dt
        rate = fps if fps is not None else 1.0 / (dt * every)
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.suffix.lower() == ".gif":
            imageio.mimsave(out, frames, duration=1000.0 / rate, loop=0)
        else:
            imageio.mimsave(out, frames, fps=rate)
    finally:
        env.close()
    return {
        "out": str(out),
        "frames": len(frames),
        "steps": steps,
        "time": steps * dt,
        "parked": parked,
        "failed": failed,
    }
