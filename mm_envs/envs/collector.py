"""Env stepping in a background thread, beside a learner in the calling thread.

The env kernels release the GIL (``nogil``, :mod:`mm_envs.core._jit`), and so does torch
inside its operators, so one thread can step a :class:`~mm_envs.envs.batched.BatchedParallelEnv`
while another trains a network: on two cores the two overlap instead of taking turns
(docs/performance.md, "Collection beside learning"). :class:`ThreadedCollector` is that
pattern: rollouts of ``steps`` batch steps, each collected while the caller works on the
previous one.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .batched import BatchedParallelEnv

__all__ = ["Rollout", "ThreadedCollector", "collect_rollout"]


@dataclass
class Rollout:
    """``steps`` consecutive batch steps of a :class:`BatchedParallelEnv` (T = steps, B envs,
    n agents, D observation entries).

    :ivar obs: (T, B, n, D) the observations the actions were chosen from.
    :ivar actions: (T, B, n, 4) the actions, as the policy returned them (float32).
    :ivar rewards: (T, B, n).
    :ivar terminated: (T, B, n).
    :ivar truncated: (T, B, n).
    :ivar next_obs: (T, B, n, D) the observations the steps returned (on an episode's last
        step, its final observation).
    :ivar mask: (T, B, n) the agents that acted (``agent_mask`` before the step): the rows
        that are transitions. False on the step that starts an env's next episode
        (``NEXT_STEP`` autoreset: its actions are ignored) and for agents that had finished.
    """

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    next_obs: np.ndarray
    mask: np.ndarray


def collect_rollout(
    env: BatchedParallelEnv, policy: Callable[[np.ndarray], np.ndarray], obs: np.ndarray, steps: int
) -> Rollout:
    """Step ``env`` ``steps`` times from ``obs`` with ``policy`` in the calling thread.

    :param env: a batched env that has been reset (``obs`` is its latest observation).
    :param policy: observations (B, n, D) -> actions (B, n, 4) in [-1, 1].
    :param obs: the env's latest observation (B, n, D).
    :param steps: batch steps.
    :return: the rollout (its last ``next_obs`` is where the next one starts).
    """
    B, n, D = obs.shape
    out = Rollout(
        obs=np.empty((steps, B, n, D), dtype=np.float32),
        actions=np.empty((steps, B, n, 4), dtype=np.float32),
        rewards=np.empty((steps, B, n)),
        terminated=np.empty((steps, B, n), dtype=np.bool_),
        truncated=np.empty((steps, B, n), dtype=np.bool_),
        next_obs=np.empty((steps, B, n, D), dtype=np.float32),
        mask=np.empty((steps, B, n), dtype=np.bool_),
    )
    for t in range(steps):
        out.obs[t] = obs
        out.mask[t] = env.agent_mask
        out.actions[t] = policy(obs)
        obs, out.rewards[t], out.terminated[t], out.truncated[t], _ = env.step(out.actions[t])
        out.next_obs[t] = obs
    return out


class ThreadedCollector:
    """Rollouts of a batched env collected in a background thread.

    The thread collects a rollout, hands it over, and collects the next while the caller
    (a learner) works on the one it got: at most ``ahead`` finished rollouts wait, so the
    data is never more than ``ahead + 1`` rollouts older than the caller's latest call. The
    thread owns the env between :meth:`start` and :meth:`close`; the transitions equal
    those of stepping the env with :func:`collect_rollout` in the calling thread (the policy sees
    the same observations in the same order).

        collector = ThreadedCollector(env, actor, steps=64, seed=0)
        with collector:
            for _ in range(iterations):
                rollout = collector.get()   # the thread is already stepping the next one
                learner.train_on(rollout)

    The policy is called from the collector thread: a torch actor should be a copy the
    learner does not update during a rollout (or be guarded by the caller), and torch's
    own threads are best set to 1 (``torch.set_num_threads(1)``) so that the two threads
    share two cores.

    :param env: the batched env (reset by :meth:`start`, with ``seed``).
    :param policy: observations (B, n, D) -> actions (B, n, 4) in [-1, 1].
    :param steps: batch steps per rollout.
    :param seed: the seed of the env's reset.
    :param ahead: finished rollouts that may wait for :meth:`get` (>= 1).
    """

    def __init__(
        self,
        env: BatchedParallelEnv,
        policy: Callable[[np.ndarray], np.ndarray],
        steps: int,
        seed: int | None = None,
        ahead: int = 1,
    ) -> None:
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps must be a positive integer (batch steps per rollout), got {steps!r}")
        if isinstance(ahead, bool) or not isinstance(ahead, int) or ahead < 1:
            raise ValueError(f"ahead must be a positive integer (rollouts that may wait), got {ahead!r}")
        self.env, self.policy, self.steps, self.seed = env, policy, steps, seed
        self._ready: queue.Queue[Rollout | BaseException] = queue.Queue(maxsize=ahead)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> ThreadedCollector:
        """Reset the env and start collecting (once)."""
        if self._thread is not None:
            raise RuntimeError("ThreadedCollector.start: already started")
        obs, _ = self.env.reset(seed=self.seed)
        self._thread = threading.Thread(target=self._run, args=(obs,), name="mm-envs collector", daemon=True)
        self._thread.start()
        return self

    def _run(self, obs: np.ndarray) -> None:
        try:
            while not self._stop.is_set():
                rollout = collect_rollout(self.env, self.policy, obs, self.steps)
                obs = rollout.next_obs[-1]
                self._put(rollout)
        except BaseException as exc:  # handed to the caller's next get()
            self._put(exc)

    def _put(self, item: Rollout | BaseException) -> None:
        while not self._stop.is_set():
            try:
                self._ready.put(item, timeout=0.05)
                return
            except queue.Full:
                continue

    def get(self, timeout: float | None = None) -> Rollout:
        """The next rollout, in collection order (waits for it).

        :param timeout: seconds to wait at most (``None``: no limit); then ``TimeoutError``.
        :raises: what the collector thread raised (the policy's or the env's error).
        """
        if self._thread is None:
            raise RuntimeError("ThreadedCollector.get before start()")
        while True:
            try:
                item = self._ready.get(timeout=0.1 if timeout is None else timeout)
                break
            except queue.Empty:
                if timeout is not None:
                    raise TimeoutError(f"no rollout within {timeout:g} s") from None
                if not self._thread.is_alive() and self._ready.empty():
                    raise RuntimeError("the collector thread has stopped (close() was called)") from None
        if isinstance(item, BaseException):
            self._stop.set()
            raise item
        return item

    def close(self) -> None:
        """Stop the thread (after the rollout it is collecting) and wait for it; the env is the
        caller's again."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def __enter__(self) -> ThreadedCollector:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: Any) -> None:
        self.close()
