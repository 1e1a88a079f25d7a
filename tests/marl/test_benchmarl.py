"""The package's BenchMARL tasks run MAPPO and IPPO through BenchMARL's Experiment."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl")
from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

import mm_envs  # noqa: E402
from mm_envs.benchmarl import DEFAULT_CONFIG, GROUP, MMParkingTask  # noqa: E402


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


@pytest.mark.parametrize("algorithm", [MappoConfig, IppoConfig], ids=["mappo", "ippo"])
def test_two_iterations_on_random2(algorithm, tmp_path) -> None:
    experiment = Experiment(
        task=MMParkingTask.RANDOM2.get_task(),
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


@pytest.mark.parametrize("task", list(MMParkingTask), ids=lambda t: t.name)
def test_every_bundled_scenario_is_a_task(task) -> None:
    t = task.get_task()
    assert t.config == {**DEFAULT_CONFIG, "scenario": task.name.lower()}
    env = t.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    n = len(mm_envs.load_scenario(task.name.lower()).robots)
    assert t.group_map(env) == {GROUP: [f"mm_{i}" for i in range(n)]}
    assert t.max_steps(env) == 1200
    td = env.rollout(3)
    assert td.get(("next", GROUP, "observation")).shape[:2] == (3, n)


def test_a_bad_task_keyword_fails_when_the_task_is_made() -> None:
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        MMParkingTask.RANDOM1.get_task({"frameskip": 2})
    with pytest.raises(ValueError, match="continuous actions only"):
        MMParkingTask.RANDOM1.get_task().get_env_fun(1, False, 0, "cpu")
