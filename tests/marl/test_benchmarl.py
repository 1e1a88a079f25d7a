"""The package's BenchMARL tasks run MAPPO and IPPO through BenchMARL's Experiment."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl")
import torch  # noqa: E402
from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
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
    n = len(mm_envs.load_scenario(task.name.lower()).robots)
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
