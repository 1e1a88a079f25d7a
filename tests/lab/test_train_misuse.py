"""Misuse of the rl layer's entry points: checkpoints and the training command."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from baselines.policies import SB3Policy  # noqa: E402
from mm_envs import cli  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


def test_a_checkpoint_carries_its_env_options_inside_the_zip(tmp_path: Path) -> None:
    lone = tmp_path / "copied.zip"  # copied without its sidecar JSON
    shutil.copy(SHIPPED, lone)
    with_json = SB3Policy(SHIPPED)
    alone = SB3Policy(lone)
    assert alone.action_mode == with_json.action_mode == "residual"
    assert alone.env_kwargs == with_json.env_kwargs
    assert alone.env_kwargs["speed_guard"] == 0.2 and alone.env_kwargs["wrap_heading"] == "always"


def test_a_checkpoint_without_any_metadata_is_refused(tmp_path: Path) -> None:
    from stable_baselines3 import SAC

    model = SAC.load(str(SHIPPED), device="cpu")
    del model.mm_envs_meta
    bare = tmp_path / "bare.zip"
    model.save(str(bare))
    with pytest.raises(ValueError, match="carries no training metadata"):
        SB3Policy(bare)
    pol = SB3Policy(bare, action_mode="residual", env_kwargs={"speed_guard": 0.2})
    assert pol.env_kwargs == {"speed_guard": 0.2}


def _train_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code = cli.main(["train", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (("--total-timesteps", "-5"), "total_steps (--total-timesteps) must be an integer >= 1, got -5"),
        (("--n-envs", "0"), "n_envs (--n-envs) must be an integer >= 1, got 0"),
        (("--torch-threads", "0"), "torch_threads (--torch-threads) must be an integer >= 1, got 0"),
        (("--resume", "/nonexistent.zip"), "no such checkpoint file '/nonexistent.zip'"),
    ],
)
def test_train_refuses_bad_flags(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: tuple[str, ...], needle: str
) -> None:
    assert needle in _train_error(capsys, "--out", str(tmp_path / "run"), *argv)


def test_train_resume_of_another_algorithm_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    ppo = ROOT / "baselines" / "checkpoints" / "ppo_residual_random1.zip"
    err = _train_error(
        capsys, "--algo", "sac", "--env", "MMParkingRandom-v1", "--resume", str(ppo), "--out", str(tmp_path / "r")
    )
    assert "is not a SAC checkpoint" in err


def test_train_refuses_a_shaping_gamma_other_than_the_learners(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    err = _train_error(
        capsys,
        "--algo",
        "sac",
        "--env",
        "MMParkingRandom-v1",
        "--out",
        str(tmp_path / "r"),
        "--hyperparams",
        "gamma=0.95",
        "env_kwargs.reward_weights.shaping=1.0",
        "env_kwargs.reward_weights.shaping_gamma=0.99",
    )
    assert "reward_weights.shaping_gamma=0.99 differs from the learner's gamma=0.95" in err
    assert not (tmp_path / "r" / "train_info.json").exists()  # refused at the start, before any record


def test_the_shaping_gamma_is_the_learners_unless_set() -> None:
    from baselines.train.common import resolve_shaping_gamma

    kw = {"time_limit": 5.0, "reward_weights": {"progress": 0.5, "shaping": 1.0}}
    out = resolve_shaping_gamma(kw, 0.97, "test")
    assert out["reward_weights"] == {"progress": 0.5, "shaping": 1.0, "shaping_gamma": 0.97}
    assert kw["reward_weights"] == {"progress": 0.5, "shaping": 1.0}  # the given dict is not changed
    same = {"reward_weights": {"shaping": 1.0, "shaping_gamma": 0.97}}
    assert resolve_shaping_gamma(same, 0.97, "test") == same
    off = {"reward_weights": {"progress": 0.5}}
    assert resolve_shaping_gamma(off, 0.97, "test") is off  # no shaping: nothing set
    with pytest.raises(ValueError, match=r"differs from the learner's gamma=0.9 \(sac.yml gamma\)"):
        resolve_shaping_gamma(same, 0.9, "sac.yml gamma")
