"""The package's BenchMARL tasks run MAPPO and IPPO through BenchMARL's Experiment."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl")
import torch  # noqa: E402
from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.experiment.callback import Callback  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402
from torchrl.envs import SerialEnv  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402

import mm_envs  # noqa: E402
from mm_envs.rl.benchmarl import (  # noqa: E402
    DEFAULT_CONFIG,
    GROUP,
    MMParkingPettingZooTaskClass,
    MMParkingTask,
    pettingzoo_task,
)
from mm_envs.rl.torchrl import MMParkingTorchRLEnv  # noqa: E402


def _small_experiment_config(folder) -> ExperimentConfig:
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = 2
    cfg.max_n_frames = None
    cfg.on_policy_collected_frames_per_batch = 200
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 100
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.save_folder = str(folder)
    return cfg


@pytest.mark.parametrize("path", ["native", "pettingzoo"])
@pytest.mark.parametrize("algorithm", [MappoConfig, IppoConfig], ids=["mappo", "ippo"])
def test_two_iterations_on_random2(algorithm, path, tmp_path) -> None:
    task = MMParkingTask.RANDOM2.get_task()
    experiment = Experiment(
        task=task if path == "native" else pettingzoo_task(task),
        algorithm_config=algorithm.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=_small_experiment_config(tmp_path),
    )
    experiment.run()
    assert experiment.n_iters_performed == 2
    assert experiment.total_frames == 400
    assert experiment.group_map == {GROUP: ["mm_0", "mm_1"]}
    # the centralised critic of MAPPO sees the state: every agent's observation
    assert experiment.state_spec["state"].shape[-1] == 2 * experiment.observation_spec[GROUP, "observation"].shape[-1]
    # the specs BenchMARL builds its models from are those of one env, on either path
    assert experiment.observation_spec[GROUP, "observation"].shape[:-1] == (2,)
    assert experiment.action_spec[GROUP, "action"].shape == (2, 4)
    # native: the batched env of the 2 envs per worker, as it is; pettingzoo: a SerialEnv of 2
    env = experiment.env_func().base_env
    if path == "native":
        assert type(env) is MMParkingTorchRLEnv and env.batch_size == (2,)
    else:
        assert type(env) is SerialEnv and env.batch_size == (2,)


@pytest.mark.parametrize("task", list(MMParkingTask), ids=lambda t: t.name)
def test_every_bundled_scenario_is_a_task(task) -> None:
    t = task.get_task()
    assert t.config == {**DEFAULT_CONFIG, "scenario": task.name.lower()}
    env = t.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    assert isinstance(env, MMParkingTorchRLEnv) and env.batch_size == (2,)
    family = mm_envs.core.generate.family_of(task.name.lower())  # the layout families' tasks
    n = family.robots if family else len(mm_envs.load_scenario(task.name.lower()).robots)
    assert t.group_map(env) == {GROUP: [f"mm_{i}" for i in range(n)]}
    assert t.max_steps(env) == 1200
    torch.manual_seed(0)  # the random actions too: an unseeded draw may end an episode in 3 steps
    td = env.rollout(3)
    assert td.get(("next", GROUP, "observation")).shape[:3] == (2, 3, n)
    assert not t.log_info(td)  # no episode ended


def test_both_paths_report_the_same_specs_of_one_env() -> None:
    native = MMParkingTask.RANDOM2.get_task()
    pz = pettingzoo_task(native)
    assert type(pz) is MMParkingPettingZooTaskClass and (pz.name, pz.config) == (native.name, native.config)
    env = native.get_env_fun(num_envs=3, continuous_actions=True, seed=0, device="cpu")()
    pz_env = pz.get_env_fun(num_envs=3, continuous_actions=True, seed=0, device="cpu")()
    assert isinstance(pz_env, PettingZooWrapper) and pz_env.batch_size == ()
    assert native.group_map(env) == pz.group_map(pz_env)
    assert native.max_steps(env) == pz.max_steps(pz_env)
    for spec in ("observation_spec", "state_spec", "action_spec"):
        ours, theirs = getattr(native, spec)(env), getattr(pz, spec)(pz_env)
        assert ours.shape == theirs.shape == ()
        assert {k: v.shape for k, v in ours.items(True, True)} == {k: v.shape for k, v in theirs.items(True, True)}
    # the infos too; the native env adds agent_mask (the ParallelEnv reports no such info)
    ours = {k: v.shape for k, v in native.info_spec(env).items(True, True)}
    theirs = {k: v.shape for k, v in pz.info_spec(pz_env).items(True, True)}
    assert ours.pop((GROUP, "info", "agent_mask")) == (2,)
    assert ours == theirs


def test_log_info_on_a_batch_of_the_native_env() -> None:
    task = MMParkingTask.SCENARIO1.get_task()
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    td = env.rollout(480, policy=lambda td: td.update(env.full_action_spec.zero()), break_when_any_done=False)
    # zero residual = the LbCS: both robots park in both envs (episodes end at step 480)
    assert task.log_info(td) == {"mm_parking/episode_success": 1.0, "mm_parking/robots_parked": 1.0}


def test_a_bad_task_keyword_fails_when_the_task_is_made() -> None:
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        MMParkingTask.RANDOM1.get_task({"frameskip": 2})
    with pytest.raises(ValueError, match="continuous actions only"):
        MMParkingTask.RANDOM1.get_task().get_env_fun(1, False, 0, "cpu")


def test_a_task_runs_what_its_name_says() -> None:
    # another scenario of as many robots is the task's to run; one of another count is refused
    assert MMParkingTask.RANDOM2.get_task({"scenario": "scenario1"}).config["scenario"] == "scenario1"
    with pytest.raises(
        ValueError, match=r"MMParkingTask.RANDOM2: scenario 'random4' has 4 robots, the task RANDOM2 has 2"
    ):
        MMParkingTask.RANDOM2.get_task({"scenario": "random4"})


@pytest.mark.parametrize(
    ("config", "needle"),
    [
        ({"scenario": "no_such_scenario"}, "no_such_scenario"),
        ({"scenario": "scenario1", "random_start": True}, "random_start=True"),
    ],
)
def test_a_config_that_fails_in_the_env_fails_at_get_task(config: dict, needle: str) -> None:
    # both passed get_task before and failed only when BenchMARL built the envs
    with pytest.raises((ValueError, OSError, mm_envs.ScenarioError), match=needle):
        MMParkingTask.SCENARIO1.get_task(config)


# ---------------------------------------------------------------------- dead agents


def _masac_experiment(tmp_path, task, frames: int = 480, **config):
    from benchmarl.algorithms import MasacConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = 1
    cfg.max_n_frames = None
    cfg.off_policy_collected_frames_per_batch = frames
    cfg.off_policy_n_envs_per_worker = 2
    cfg.off_policy_n_optimizer_steps = 2
    cfg.off_policy_train_batch_size = 64
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.save_folder = str(tmp_path)
    for key, value in config.items():
        setattr(cfg, key, value)
    return Experiment(
        task=task,
        algorithm_config=MasacConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )


def test_the_mask_marks_the_agents_that_act() -> None:
    env = MMParkingTask.SCENARIO1.get_task().get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    td = env.rollout(470, policy=lambda td: td.update(env.full_action_spec.zero()), break_when_any_done=False)
    mask = td.get((GROUP, "mask"))
    assert torch.equal(mask, td.get((GROUP, "info", "agent_mask")))
    # zero residual = the LbCS: robot 1 parks at step ~427, then stays in its group, dead
    assert mask[:, :400].all() and not mask[:, -1].all() and mask.any(-1).all()


def test_masac_losses_ignore_dead_agents(tmp_path) -> None:
    """A MASAC run of 960 frames in which robots park early: every sample of the replay buffer
    weighs each agent by its mask, and the dead agents' rewards do not move the Q loss."""
    from mm_envs.rl.benchmarl import LiveAgents

    experiment = _masac_experiment(
        tmp_path, MMParkingTask.SCENARIO1.get_task({"action_mode": "residual", "action_scale": [0.01] * 4}), frames=960
    )
    experiment.run()
    buffer = experiment.replay_buffers[GROUP]
    stored = buffer.storage.get(torch.arange(len(buffer)))
    assert not stored.get((GROUP, "mask")).all()  # the collected frames hold dead agents
    assert any(isinstance(t, LiveAgents) for t in buffer.transform)
    torch.manual_seed(0)
    sample = buffer.sample()
    mask = sample.get((GROUP, "mask"))
    assert torch.equal(sample.get("priority_weight"), mask.float())
    # a sample with dead agents: their rewards and terminal flags weigh nothing in the losses
    dead = torch.nonzero(~mask.all(-1)).flatten()
    assert len(dead) > 0
    loss = experiment.losses[GROUP]
    torch.manual_seed(1)
    before = loss(sample.clone())
    changed = sample.clone()
    reward = changed.get(("next", GROUP, "reward"))
    changed.set(("next", GROUP, "reward"), torch.where(mask.unsqueeze(-1), reward, reward + 100.0))
    torch.manual_seed(1)
    after = loss(changed)
    assert torch.allclose(before["loss_qvalue"], after["loss_qvalue"])
    # without the weights the same change moves it: the test can fail
    torch.manual_seed(1)
    plain = loss(sample.clone().exclude("priority_weight"))
    torch.manual_seed(1)
    plain_changed = loss(changed.exclude("priority_weight"))
    assert not torch.allclose(plain["loss_qvalue"], plain_changed["loss_qvalue"])


def test_live_agents_zeroes_a_dead_agents_advantage() -> None:
    from tensordict import TensorDict

    from mm_envs.rl.benchmarl import LiveAgents

    mask = torch.tensor([[True, False], [True, True]])
    td = TensorDict(
        {GROUP: TensorDict({"mask": mask, "advantage": torch.ones(2, 2, 1)}, batch_size=(2, 2))}, batch_size=(2,)
    )
    out = LiveAgents(GROUP)(td)
    assert torch.equal(out.get((GROUP, "advantage")).squeeze(-1), mask.float())
    assert torch.equal(out.get("priority_weight"), mask.float())
    # a prioritized sampler's weights multiply the mask
    td.set("priority_weight", torch.tensor([0.5, 2.0]))
    assert torch.equal(LiveAgents(GROUP)(td).get("priority_weight"), torch.tensor([[0.5, 0.0], [2.0, 2.0]]))
    with pytest.raises(KeyError, match="mask"):
        LiveAgents("other")(td)


def test_benchmarls_default_rendering_does_not_crash_an_experiment(tmp_path) -> None:
    """BenchMARL's defaults render an evaluation video for the CSV logger; with a torchvision
    that cannot write it, the task turns the videos off with one warning instead of failing."""
    import mm_envs.rl.benchmarl as mb

    cfg = _small_experiment_config(tmp_path)
    cfg.max_n_iters = 1
    cfg.evaluation, cfg.render, cfg.loggers = True, True, ["csv"]  # BenchMARL's defaults
    cfg.evaluation_interval = 200
    cfg.evaluation_episodes = 1
    experiment = Experiment(
        task=MMParkingTask.SCENARIO1.get_task({"time_limit": 1.0}),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )
    mb._warn_no_video.cache_clear()
    if mb._write_video is None:
        with pytest.warns(UserWarning, match="evaluation videos are off"):
            experiment.run()
    else:
        experiment.run()
        assert list(tmp_path.rglob("*.mp4")), "a video was expected with torchvision.io.write_video"
    assert experiment.n_iters_performed == 1


# ---------------------------------------------------------------------- masked MAPPO


class _KeepFirstBatch(Callback):
    """Keeps the first collected batch (the frames the losses are tested on)."""

    def __init__(self) -> None:
        super().__init__()
        self.batch = None

    def on_batch_collected(self, batch) -> None:
        if self.batch is None:
            self.batch = batch.clone()


@pytest.fixture(scope="module")
def mappo_run(tmp_path_factory):
    """One iteration of the masked MAPPO on scenario1 (960 frames, 2 envs): near the LbCS robot 1
    parks at step ~427, so the batch holds dead agents; the entropy bonus is on (BenchMARL's
    default weighs it 0) so that its term is tested too."""
    from mm_envs.rl.benchmarl import MaskedMappoConfig

    cfg = _small_experiment_config(tmp_path_factory.mktemp("mappo"))
    cfg.max_n_iters = 1
    cfg.on_policy_collected_frames_per_batch = 960
    cfg.on_policy_minibatch_size = 480
    keep = _KeepFirstBatch()
    algorithm = MaskedMappoConfig.get_from_yaml()
    algorithm.entropy_coef = 0.01
    experiment = Experiment(
        task=MMParkingTask.SCENARIO1.get_task({"action_mode": "residual", "action_scale": [0.01] * 4}),
        algorithm_config=algorithm,
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
        callbacks=[keep],
    )
    experiment.run()
    assert experiment.n_iters_performed == 1
    return experiment, keep.batch


def _losses(experiment):
    """The masked MAPPO loss of the run, and BenchMARL's own (``Mappo._get_loss``) on the same networks."""
    from benchmarl.algorithms.mappo import Mappo

    masked = experiment.losses[GROUP]
    algorithm = experiment.algorithm
    plain, _ = Mappo._get_loss(algorithm, GROUP, algorithm.get_policy_for_loss(GROUP), True)
    plain.load_state_dict(masked.state_dict())
    return masked, plain


def _sample(experiment, batch):
    """The batch as the optimizer samples it: BenchMARL's GAE, flattened, through ``LiveAgents``."""
    from mm_envs.rl.benchmarl import LiveAgents

    processed = experiment.algorithm.process_batch(GROUP, batch.clone()).reshape(-1)
    return LiveAgents(GROUP)(processed)


def _terms_and_grads(loss, sample):
    """Every ``loss_*`` term of the sample and the gradients of their sum (seeded: the entropy of
    the TanhNormal is a Monte Carlo estimate)."""
    loss.zero_grad()
    torch.manual_seed(7)
    out = loss(sample.clone())
    terms = {k: out[k] for k in out.keys() if k.startswith("loss_")}
    sum(terms.values()).backward()
    grads = [torch.zeros_like(p) if p.grad is None else p.grad.clone() for p in loss.parameters()]
    loss.zero_grad()
    return {k: v.detach() for k, v in terms.items()}, grads


def _with_dead_agents_changed(batch):
    """The batch with the dead agents' rewards, observations and old log-probabilities changed."""
    changed = batch.clone()
    dead = ~changed.get((GROUP, "mask"))
    for key, shift in [(("next", GROUP, "reward"), 100.0), ((GROUP, "observation"), 1.0), ((GROUP, "log_prob"), 3.0)]:
        value = changed.get(key)
        where = dead.reshape(*dead.shape, *([1] * (value.ndim - dead.ndim)))
        changed.set(key, torch.where(where, value + shift, value))
    return changed


def test_masked_mappo_losses_and_gradients_ignore_dead_agents(mappo_run) -> None:
    from benchmarl.algorithms.mappo import Mappo

    from mm_envs.rl.benchmarl import MaskedClipPPOLoss

    experiment, batch = mappo_run
    masked, plain = _losses(experiment)
    assert type(masked) is MaskedClipPPOLoss and type(plain) is not MaskedClipPPOLoss
    mask = batch.get((GROUP, "mask"))
    assert not mask.all() and mask.any(-1).all()  # dead agents, never a frame without a live one
    changed_batch = _with_dead_agents_changed(batch)
    sample, changed = _sample(experiment, batch), _sample(experiment, changed_batch)
    # the change reaches the dead agents' value targets, and their actor inputs
    dead = ~sample.get((GROUP, "mask"))
    target, target_changed = sample.get((GROUP, "value_target")), changed.get((GROUP, "value_target"))
    assert not torch.allclose(target[dead], target_changed[dead])
    assert torch.equal(target[~dead], target_changed[~dead])
    # which needs the finish of an agent as its termination in the GAE: with the env's flags only
    # (BenchMARL's processing) its last live steps bootstrap from its dead frames
    finished = sample.get((GROUP, "mask")) & ~sample.get(("next", GROUP, "mask"))
    assert finished.any() and sample.get(("next", GROUP, "terminated")).squeeze(-1)[finished].all()
    leaky = [Mappo.process_batch(experiment.algorithm, GROUP, b.clone()).reshape(-1) for b in (batch, changed_batch)]
    assert not torch.allclose(*(b.get((GROUP, "value_target"))[~dead] for b in leaky))
    terms, grads = _terms_and_grads(masked, sample)
    terms_changed, grads_changed = _terms_and_grads(masked, changed)
    assert set(terms) == {"loss_objective", "loss_critic", "loss_entropy"}
    for key in terms:
        torch.testing.assert_close(terms[key], terms_changed[key], msg=key)
    assert any(g.abs().sum() > 0 for g in grads)
    for g, g_changed in zip(grads, grads_changed, strict=True):
        torch.testing.assert_close(g, g_changed)
    # BenchMARL's own loss: the same change moves its critic and entropy terms and the gradients
    plain_terms, plain_grads = _terms_and_grads(plain, sample)
    plain_changed, plain_grads_changed = _terms_and_grads(plain, changed)
    for key in ("loss_critic", "loss_entropy"):
        assert not torch.allclose(plain_terms[key], plain_changed[key]), key
    assert not all(torch.allclose(a, b) for a, b in zip(plain_grads, plain_grads_changed, strict=True))


def test_masked_mappo_terms_are_means_over_live_agents(mappo_run) -> None:
    experiment, batch = mappo_run
    masked, plain = _losses(experiment)
    sample = _sample(experiment, batch)
    mask = sample.get((GROUP, "mask"))
    torch.manual_seed(7)
    terms = masked(sample.clone())
    # TorchRL's per-sample terms (reduction "none"), averaged over the live agents by indexing
    plain.reduction = "none"
    torch.manual_seed(7)
    per_sample = plain(sample.clone())
    for key in ("loss_objective", "loss_critic", "loss_entropy"):
        assert per_sample[key].shape == mask.shape, key
        torch.testing.assert_close(terms[key], per_sample[key][mask].mean(), msg=key)
    # the critic term by hand: critic_coef * (value target - V(state))^2 over the live agents
    with masked.critic_network_params.to_module(masked.critic_network):
        value = masked.critic_network(sample.clone()).get((GROUP, "state_value"))
    by_hand = (sample.get((GROUP, "value_target")) - value).pow(2).squeeze(-1)[mask].mean()
    torch.testing.assert_close(terms["loss_critic"], experiment.algorithm.critic_coef * by_hand)
    # and differs from BenchMARL's mean over every agent
    plain.reduction = "mean"
    assert not torch.allclose(terms["loss_critic"], plain(sample.clone())["loss_critic"])


def test_masked_mappo_on_live_agents_is_benchmarls_loss(mappo_run) -> None:
    experiment, batch = mappo_run
    masked, plain = _losses(experiment)
    sample = _sample(experiment, batch)
    live = sample[sample.get((GROUP, "mask")).all(-1)]
    assert 0 < live.shape[0] < sample.shape[0]
    torch.manual_seed(7)
    ours = masked(live.clone())
    torch.manual_seed(7)
    theirs = plain(live.clone())
    for key in ("loss_objective", "loss_critic", "loss_entropy"):
        torch.testing.assert_close(ours[key], theirs[key], msg=key)


def test_masked_mappo_config_is_benchmarls_mappo_config() -> None:
    from benchmarl.algorithms.mappo import Mappo

    from mm_envs.rl.benchmarl import MaskedClipPPOLoss, MaskedMappo, MaskedMappoConfig

    ours, theirs = MaskedMappoConfig.get_from_yaml(), MappoConfig.get_from_yaml()
    assert isinstance(ours, MappoConfig) and vars(ours) == vars(theirs)
    assert MaskedMappoConfig.associated_class() is MaskedMappo and issubclass(MaskedMappo, Mappo)
    with pytest.raises(ValueError, match="reduction='mean' is not taken"):
        MaskedClipPPOLoss(None, None, reduction="mean")


def test_the_masked_mappo_needs_the_mask(mappo_run) -> None:
    experiment, batch = mappo_run
    sample = _sample(experiment, batch).exclude((GROUP, "mask"))
    with pytest.raises(KeyError, match="no \\('agents', 'mask'\\) entry"):
        experiment.losses[GROUP](sample)
    with pytest.raises(KeyError, match="MaskedMappo: the batch has no"):
        experiment.algorithm.process_batch(GROUP, batch.exclude(("next", GROUP, "mask")))


def test_a_transition_where_an_agent_finishes_is_terminal_for_it() -> None:
    """MASAC's replay: the Q target of an agent's last live step must not bootstrap from its dead
    frames (no masked loss trains their Q-values), so LiveAgents marks it terminated there."""
    from tensordict import TensorDict

    from mm_envs.rl.benchmarl import LiveAgents

    # 3 transitions x 3 agents: live -> dead (finished), live -> live, dead -> dead
    mask = torch.tensor([[True, True, False]] * 3)
    next_mask = torch.tensor([[False, True, False]] * 3)
    flags = torch.zeros(3, 3, 1, dtype=torch.bool)
    td = TensorDict(
        {
            GROUP: {"mask": mask},
            "next": {GROUP: {"mask": next_mask, "terminated": flags.clone(), "done": flags.clone()}},
        },
        batch_size=[3],
    )
    out = LiveAgents(GROUP)(td)
    want = torch.tensor([[True, False, False]] * 3).unsqueeze(-1)
    assert torch.equal(out.get(("next", GROUP, "terminated")), want)
    assert torch.equal(out.get(("next", GROUP, "done")), want)
    assert torch.equal(out.get("priority_weight"), mask.float())
