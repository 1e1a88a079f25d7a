"""mm-envs train --backend rllib: one shared module, checkpoints that restore and benchmark."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
import ray  # noqa: E402
import torch  # noqa: E402
from ray.rllib.algorithms.algorithm import Algorithm  # noqa: E402

import mm_envs  # noqa: E402
from baselines.benchmark import run_benchmark  # noqa: E402
from baselines.policies import RLlibPolicy, make_policy  # noqa: E402
from baselines.train import EvalSpec, RunSpec, train  # noqa: E402
from baselines.train.rllib import MODULE_ID  # noqa: E402
from mm_envs.cli import main  # noqa: E402

# a tiny PPO: iterations of 200 env steps, so that one takes a few seconds on 2 cores
SMALL = {
    "training": {"train_batch_size_per_learner": 200, "minibatch_size": 100, "num_epochs": 1},
    "model": {"fcnet_hiddens": [16, 16]},
}


@pytest.fixture(autouse=True)
def _no_ray_left():
    yield
    ray.shutdown()  # whatever a failing test left running


def _train(out: Path, **kw) -> Path:
    args = dict(
        algo="ppo",
        scenario="random2",
        out=str(out),
        num_env_runners=1,
        n_envs=1,
        total_steps=1,
        eval=EvalSpec(every=1, episodes=2),
        time_limit_s=0,
        num_cpus=2,
        hyperparams=SMALL,
        verbose=0,
    )
    args.update(kw)
    return train(RunSpec(backend="rllib", **args))


def test_one_ppo_iteration_on_random2_then_restore_and_benchmark(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    path = _train(out)
    # a progress line per iteration on stderr (at most every 10 s; the last one always)
    assert "iteration 1: 200 / 1 env steps (100%), " in capsys.readouterr().err
    assert not ray.is_initialized()  # the local instance it started is shut down
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "done" and info["backend"] == "rllib" and info["stopped_by"] == "total timesteps"
    assert info["env_steps"] == 200 and info["total_timesteps"] == 400  # 2 robots per env step
    assert info["env_kwargs"]["neighbour_slots"] == 3 and info["residual"] is True
    assert "--backend rllib" in info["command"] and "training.train_batch_size_per_learner=200" in info["command"]
    evals = json.loads((out / "evaluations.json").read_text())
    assert [e["env_steps"] for e in evals["evaluations"]] == [200]
    assert (out / "best_policy").is_dir() and (out / "checkpoints" / "step_200").is_dir()
    assert path == out / "policy"

    # the saved module acts as RLlib's own restored algorithm does (mean of its Gaussian)
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 69)).astype(np.float32)
    pol = RLlibPolicy(path)
    assert pol.obs_dim == 69 and pol.action_mode == "residual" and pol.env_kwargs["neighbour_slots"] == 3
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    algo = Algorithm.from_checkpoint(str(out / "checkpoint"))
    with torch.no_grad():
        logits = algo.get_module(MODULE_ID).forward_inference({"obs": torch.from_numpy(obs)})["action_dist_inputs"]
    algo.stop()
    ray.shutdown()
    np.testing.assert_allclose(pol(obs), np.clip(logits[:, :4].numpy(), -1, 1), rtol=1e-6, atol=1e-6)
    # the algorithm checkpoint is a policy too, the same module
    np.testing.assert_array_equal(make_policy(str(out / "checkpoint"))(obs), pol(obs))

    # a module trained on random2 (3 neighbour slots) acts on 1 to 4 robots: D = 27 + 14 * 3
    for scenario in ("random1", "random4"):
        env = mm_envs.parallel_env(scenario=scenario, action_mode=pol.action_mode, **pol.env_kwargs)
        o, _ = env.reset(seed=0)
        assert pol(np.stack([o[a] for a in env.agents])).shape == (len(env.agents), 4)

    # mm-envs render takes it too
    gif = tmp_path / "ppo.gif"
    assert (
        main(["render", "random2", "--policy", str(out / "best_policy"), "--time-limit", "1", "--out", str(gif)]) == 0
    )
    assert gif.stat().st_size > 0

    # --resume continues the counters and the validation record
    _train(out, resume=str(out / "checkpoint"), total_steps=400)
    info = json.loads((out / "train_info.json").read_text())
    assert info["env_steps"] == 400 and info["resumed_from"] == str(out / "checkpoint")
    # in the checkpoint's own env: every option its actions or observations depend on
    trained = json.loads((out / "checkpoint" / "mm_envs_meta.json").read_text())["env_kwargs"]
    for key, value in trained.items():
        assert info["env_config"][key] in (value, tuple(value) if isinstance(value, list) else value), key
    evals = json.loads((out / "evaluations.json").read_text())
    assert [e["env_steps"] for e in evals["evaluations"]] == [200, 400]

    # the benchmark takes the checkpoints, in the env they were trained in (3 neighbour slots)
    res = run_benchmark(
        [f"ppo={out / 'best_policy'}", "lyapunov"],
        episodes=2,
        suites=["scenario1", "random2"],
        out=None,
        plots=False,
        progress=False,
    ).results
    for suite in ("scenario1", "random2"):
        m = res["suites"][suite]["policies"]["ppo"]
        assert "skipped" not in m and m["episodes"] == (1 if suite == "scenario1" else 2)


@pytest.mark.parametrize("algo", ["appo", "sac"])
def test_appo_and_sac_train_and_save_a_policy(tmp_path: Path, algo: str) -> None:
    training = {"appo": {"train_batch_size_per_learner": 200}, "sac": {"num_steps_sampled_before_learning_starts": 50}}
    path = _train(
        tmp_path / algo,
        algo=algo,
        scenario="random1",
        eval=EvalSpec(every=0, episodes=2),
        hyperparams={"training": training[algo], "model": {"fcnet_hiddens": [16, 16]}},
    )
    info = json.loads((tmp_path / algo / "train_info.json").read_text())
    assert info["status"] == "done" and info["env_steps"] >= 1
    act = RLlibPolicy(path)(np.zeros((3, 69), np.float32))
    assert act.shape == (3, 4) and np.isfinite(act).all() and (np.abs(act) <= 1).all()


def test_time_limit_stops_before_an_iteration_past_it(tmp_path: Path) -> None:
    out = tmp_path / "timed"
    _train(out, total_steps=10**9, eval=EvalSpec(every=0, episodes=2), time_limit_s=30)
    info = json.loads((out / "train_info.json").read_text())
    assert info["stopped_by"] == "time limit 30 s"
    # stopped before an iteration (about 1 s) that would pass the limit; the final
    # checkpoint and Ray's shutdown come after it
    assert info["total_wall_time_s"] < 30 + 8
    assert info["env_steps"] >= 200


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--backend", "rllib", "--algo", "masac"], "--algo masac needs --backend benchmarl"),
        (["--backend", "rllib", "--safety-filter"], "--safety-filter: not taken by --backend rllib"),
        (["--backend", "rllib", "--env", "MMParking-v1"], "--env MMParking-v1"),
        (["--num-env-runners", "2"], "--num-env-runners: taken by --backend rllib only"),
        (["--backend", "benchmarl", "--address", "auto"], "--address: taken by --backend rllib only"),
        (["--backend", "rllib", "--resume", "nowhere"], "is not an RLlib algorithm checkpoint directory"),
        (["--backend", "rllib", "--num-env-runners", "-1"], "num_env_runners (--num-env-runners) must be"),
        (["--backend", "rllib", "--hyperparams", "lr"], "--hyperparams: 'lr' is not KEY=VALUE"),
        (["--backend", "rllib", "--hyperparams", "bogus=1"], "unknown key(s) ['bogus']"),
        (["--backend", "rllib", "--scenario", "nowhere"], "nowhere"),
    ],
)
def test_misuse_exits_2_with_one_line(argv: list[str], message: str, tmp_path: Path, capsys) -> None:
    assert main(["train", *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not ray.is_initialized()


def test_a_quick_run_validates_and_leaves_a_policy_the_benchmark_takes(tmp_path: Path) -> None:
    """On a layout family (random2, the default scenario, trains in the tests above)."""
    out = tmp_path / "quick"
    argv = ["train", "--backend", "rllib", "--quick", "--scenario", "layouts2", "--num-cpus", "2", "--out", str(out)]
    assert main(argv) == 0
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "done" and info["env_steps"] >= 400
    evals = json.loads((out / "evaluations.json").read_text())
    assert evals["episodes"] == 5 and len(evals["evaluations"]) >= 1
    assert evals["scenario"] == "layouts2"
    res = run_benchmark([f"q={out / 'best_policy'}"], episodes=2, out=None, suites=["layouts2"], progress=False).results
    assert "skipped" not in res["suites"]["layouts2"]["policies"]["q"]
