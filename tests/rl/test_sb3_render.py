"""SB3 adapters render: render_mode passes through, frames per slot, VecVideoRecorder records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("moviepy")

from stable_baselines3.common.vec_env import VecVideoRecorder  # noqa: E402

from mm_envs.rl.sb3 import make_vec_env  # noqa: E402


@pytest.mark.parametrize(
    ("env_id", "kw", "slots"),
    [("MMParkingRandom-v1", {}, 2), ("mm_parking_v1", {"scenario": "scenario1"}, 4)],
)
def test_vec_video_recorder_records_the_adapters(tmp_path: Path, env_id: str, kw: dict, slots: int) -> None:
    venv = make_vec_env(env_id, n_envs=2, seed=0, render_mode="rgb_array", time_limit=2.0, **kw)
    assert venv.render_mode == "rgb_array" and venv.num_envs == slots
    frames = venv.get_images()
    assert len(frames) == slots and all(f.ndim == 3 and f.shape[2] == 3 for f in frames)
    assert len(venv.env_method("render")) == slots
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda s: s == 0, video_length=5)
    rec.reset()
    for _ in range(7):
        rec.step(np.zeros((slots, 4), np.float32))
    rec.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_adapters_without_a_render_mode_report_none() -> None:
    venv = make_vec_env("MMParkingRandom-v1", n_envs=2, seed=0)
    assert venv.render_mode is None and venv.get_images() == [None, None]
