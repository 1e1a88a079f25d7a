"""A native batched TorchRL env: :func:`mm_envs.batched_parallel_env` as one ``EnvBase`` (the ``marl`` extra).

:class:`MMParkingTorchRLEnv` holds B multi-agent parking envs in one batched simulation
(one compiled call per step) and speaks TorchRL's multi-agent conventions, as its VMAS
wrapper does: ``batch_size == (B,)``, no ``SerialEnv``/``ParallelEnv`` around it, and
one agent group (default ``"agents"``) of all n robots. Entries, with B envs and n agents:

* ``(group, "observation")`` (B, n, D) float32 in [-1, 1], ``"state"`` (B, n D) float32
  (``env.state()``: every agent's observation, for centralised critics);
* ``(group, "info", key)`` for the numeric infos, dtypes kept: ``is_success`` (B, n) bool,
  ``violation`` (B, n) int64 (index into ``mm_envs.VIOLATIONS``, -1 none),
  ``avoidance_minima`` (B, n, 7) float64, ``cost`` and ``lyapunov`` (B, n) float64,
  ``reference_action`` (B, n, 4) float32, ``agent_mask`` (B, n) bool;
* ``(group, "mask")`` (B, n) bool: the agent acts in its env's episode (``agent_mask``
  outside the infos, which BenchMARL drops before its replay buffer; TorchRL's name for it, as
  its ``PettingZooWrapper(use_mask=True)``): a row whose ``mask`` is False is a finished
  (or absent) agent's, no transition (docs/environments.md, Dead slots);
* ``(group, "action")`` (B, n, 4) float32 in [-1, 1]; ``(group, "reward")`` (B, n, 1) float32;
* ``(group, "done" | "terminated" | "truncated")`` (B, n, 1) bool, the agents' own flags,
  and root ``"done" | "terminated" | "truncated"`` (B, 1). Every agent of an env finishes
  on the same step (the fixed agent set), so root ``done`` is any (= every) agent done.
  As in the RLlib adapter, exactly one root flag of an ended env is set: ``terminated``
  when every agent terminated, ``truncated`` when some agent was truncated.

An ended env stays ended until TorchRL resets it through ``_reset`` (``rollout`` with
``break_when_any_done=False`` and the collectors do): the batched env runs with
``autoreset_mode="disabled"`` and a ``"_reset"`` mask resets only those envs. A seed
(``seed=`` or ``set_seed``) is used by the next full reset: env i gets seed + i. With a
layout family as the scenario, a ``"layout_seed"`` entry (B,) int64 of the reset tensordict
fixes the next layout of each env it resets (``env.reset(TensorDict({"layout_seed": seeds},
batch_size=[B]))``); without it, each reset draws a new one.

Usage::

    from mm_envs.rl.torchrl import MMParkingTorchRLEnv

    env = MMParkingTorchRLEnv(num_envs=32, scenario="random2", action_mode="residual", seed=0)
    td = env.rollout(1200, break_when_any_done=False)  # (32, 1200) steps
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from mm_envs.core._extras import require
from mm_envs.envs import BatchedParallelEnv, batched_parallel_env
from mm_envs.envs.autoreset import autoreset_mode as autoreset_mode_of
from mm_envs.envs.info import BATCHED_INFO

torch = require("torch", "marl", "the TorchRL env")
_tensordict = require("tensordict", "marl", "the TorchRL env")
_specs = require("torchrl.data", "marl", "the TorchRL env")
_envs = require("torchrl.envs", "marl", "the TorchRL env")

__all__ = ["INFO_KEYS", "MMParkingTorchRLEnv"]

# the numeric infos of BatchedParallelEnv (BATCHED_INFO): key -> (torch dtype, shape after (B, n))
INFO_KEYS: dict[str, tuple[Any, tuple[int, ...]]] = {
    key: (torch.from_numpy(np.zeros(0, dtype=field.dtype)).dtype, field.shape) for key, field in BATCHED_INFO.items()
}

# root entries a group of that name would clash with
_ROOT_KEYS = frozenset({"state", "done", "terminated", "truncated", "_reset", "next"})


class MMParkingTorchRLEnv(_envs.EnvBase):
    """B multi-agent parking envs as one batched TorchRL env (module docstring: the entries).

    :param num_envs: number of environments B (the env's ``batch_size`` is ``(B,)``).
    :param scenario: bundled scenario name, TOML path or Scenario.
    :param device: the torch device of the tensors (the simulation runs on the CPU).
    :param seed: seed of the first reset (env i gets ``seed + i``); None: unseeded.
    :param group: name of the one agent group.
    :param kwargs: ``parallel`` and any :class:`~mm_envs.envs.config.EnvConfig` field, for
        :func:`~mm_envs.envs.batched.batched_parallel_env`; ``autoreset_mode`` may only be
        ``"disabled"`` (the default here), ``violation_names`` only False.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Any = "scenario2",
        device: Any = "cpu",
        seed: int | None = None,
        group: str = "agents",
        **kwargs: Any,
    ) -> None:
        if not isinstance(group, str) or not group or group in _ROOT_KEYS:
            raise ValueError(f"group must be a non-empty name other than {sorted(_ROOT_KEYS)}, got {group!r}")
        if "autoreset_mode" in kwargs:
            given = kwargs.pop("autoreset_mode")
            if autoreset_mode_of(given) != AutoresetMode.DISABLED:
                raise ValueError(
                    f"MMParkingTorchRLEnv resets ended envs through TorchRL's _reset: autoreset_mode must be "
                    f"'disabled' (the default), got autoreset_mode={given!r}"
                )
        if kwargs.get("violation_names"):
            raise ValueError(
                "MMParkingTorchRLEnv: violation_names=True adds string infos, which a tensordict cannot hold; "
                "read mm_envs.VIOLATIONS[violation] instead"
            )
        env = batched_parallel_env(
            num_envs=num_envs, scenario=scenario, autoreset_mode=AutoresetMode.DISABLED, **kwargs
        )
        super().__init__(device=device, batch_size=torch.Size([env.num_envs]))
        self._env: BatchedParallelEnv = env
        self._group = group
        self._seed: int | None = None
        # the last outputs, for an all-False "_reset" (nothing to reset) and the done
        # flags of envs a partial reset leaves alone; replaced, never written in place,
        # since tensors handed out share their memory
        self._obs: np.ndarray | None = None
        self._infos: dict[str, np.ndarray] = {}
        self._terminated = np.zeros((env.num_envs, env.n), dtype=np.bool_)
        self._truncated = np.zeros((env.num_envs, env.n), dtype=np.bool_)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)
        self.is_closed = False

    # ------------------------------------------------------------------ specs

    def _make_specs(self) -> None:
        B, n = self._env.num_envs, self._env.n
        D = self._env.single_observation_space.shape[0]
        group, dev = self._group, self.device
        bn = (B, n)

        def flag(shape: tuple[int, ...]) -> Any:
            return _specs.Categorical(n=2, shape=shape, dtype=torch.bool, device=dev)

        def bounded(low: float, high: float, shape: tuple[int, ...], dtype: Any) -> Any:
            return _specs.Bounded(low=low, high=high, shape=shape, dtype=dtype, device=dev)

        info = {}
        for key, (dtype, tail) in INFO_KEYS.items():
            shape = bn + tail
            bounds = BATCHED_INFO[key].bounds
            if dtype == torch.bool:
                info[key] = flag(shape)
            elif bounds is not None:
                info[key] = bounded(*bounds, shape, dtype)
            else:
                info[key] = _specs.Unbounded(shape=shape, dtype=dtype, device=dev)
        group_obs = _specs.Composite(
            observation=bounded(-1.0, 1.0, bn + (D,), torch.float32),
            mask=flag(bn),
            info=_specs.Composite(info, shape=bn, device=dev),
            shape=bn,
            device=dev,
        )
        self.full_observation_spec = _specs.Composite(
            {group: group_obs, "state": bounded(-1.0, 1.0, (B, n * D), torch.float32)}, shape=(B,), device=dev
        )
        self.full_action_spec = _specs.Composite(
            {group: _specs.Composite(action=bounded(-1.0, 1.0, bn + (4,), torch.float32), shape=bn, device=dev)},
            shape=(B,),
            device=dev,
        )
        self.full_reward_spec = _specs.Composite(
            {
                group: _specs.Composite(
                    reward=_specs.Unbounded(shape=bn + (1,), dtype=torch.float32, device=dev), shape=bn, device=dev
                )
            },
            shape=(B,),
            device=dev,
        )
        flags = ("done", "terminated", "truncated")
        self.full_done_spec = _specs.Composite(
            {
                **{k: flag((B, 1)) for k in flags},
                group: _specs.Composite({k: flag(bn + (1,)) for k in flags}, shape=bn, device=dev),
            },
            shape=(B,),
            device=dev,
        )

    # ------------------------------------------------------------------ EnvBase

    def _set_seed(self, seed: int | None) -> None:
        # used by the next full reset; EnvBase.set_seed returns the next env's seed
        self._seed = seed

    def _reset(self, tensordict: Any = None, **kwargs: Any) -> Any:
        B = self._env.num_envs
        mask = self._reset_mask(tensordict)
        layout = None if tensordict is None else tensordict.get("layout_seed", None)
        options = {} if layout is None else {"layout_seed": layout.reshape(B).cpu().numpy()}
        if mask is None or mask.all() or self._obs is None:
            # the first reset is a full one: the batched env has no state to keep before it
            seed, self._seed = self._seed, None
            obs, infos = self._env.reset(seed=seed, options=options or None)
            self._terminated = np.zeros((B, self._env.n), dtype=np.bool_)
            self._truncated = np.zeros((B, self._env.n), dtype=np.bool_)
        elif mask.any():
            obs, infos = self._env.reset(options={"reset_mask": mask, **options})
            self._terminated = self._terminated & ~mask[:, None]
            self._truncated = self._truncated & ~mask[:, None]
        else:
            obs, infos = self._obs, self._infos  # nothing to reset
        self._obs, self._infos = obs, infos
        return self._output(obs, infos, self._terminated, self._truncated)

    def _reset_mask(self, tensordict: Any) -> np.ndarray | None:
        """The (B,) bool mask of ``"_reset"`` (or ``(group, "_reset")``), None if absent."""
        if tensordict is None:
            return None
        reset = tensordict.get("_reset", None)
        if reset is None:
            reset = tensordict.get((self._group, "_reset"), None)
        if reset is None:
            return None
        # (B, 1), (B,), (B, n, 1) or (B, n): an env resets when any of its entries says so
        return reset.reshape(self._env.num_envs, -1).any(-1).cpu().numpy()

    def _step(self, tensordict: Any) -> Any:
        action = tensordict.get((self._group, "action"), None)
        if action is None:  # TorchRL's own message would be an AttributeError of None
            raise KeyError(
                f"step: the tensordict has no action at ({self._group!r}, 'action'); set one of shape "
                f"{tuple(self.full_action_spec[self._group, 'action'].shape)} (e.g. env.rand_action(td))"
            )
        actions = action.detach().to(device="cpu", dtype=torch.float32).numpy()
        obs, rewards, terminated, truncated, infos = self._env.step(actions)
        self._obs, self._infos = obs, infos
        self._terminated, self._truncated = terminated, truncated
        return self._output(obs, infos, terminated, truncated, rewards)

    def _output(
        self,
        obs: np.ndarray,
        infos: dict[str, np.ndarray],
        terminated: np.ndarray,
        truncated: np.ndarray,
        rewards: np.ndarray | None = None,
    ) -> Any:
        """One tensordict of the batch from the batched env's arrays (no copies on the CPU)."""
        B, n = self._env.num_envs, self._env.n
        dev = self.device
        term = torch.from_numpy(terminated)
        trunc = torch.from_numpy(truncated)
        done = term | trunc
        group = {
            "observation": torch.from_numpy(obs),
            "mask": torch.from_numpy(infos["agent_mask"]),
            "done": done.unsqueeze(-1),
            "terminated": term.unsqueeze(-1),
            "truncated": trunc.unsqueeze(-1),
            "info": _tensordict.TensorDict(
                {key: torch.from_numpy(infos[key]) for key in INFO_KEYS}, batch_size=(B, n), device=dev
            ),
        }
        if rewards is not None:
            group["reward"] = torch.from_numpy(rewards.astype(np.float32)).unsqueeze(-1)
        any_truncated = trunc.any(-1, keepdim=True)
        source = {
            self._group: _tensordict.TensorDict(group, batch_size=(B, n), device=dev),
            "state": torch.from_numpy(self._env.state()),
            # every agent ends on its env's last step: done = terminated | truncated at the root too
            "done": done.any(-1, keepdim=True),
            "terminated": term.all(-1, keepdim=True) & ~any_truncated,
            "truncated": any_truncated,
        }
        return _tensordict.TensorDict(source, batch_size=(B,), device=dev)

    # ------------------------------------------------------------------ extras

    @property
    def group_map(self) -> dict[str, list[str]]:
        """``{group: ["mm_0", ..., "mm_{n-1}"]}``: one group of every agent."""
        return {self._group: list(self._env.possible_agents)}

    @property
    def num_envs(self) -> int:
        """Number of environments B."""
        return self._env.num_envs

    @property
    def n_agents(self) -> int:
        """Number of agents n per env."""
        return self._env.n

    @property
    def batched_env(self) -> BatchedParallelEnv:
        """The wrapped :class:`~mm_envs.envs.batched.BatchedParallelEnv`."""
        return self._env

    @property
    def config(self) -> Any:
        """The :class:`~mm_envs.envs.config.EnvConfig` of the envs."""
        return self._env.config

    def render(self, env_index: int = 0) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 of env ``env_index`` (``render_mode="rgb_array"``), else None.

        :param env_index: which of the B envs to draw.
        """
        return self._env.render(env_index)

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Close the batched env (its renderer).

        :param raise_if_closed: as in ``EnvBase.close``.
        """
        self._env.close()
        super().close(raise_if_closed=raise_if_closed)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_envs={self.num_envs}, scenario={self._env.scenario.name!r}, "
            f"n_agents={self.n_agents}, group={self._group!r}, batch_size={self.batch_size}, device={self.device})"
        )
