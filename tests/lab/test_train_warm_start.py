"""--warm-start: the shared multi-robot policy starts as a single-robot checkpoint, its first
layers zero-padded over the neighbour inputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402

from baselines.train import RunSpec  # noqa: E402
from baselines.train.common import parse_policy_kwargs  # noqa: E402
from baselines.train.sb3 import _warm_start_source, resolve_hyperparams, shipped_checkpoint, warm_start  # noqa: E402
from mm_envs.rl.sb3 import make_vec_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINTS = ROOT / "baselines" / "checkpoints"
SINGLE = CHECKPOINTS / "sac_residual_wrapped_random1.zip"  # the single-robot recipe, 83% on random1


def _shared_run_kwargs() -> tuple[dict, dict]:
    # the shared preset without its staged approach: the contract of the shipped single-robot policies
    hp = resolve_hyperparams("sac", "mm_parking_v1", residual=True)
    return hp, {**hp["env_kwargs"], "action_mode": "residual", "approach_waypoint": None, "approach_route": False}


def _spec(checkpoint: Path, algo: str = "sac") -> RunSpec:
    return RunSpec(algo=algo, env="mm_parking_v1", warm_start=str(checkpoint))


def test_warm_started_policy_acts_and_values_as_the_single_robot_one() -> None:
    hp, kw = _shared_run_kwargs()
    source = _warm_start_source(_spec(SINGLE), "mm_parking_v1", kw)
    venv = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **kw)
    model = SAC(
        "MlpPolicy", venv, policy_kwargs=parse_policy_kwargs(hp["policy_kwargs"], torch.nn), seed=3, device="cpu"
    )
    own, full = source.observation_space.shape[0], venv.observation_space.shape[0]
    assert full == own + 3 * 14  # K = 3 neighbour blocks after the own features
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (256, full)).astype(np.float32)  # random neighbour inputs
    acts = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    before, _ = model.predict(obs, deterministic=True)
    warm_start(model, source)
    got, _ = model.predict(obs, deterministic=True)
    want, _ = source.predict(obs[:, :own], deterministic=True)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert not np.allclose(before, want, atol=1e-3)  # a fresh network would not pass
    o, a = torch.as_tensor(obs), torch.as_tensor(acts)
    with torch.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(o)
        mean1, log_std1, _ = source.actor.get_action_dist_params(o[:, :own])
        torch.testing.assert_close(mean, mean1, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(log_std, log_std1, atol=1e-5, rtol=1e-5)
        for critic, critic1 in ((model.critic, source.critic), (model.critic_target, source.critic_target)):
            for q, q1 in zip(critic(o, a), critic1(o[:, :own], a), strict=True):
                torch.testing.assert_close(q, q1, atol=1e-4, rtol=1e-5)
    assert torch.equal(model.log_ent_coef, source.log_ent_coef)


@pytest.mark.parametrize(
    ("checkpoint", "algo", "needle"),
    [
        (
            "sac_residual_random1.zip",
            "sac",
            "action_scale: \\[1.5, 3.0, 0.6, 0.6\\] there, \\[1.0, 30.0, 0.6, 0.6\\] here",
        ),
        ("sac_pure_random1.zip", "sac", "action_mode: 'acceleration' there, 'residual' here"),
        ("sac_shared_mix.zip", "sac", "its observation has 69 entries, this run's own features 27"),
        ("sac_residual_wrapped_random1.zip", "ppo", "a SAC checkpoint; this run trains PPO"),
    ],
    ids=["action-scale", "action-mode", "own-features", "algorithm"],
)
def test_warm_start_refuses_another_contract(checkpoint: str, algo: str, needle: str) -> None:
    _, kw = _shared_run_kwargs()
    with pytest.raises(ValueError, match=needle):
        _warm_start_source(_spec(CHECKPOINTS / checkpoint, algo), "mm_parking_v1", kw)


def test_a_yaml_warm_start_names_a_shipped_checkpoint_or_a_path() -> None:
    # the shared preset stages the LbCS, which no shipped policy was trained with: no warm start
    assert resolve_hyperparams("sac", "mm_parking_v1", residual=True)["warm_start"] is None
    assert shipped_checkpoint(SINGLE.stem) == str(SINGLE)
    assert shipped_checkpoint("runs/x/best_model.zip") == "runs/x/best_model.zip"  # a path stays one
    assert shipped_checkpoint("no_such_policy") == "no_such_policy"  # and fails as a missing file


def test_warm_start_is_a_run_spec_field() -> None:
    spec = _spec(SINGLE)
    argv = spec.to_argv()
    assert argv[argv.index("--warm-start") + 1] == str(SINGLE)
    assert RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert "--warm-start" not in RunSpec().to_argv()
    with pytest.raises(ValueError, match="not both"):
        RunSpec(warm_start=str(SINGLE), resume="model.zip")
    assert "--warm-start" in RunSpec(backend="benchmarl", warm_start=str(SINGLE)).unused_flags()


@pytest.mark.slow
def test_train_cli_warm_starts_and_refuses(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    base = [sys.executable, "-m", "mm_envs", "train", "--algo", "sac", "--env", "mm_parking_v1", "--no-progress"]
    run = [*base, "--total-timesteps", "64", "--n-envs", "1", "--checkpoint-every", "0", "--eval-every", "0"]
    # the shipped single-robot policy's contract: the preset without its staged approach (last: it takes every word)
    hp = ["--hyperparams", "residual_env_kwargs.approach_waypoint=null", "residual_env_kwargs.approach_route=false"]
    out = tmp_path / "warm"
    res = subprocess.run([*run, "--warm-start", str(SINGLE), "--out", str(out), *hp], capture_output=True, text=True,
                         timeout=600, cwd=ROOT, env=env)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads((out / "run_spec.json").read_text())["warm_start"] == str(SINGLE)
    info = json.loads((out / "train_info.json").read_text())
    assert f"--warm-start {SINGLE}" in info["command"]
    # 64 steps, before SAC's learning starts: the saved policy is the warm start itself
    model, source = SAC.load(out / "model.zip", device="cpu"), SAC.load(SINGLE, device="cpu")
    obs = np.random.default_rng(1).uniform(-1, 1, (64, model.observation_space.shape[0])).astype(np.float32)
    np.testing.assert_allclose(
        model.predict(obs, deterministic=True)[0], source.predict(obs[:, :27], deterministic=True)[0], atol=1e-6
    )
    # the YAML's warm_start: a shipped policy's name, resolved to its file; null (the preset's) is none
    for k, (extra, want) in enumerate(
        ((["warm_start=sac_residual_wrapped_random1"], str(SINGLE)), (["warm_start=null"], None))
    ):
        o = tmp_path / f"yaml{k}"
        res = subprocess.run([*run, "--out", str(o), *hp, *extra], capture_output=True, text=True, timeout=600, cwd=ROOT,
                             env=env)  # fmt: skip
        assert res.returncode == 0, res.stderr[-3000:]
        assert json.loads((o / "run_spec.json").read_text())["warm_start"] == want
    bad = CHECKPOINTS / "sac_residual_random1.zip"
    res = subprocess.run([*run, "--warm-start", str(bad), "--out", str(tmp_path / "bad"), *hp], capture_output=True,
                         text=True, timeout=600, cwd=ROOT, env=env)  # fmt: skip
    assert res.returncode == 2 and "action_scale" in res.stderr and res.stderr.count("\n") == 1, res.stderr


def test_ppo_warm_start_pads_the_policy_and_value_networks() -> None:
    from stable_baselines3 import PPO

    _, kw = _shared_run_kwargs()
    own_kw = {k: v for k, v in kw.items() if k not in ("scenario", "neighbour_slots")}  # no neighbour blocks
    single = make_vec_env("MMParkingRandom-v1", n_envs=1, seed=0, **own_kw)
    shared = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **kw)
    policy_kwargs = {"net_arch": [32, 32]}
    source = PPO("MlpPolicy", single, n_steps=8, batch_size=8, policy_kwargs=policy_kwargs, seed=1, device="cpu")
    model = PPO("MlpPolicy", shared, n_steps=8, batch_size=8, policy_kwargs=policy_kwargs, seed=2, device="cpu")
    own = source.observation_space.shape[0]
    assert model.observation_space.shape[0] == own + 3 * 14
    warm_start(model, source)
    obs = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (128, own + 42)).astype(np.float32))
    with torch.no_grad():
        torch.testing.assert_close(model.policy.predict_values(obs), source.policy.predict_values(obs[:, :own]))
        d, d1 = (
            model.policy.get_distribution(obs).distribution,
            source.policy.get_distribution(obs[:, :own]).distribution,
        )
        torch.testing.assert_close(d.mean, d1.mean)
        torch.testing.assert_close(d.stddev, d1.stddev)
    bigger = PPO("MlpPolicy", shared, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [64, 64]}, device="cpu")
    with pytest.raises(ValueError, match="the networks must have the same sizes"):
        warm_start(bigger, source)


def test_a_yaml_warm_start_that_does_not_fit_says_how_to_switch_it_off(tmp_path: Path) -> None:
    from baselines.train import EvalSpec, train

    spec = RunSpec(
        algo="sac", env="mm_parking_v1", total_steps=64, n_envs=1, out=str(tmp_path / "run"), checkpoint_every=0,
        progress=False, verbose=0, eval=EvalSpec(every=0),
        # a YAML warm start (the shipped single-robot policy, whose contract has no staged approach)
        hyperparams={"policy_kwargs": "dict(net_arch=[8])", "warm_start": "sac_residual_wrapped_random1",
                     "residual_env_kwargs": {"approach_waypoint": None, "approach_route": False}},
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"the YAML's warm_start; none: --hyperparams warm_start=null\).*same sizes"):
        train(spec)
