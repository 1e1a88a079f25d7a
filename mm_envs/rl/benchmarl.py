"""BenchMARL tasks for the bundled scenarios (the ``marl`` extra).

Usage, with nothing else to write::

    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from mm_envs.rl.benchmarl import MaskedMappoConfig, MMParkingTask

    Experiment(
        task=MMParkingTask.RANDOM2.get_task(),  # or get_task({"action_mode": "acceleration"})
        algorithm_config=MaskedMappoConfig.get_from_yaml(),  # or BenchMARL's MasacConfig, MappoConfig
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=ExperimentConfig.get_from_yaml(),
    ).run()

One task per bundled scenario (``SCENARIO1``, ``SCENARIO2``, ``RANDOM1``, ``RANDOM2``,
``RANDOM4``) and per bundled layout family (``LAYOUTS1``, ``LAYOUTS2``, ``LAYOUTS4``: a new
layout at every reset, of the training split unless the config's ``layout_split`` says
otherwise). A task's config is a dict of :class:`~mm_envs.envs.config.EnvConfig`
keywords; the default is :data:`DEFAULT_CONFIG` (residual mode: zero actions are the
LbCS). Every robot is one agent of the single group ``"agents"``; the agent set is
fixed for the whole episode (``finished_agents="stay"``), and ``state`` is the
centralised state of ``env.state()``, for the critics of MAPPO and MASAC.

The envs are native batched TorchRL envs (:class:`~mm_envs.rl.torchrl.MMParkingTorchRLEnv`,
B envs x n agents in one compiled call per step): BenchMARL asks for ``num_envs`` envs
per worker and, as the env's ``batch_size`` is ``(num_envs,)``, uses it as it is (no
``SerialEnv`` of single envs). The observation, state and action specs a task reports
are the unbatched ones (one env), as for VMAS.

A finished robot stays in its group until its env ends (``finished_agents="stay"``), so
the frames BenchMARL collects hold dead agents (docs/environments.md, Dead slots). The
task's replay buffer keeps them out of the losses through :class:`LiveAgents` (applied
to every sample, with BenchMARL's default arguments, nothing to pass): MASAC's losses
(TorchRL's ``SACLoss``: actor, Q-values, temperature) are means weighted by
``priority_weight``, which is set to each agent's ``mask`` (0 for a dead agent), so a
dead agent weighs nothing. ``ClipPPOLoss`` takes no weights, so for MAPPO the package has
its own, :class:`MaskedMappoConfig` (:class:`MaskedMappo`, :class:`MaskedClipPPOLoss`):
the objective, the critic and the entropy terms are means over the live agents of each
minibatch, and the GAE treats an agent's finish as its termination (the env flags it only
on its env's last step), so a dead agent's frames reach no term. BenchMARL's own
``MappoConfig`` runs on the tasks too, masked in part only: ``LiveAgents`` sets a dead
agent's ``advantage`` to 0 (its policy-gradient term vanishes), while the value and the
entropy terms still average over it and the GAE of its last live steps bootstraps from
its dead frames.

TorchRL's ``PettingZooWrapper`` over one :func:`mm_envs.parallel_env` per env (batched by
BenchMARL in a ``SerialEnv``, or a ``ParallelEnv`` with ``parallel_collection``) stays
available, e.g. to compare collection speed: :func:`pettingzoo_task` gives a task's twin
(:class:`MMParkingPettingZooTaskClass`, same name and config) whose envs take that path,
and :func:`pettingzoo_env_fun` is its env maker::

    task = MMParkingTask.RANDOM2.get_task()
    pz_task = pettingzoo_task(task)  # Experiment(task=pz_task, ...): the PettingZooWrapper path
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import warnings
from collections.abc import Callable
from typing import Any

from mm_envs.core._extras import require
from mm_envs.core.domain import load_scenario
from mm_envs.core.generate import family_of
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.mm_parking_v1 import parallel_env
from mm_envs.envs.task import ParkingTask
from mm_envs.rl.torchrl import MMParkingTorchRLEnv

torch = require("torch", "marl", "mm_envs.rl.benchmarl")
_common = require("benchmarl.environments.common", "marl", "mm_envs.rl.benchmarl")
_transforms = require("torchrl.envs.transforms", "marl", "mm_envs.rl.benchmarl")
_pettingzoo = require("torchrl.envs.libs.pettingzoo", "marl", "mm_envs.rl.benchmarl")
_specs = require("torchrl.data", "marl", "mm_envs.rl.benchmarl")
_objectives = require("torchrl.objectives", "marl", "mm_envs.rl.benchmarl")
_algorithms = require("benchmarl.algorithms", "marl", "mm_envs.rl.benchmarl")
_plot = require("matplotlib", "plot", "mm_envs.rl.benchmarl (evaluation videos)")
try:  # TorchRL's CSV logger (BenchMARL's default) writes evaluation videos with it
    from torchvision.io import write_video as _write_video
except ImportError:  # torchvision absent, or a release without video writing
    _write_video = None

__all__ = [
    "DEFAULT_CONFIG",
    "GROUP",
    "LiveAgents",
    "mark_finished",
    "MMParkingPettingZooTaskClass",
    "MaskedClipPPOLoss",
    "MaskedMappo",
    "MaskedMappoConfig",
    "MMParkingTask",
    "MMParkingTaskClass",
    "pettingzoo_env_fun",
    "pettingzoo_task",
]

GROUP = "agents"  # the one agent group, as in VMAS

# residual mode: the LbCS is the zero action, and learning starts from a policy that parks
DEFAULT_CONFIG: dict[str, Any] = {"action_mode": "residual"}


@functools.cache
def _warn_no_video() -> None:
    """Say once per process that BenchMARL's evaluation videos are off, and why."""
    warnings.warn(
        "mm-envs BenchMARL tasks: evaluation videos are off, because the installed torchvision has no "
        "io.write_video (TorchRL's CSV logger writes BenchMARL's videos with it); set "
        "ExperimentConfig.render = False to silence this",
        stacklevel=3,
    )


def mark_finished(td: Any, group: str, who: str) -> None:
    """Set ``("next", group, "terminated")`` and ``"done"`` for an agent live at a frame and
    dead at the next whose own flags were not set: it finished (parked or failed) before its
    env did, and the env flags a finished agent only when the env ends (the fixed agent set).
    Without it a value or Q target of the agent's last live step would bootstrap from its dead
    frames, whose values no masked loss trains. (The time limit ends every agent of an env on
    one step, flagged by the env itself.)

    :param td: frames or transitions with ``(group, "mask")`` and ``("next", group, "mask")``.
    :param group: the agent group.
    :param who: the caller, for the message of a missing mask.
    """
    mask, next_mask = td.get((group, "mask"), None), td.get(("next", group, "mask"), None)
    if mask is None or next_mask is None:
        raise KeyError(
            f"{who}: the batch has no ({group!r}, 'mask') and ('next', {group!r}, 'mask') entries "
            "(the agents that act); they come from MMParkingTorchRLEnv"
        )
    done = td.get(("next", group, "done"))
    finished = (mask & ~next_mask).unsqueeze(-1) & ~done
    td.set(("next", group, "terminated"), td.get(("next", group, "terminated")) | finished)
    td.set(("next", group, "done"), done | finished)


class LiveAgents(_transforms.Transform):
    """A replay-buffer transform that keeps dead agents out of BenchMARL's losses: on every
    sample, ``priority_weight`` (B, n) becomes each agent's ``(group, "mask")`` of the frame
    (times the prioritized sampler's weight when there is one), which TorchRL's ``SACLoss``
    uses for weighted means, and ``(group, "advantage")``, where present (MAPPO), is set to 0
    for a dead agent (module docstring: what that leaves with BenchMARL's ``MappoConfig``,
    and :class:`MaskedMappoConfig`, which masks every term).

    On a transition (MASAC's replay) it also marks an agent that finished at it as terminated
    (:func:`mark_finished`), so that its Q target does not bootstrap from its dead frames. A
    frame always holds a live agent (an env ends when its last agent finishes), so the weights
    never sum to 0.

    :param group: the agent group.
    """

    def __init__(self, group: str = "agents") -> None:
        super().__init__()
        self.group = group

    def forward(self, tensordict: Any) -> Any:
        """The sample with its weights and advantages (module docstring).

        :param tensordict: a sample of the group's replay buffer.
        """
        mask = tensordict.get((self.group, "mask"), None)
        if mask is None:
            raise KeyError(
                f"LiveAgents: the sample has no ({self.group!r}, 'mask') entry (the agents that act); "
                "it comes from MMParkingTorchRLEnv"
            )
        if tensordict.get(("next", self.group, "mask"), None) is not None:  # a transition (MASAC's replay)
            mark_finished(tensordict, self.group, "LiveAgents")
        weight = mask.to(torch.float32)
        prior = tensordict.get("priority_weight", None)
        if prior is not None and prior.shape != weight.shape:  # the prioritized sampler's (B,) weights
            weight = weight * prior.reshape(*prior.shape, *([1] * (weight.ndim - prior.ndim)))
        tensordict.set("priority_weight", weight)
        advantage = tensordict.get((self.group, "advantage"), None)
        if advantage is not None:
            tensordict.set((self.group, "advantage"), advantage * mask.unsqueeze(-1).to(advantage.dtype))
        return tensordict

    def _call(self, tensordict: Any) -> Any:
        return self.forward(tensordict)


class MaskedClipPPOLoss(_objectives.ClipPPOLoss):
    """TorchRL's ``ClipPPOLoss`` whose loss terms are means over the live agents of the sample.

    Each ``loss_*`` term (objective, entropy, critic) is computed per frame and agent
    (TorchRL's ``reduction="none"``: (B, n) once TorchRL dropped the trailing 1), then reduced
    with the sample's ``mask_key`` (B, n): ``sum(term * mask) / max(sum(mask), 1)``. A dead
    agent (mask False) thus weighs nothing in the value loss and the entropy bonus either, and
    a batch of live agents only gives the plain means of ``ClipPPOLoss``. The value clipping
    (``clip_value``) is per element in TorchRL, so it is kept out of the dead agents too; the
    logged statistics (``clip_fraction``, ``entropy``, ``kl_approx``, ``ESS``) stay TorchRL's
    means over every agent.

    :param args: ``ClipPPOLoss``'s positional arguments (actor, critic).
    :param mask_key: the (B, n) bool key of the agents that act, ``(group, "mask")``.
    :param kwargs: ``ClipPPOLoss``'s keywords, except ``reduction`` (the per-sample terms
        are what is masked).
    """

    # TorchRL's LossModule checks the networks it turns functional against the class's annotations
    actor_network: Any
    critic_network: Any
    actor_network_params: Any
    critic_network_params: Any
    target_actor_network_params: Any
    target_critic_network_params: Any

    def __init__(self, *args: Any, mask_key: tuple[str, str] = (GROUP, "mask"), **kwargs: Any) -> None:
        if kwargs.get("reduction", "none") != "none":
            raise ValueError(
                f"MaskedClipPPOLoss: reduction={kwargs['reduction']!r} is not taken (the loss reduces its "
                "per-sample terms over the live agents itself)"
            )
        kwargs["reduction"] = "none"
        super().__init__(*args, **kwargs)
        self.mask_key = mask_key

    def forward(self, tensordict: Any) -> Any:
        """``ClipPPOLoss``'s outputs, every ``loss_*`` a mean over the live agents.

        :param tensordict: a sample holding ``mask_key`` beside ``ClipPPOLoss``'s inputs.
        """
        mask = tensordict.get(self.mask_key, None)
        if mask is None:
            raise KeyError(
                f"MaskedClipPPOLoss: the sample has no {self.mask_key!r} entry (the agents that act); "
                "it comes from MMParkingTorchRLEnv"
            )
        out = super().forward(tensordict)
        weight = mask.to(torch.float32)
        live = weight.sum().clamp_min(1.0)  # a sample always holds a live agent; 1 guards an empty one
        for key in [k for k in out.keys() if isinstance(k, str) and k.startswith("loss_")]:
            term = out.get(key)
            if term.numel() != weight.numel():
                raise ValueError(
                    f"MaskedClipPPOLoss: {key} has shape {tuple(term.shape)}, the mask {self.mask_key!r} "
                    f"{tuple(mask.shape)}: one term per frame and agent was expected"
                )
            out.set(key, (term.reshape(weight.shape) * weight).sum() / live)
        return out


class MaskedMappo(_algorithms.Mappo):
    """BenchMARL's MAPPO with :class:`MaskedClipPPOLoss`: the objective, the critic and the
    entropy terms are means over the live agents (``(group, "mask")``) of each minibatch.

    The GAE of a batch treats an agent's finish as its termination: with the fixed agent set
    the env flags an agent ``terminated`` only on its env's last step, so a robot that parks
    (or fails) earlier would bootstrap its last live steps' advantages and value targets from
    its dead frames (their rewards and the values the masked critic is never fitted on).
    Built by :class:`MaskedMappoConfig`; its keywords are those of BenchMARL's ``Mappo``.
    """

    def process_batch(self, group: str, batch: Any) -> Any:
        """BenchMARL's batch processing (GAE), with ``("next", group, "terminated")`` and
        ``"done"`` set for an agent live at a frame and dead at the next, while its own flags
        were not set: it finished before its env did, so it parked or failed (the time limit
        ends every agent of an env on one step, flagged by the env).

        :param group: the agent group.
        :param batch: a collected batch (envs, frames) of the group.
        """
        mark_finished(batch, group, "MaskedMappo")
        return super().process_batch(group, batch)

    def _get_loss(self, group: str, policy_for_loss: Any, continuous: bool) -> tuple[Any, bool]:
        """BenchMARL's MAPPO loss (its arguments, keys and GAE) as a :class:`MaskedClipPPOLoss`.

        :param group: the agent group.
        :param policy_for_loss: the group's actor.
        :param continuous: whether the actions are continuous.
        """
        loss_module = MaskedClipPPOLoss(
            actor=policy_for_loss,
            critic=self.get_critic(group),
            mask_key=(group, "mask"),
            clip_epsilon=self.clip_epsilon,
            entropy_coeff=self.entropy_coef,
            critic_coeff=self.critic_coef,
            loss_critic_type=self.loss_critic_type,
            normalize_advantage=False,
        )
        loss_module.set_keys(
            reward=(group, "reward"),
            action=(group, "action"),
            done=(group, "done"),
            terminated=(group, "terminated"),
            advantage=(group, "advantage"),
            value_target=(group, "value_target"),
            value=(group, "state_value"),
            sample_log_prob=(group, "log_prob"),
        )
        loss_module.make_value_estimator(
            _objectives.ValueEstimators.GAE, gamma=self.experiment_config.gamma, lmbda=self.lmbda
        )
        return loss_module, False


@dataclasses.dataclass
class MaskedMappoConfig(_algorithms.MappoConfig):
    """The configuration of :class:`MaskedMappo`: BenchMARL's ``MappoConfig`` fields, and its
    YAML defaults (``benchmarl/conf/algorithm/mappo.yaml``) by :meth:`get_from_yaml`."""

    @staticmethod
    def associated_class() -> type[MaskedMappo]:
        return MaskedMappo

    @classmethod
    def get_from_yaml(cls, path: str | None = None) -> MaskedMappoConfig:
        """The config of a YAML file, or of BenchMARL's MAPPO defaults.

        :param path: a YAML file of ``MappoConfig`` fields; ``None`` for BenchMARL's ``mappo.yaml``.
        """
        if path is None:
            return cls(**_algorithms.MappoConfig._load_from_yaml("mappo"))
        return super().get_from_yaml(path)


class MMParkingTaskClass(_common.TaskClass):
    """A bundled scenario as a BenchMARL task (:class:`MMParkingTask` makes these).

    :param name: the task's name, the scenario's in capitals (``"RANDOM2"``).
    :param config: :class:`~mm_envs.envs.config.EnvConfig` keywords; ``scenario`` may
        name another scenario (a bundled name or a TOML path) with as many robots (one
        with another count is refused: the task's name would not say what runs).
    """

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        config = dict(DEFAULT_CONFIG if config is None else config)
        config.setdefault("scenario", name.lower())
        # validated here, against the scenario too (a task of one env is built), so that a
        # bad config fails when the task is made, not when BenchMARL builds its envs
        where = f"MMParkingTask.{name}"
        task = ParkingTask(EnvConfig.from_kwargs(where, **config), 1)
        family = family_of(name.lower())
        named = family.robots if family is not None else load_scenario(name.lower()).n_robots
        if task.n != named:
            raise ValueError(
                f"{where}: scenario {config['scenario']!r} has {task.n} robots, the task {name} has {named} "
                f"(scenario {name.lower()!r}); use the task of {task.n} robots"
            )
        super().__init__(name, config)

    def _env_kwargs(self) -> dict[str, Any]:
        kwargs = copy.deepcopy(self.config)
        kwargs.setdefault("render_mode", "rgb_array")
        kwargs["finished_agents"] = "stay"  # BenchMARL stacks a fixed group of agents
        return kwargs

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Callable[[], Any]:
        """A maker of one batched TorchRL env of ``num_envs`` envs (used by BenchMARL as it is).

        :param num_envs: number of envs B of the batched env (its ``batch_size`` is ``(B,)``).
        :param continuous_actions: must be true (the actions are accelerations).
        :param seed: the seed of the first reset (env i gets ``seed + i``).
        :param device: the TorchRL device.
        """
        self._check_continuous(continuous_actions)
        kwargs = self._env_kwargs()

        def make() -> Any:
            return MMParkingTorchRLEnv(num_envs=num_envs, group=GROUP, seed=seed, device=device, **kwargs)

        return make

    def _check_continuous(self, continuous_actions: bool) -> None:
        if not continuous_actions:
            raise ValueError(f"MMParkingTask.{self.name} has continuous actions only, got continuous_actions=False")

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: Any) -> bool:
        """Whether BenchMARL renders evaluation videos: its default (``render=True``) writes
        them through TorchRL's CSV logger with ``torchvision.io.write_video``, which recent
        torchvision releases no longer have; without it the videos are off, with one
        warning, instead of an ``AttributeError`` at the first evaluation."""
        if _write_video is None:
            _warn_no_video()
            return False
        return True

    def max_steps(self, env: Any) -> int:
        """The episode's step limit (``time_limit / dt``, or ``max_episode_steps``)."""
        return EnvConfig.from_kwargs(f"MMParkingTask.{self.name}", **self.config).step_limit

    def group_map(self, env: Any) -> dict[str, list[str]]:
        return env.group_map

    # BenchMARL builds its models from the specs of one env: the unbatched ones (for the
    # PettingZoo path, whose env has batch_size (), they are the specs themselves)
    def state_spec(self, env: Any) -> Any:
        return _specs.Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_mask_spec(self, env: Any) -> Any:
        return None

    def observation_spec(self, env: Any) -> Any:
        return self._group_entries(env, keep="observation")

    def info_spec(self, env: Any) -> Any:
        return self._group_entries(env, keep="info")

    def _group_entries(self, env: Any, keep: str) -> Any:
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != keep:
                    del spec[(group, key)]
        del spec["state"]
        return spec

    def action_spec(self, env: Any) -> Any:
        return env.full_action_spec_unbatched

    def get_replay_buffer_transforms(self, env: Any, group: str) -> list[Any]:
        """:class:`LiveAgents` of ``group``: dead agents out of the losses (module docstring).

        :param env: the env.
        :param group: the agent group.
        """
        return [LiveAgents(group)]

    @staticmethod
    def log_info(batch: Any) -> dict[str, float]:
        """Share of finished episodes in the batch whose robots all parked."""
        done = batch.get(("next", "done")).reshape(-1)
        if not bool(done.any()):
            return {}
        success = batch.get(("next", GROUP, "info", "is_success")).reshape(done.shape[0], -1)
        parked = success[done].bool()
        return {
            "mm_parking/episode_success": float(parked.all(dim=-1).float().mean()),
            "mm_parking/robots_parked": float(parked.float().mean()),
        }

    @staticmethod
    def env_name() -> str:
        return "mm_parking"


def pettingzoo_env_fun(
    task: MMParkingTaskClass, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
) -> Callable[[], Any]:
    """A maker of one TorchRL ``PettingZooWrapper`` over :func:`mm_envs.parallel_env` (batch_size ``()``).

    BenchMARL stacks ``num_envs`` of these in a ``SerialEnv`` (or a ``ParallelEnv``).

    :param task: the task (its name and config).
    :param num_envs: ignored here: BenchMARL stacks single envs.
    :param continuous_actions: must be true (the actions are accelerations).
    :param seed: the env's seed.
    :param device: the TorchRL device.
    """
    task._check_continuous(continuous_actions)
    kwargs = task._env_kwargs()

    def make() -> Any:
        env = parallel_env(**kwargs)
        return _pettingzoo.PettingZooWrapper(
            env,
            return_state=True,
            group_map={GROUP: list(env.possible_agents)},
            use_mask=False,
            seed=seed,
            device=device,
        )

    return make


class MMParkingPettingZooTaskClass(MMParkingTaskClass):
    """The same task through TorchRL's ``PettingZooWrapper``, one ``ParallelEnv`` per env.

    :param name: the task's name, the scenario's in capitals (``"RANDOM2"``).
    :param config: :class:`~mm_envs.envs.config.EnvConfig` keywords, as for :class:`MMParkingTaskClass`.
    """

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Callable[[], Any]:
        """:func:`pettingzoo_env_fun` of this task.

        :param num_envs: ignored here: BenchMARL stacks single envs in a ``SerialEnv``.
        :param continuous_actions: must be true (the actions are accelerations).
        :param seed: the env's seed.
        :param device: the TorchRL device.
        """
        return pettingzoo_env_fun(self, num_envs, continuous_actions, seed, device)

    def get_replay_buffer_transforms(self, env: Any, group: str) -> list[Any]:
        """None: the ``PettingZooWrapper`` has no per-agent ``mask`` of finished agents (its
        agents stay in the group), so this twin's losses average over dead agents too; it is
        for comparing collection speed.

        :param env: the env.
        :param group: the agent group.
        """
        return []


def pettingzoo_task(task: MMParkingTaskClass) -> MMParkingPettingZooTaskClass:
    """The same task (name and config) through TorchRL's ``PettingZooWrapper``.

    :param task: a task of :class:`MMParkingTask` (``MMParkingTask.RANDOM2.get_task()``).
    """
    return MMParkingPettingZooTaskClass(task.name, copy.deepcopy(task.config))


class MMParkingTask(_common.Task):
    """The bundled scenarios as BenchMARL tasks; ``get_task(config)`` gives the task class."""

    SCENARIO1 = None
    SCENARIO2 = None
    RANDOM1 = None
    RANDOM2 = None
    RANDOM4 = None
    # the layout families: a new layout at every reset (EnvConfig.layout_split)
    LAYOUTS1 = None
    LAYOUTS2 = None
    LAYOUTS4 = None

    @staticmethod
    def associated_class() -> type[MMParkingTaskClass]:
        return MMParkingTaskClass

    def get_from_yaml(self, path: str | None = None) -> MMParkingTaskClass:
        """The task with :data:`DEFAULT_CONFIG`, or with the keywords of a YAML file.

        :param path: a YAML file of ``EnvConfig`` keywords; ``None`` for the defaults
            (the package ships no YAML inside BenchMARL's configuration tree).
        """
        if path is None:
            return self.get_task(dict(DEFAULT_CONFIG))
        yaml = require("yaml", "rl", "MMParkingTask.get_from_yaml")
        with open(path, encoding="utf-8") as fh:
            config = yaml.safe_load(fh) or {}
        if not isinstance(config, dict):
            raise ValueError(f"{path}: a task config is a mapping of EnvConfig keywords, got {type(config).__name__}")
        return self.get_task(config)
