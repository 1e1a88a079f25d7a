"""mm-envs render: the animation's clock, its frame rate, formats, and errors before any work."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imageio")

from mm_envs.cli import main  # noqa: E402
from mm_envs.eval import LyapunovPolicy, render_rollout  # noqa: E402


class _Coarse(LyapunovPolicy):
    """The LbCS at a control interval twice the default (dt 0.1 s)."""

    env_kwargs = {"dt": 0.1}  # noqa: RUF012


def test_compared_panels_are_lined_up_by_time_not_by_frame(tmp_path: Path) -> None:
    out = tmp_path / "cmp.gif"
    res = render_rollout("scenario1", out, policy="lyapunov", compare=[_Coarse(name="coarse")], duration=2.0, every=2)
    # 2 s at dt 0.05 every 2 frames: 20 video frames + the start, for both panels, although the
    # coarse panel recorded only 10 + 1 (frames of 0.2 s), each shown for two video frames
    assert res["frames"] == 21 and [p["steps"] for p in res["panels"]] == [40, 20]
    import imageio.v2 as iio

    frames = iio.mimread(out)
    assert len(frames) == 21
    half = frames[0].shape[1] // 2
    change = [np.abs(frames[k + 1][:, half:].astype(int) - frames[k][:, half:]).sum() for k in range(20)]
    # video frame k is at k x 0.1 s: each coarse frame (0.2 s apart) stands for two video frames
    # (what changes between those is the GIF's per-frame palette only, a hundredth of a move)
    held, moved = np.array(change[0::2]), np.array(change[1::2])
    assert held.max() < 0.05 * moved.min(), change


@pytest.mark.parametrize("fps", ["1e-9", "1e9", "nan"])
def test_a_frame_rate_out_of_range_is_refused_at_once(tmp_path: Path, capsys, fps: str) -> None:
    assert main(["render", "scenario1", "--fps", fps, "--time-limit", "1", "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "--fps" in err or "fps" in err.split("error:")[1], err
    assert "Traceback" not in err and not (tmp_path / "x.gif").exists()


def test_webm_is_written_readable(tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v2 as iio

    out = tmp_path / "run.webm"
    res = render_rollout("scenario1", out, duration=0.5, every=1)
    assert len(iio.mimread(out)) == res["frames"] == 11


def test_an_unusable_out_fails_before_the_rollout(tmp_path: Path, capsys) -> None:
    (tmp_path / "dir.gif").mkdir()
    assert main(["render", "scenario1", "--out", str(tmp_path / "dir.gif")]) == 2
    assert "a directory, not a file name" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["render", "scenario1", "--out", str(blocker / "x.gif")]) == 2
    assert "cannot write there" in capsys.readouterr().err


def _broken(obs):
    raise ZeroDivisionError("the policy's own bug")


def test_a_policy_that_raises_is_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    spec = f"{Path(__file__).stem}:_broken"
    assert main(["render", "scenario1", "--policy", spec, "--time-limit", "1", "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "policy '_broken' failed: ZeroDivisionError: the policy's own bug" in err and "Traceback" not in err
    assert (
        main(["roa", "random1", "--policy", spec, "--grid", "2", "--headings", "1", "--out", str(tmp_path / "r")]) == 2
    )
    err = capsys.readouterr().err
    assert "policy '_broken' failed: ZeroDivisionError" in err and "Traceback" not in err
    assert json.dumps(err)  # one message


def test_the_last_frame_and_the_summary_name_each_robots_end(tmp_path: Path) -> None:
    import imageio.v2 as iio

    from mm_envs.core.parking import Tolerances, end_modes
    from mm_envs.envs import parallel_env
    from mm_envs.viz import plotting

    out = tmp_path / "end.gif"
    res = render_rollout("random2", out, policy="lyapunov", duration=3.0, every=20, seed=3)
    # the same episode stepped here: the LbCS is residual mode with zero actions
    env = parallel_env(scenario="random2", action_mode="residual", time_limit=3.0)
    env.reset(seed=3)
    while env.agents:
        env.step({a: np.zeros(4, dtype=np.float32) for a in env.agents})
    t = env.task
    modes = end_modes(t.scenario, t.state[:1], t.is_success[:1], t.violation[:1], Tolerances())[0]
    assert res["end_modes"] == dict(zip(env.possible_agents, modes, strict=True))
    assert res["robot_names"] == {"mm_0": "mm1", "mm_1": "mm2"}  # agent mm_<i> is the scenario's robot i
    last = iio.mimread(out)[-1][..., :3].astype(int)
    labels = [f"{r.name}: {m}" for r, m in zip(t.scenario.robots, modes, strict=True)]
    labelled = plotting.render_frame(t.scenario, t.state[0], time=3.0, labels=labels).astype(int)
    plain = plotting.render_frame(t.scenario, t.state[0], time=3.0).astype(int)
    # the GIF's palette changes colours slightly; the labelled frame is still much the nearer
    assert np.abs(last - labelled).sum() < 0.5 * np.abs(last - plain).sum()


def test_progress_lines_report_each_rollout_and_the_encoding(tmp_path: Path) -> None:
    lines: list[str] = []
    res = render_rollout("scenario1", tmp_path / "p.gif", duration=1.0, every=5, progress=lines.append)
    # at least the end of the rollout, with its simulated time and frames, then the encoding
    assert lines[-2] == f"render lyapunov: 1.0 / 1 s simulated, {res['frames']} frames", lines
    assert lines[-1] == f"encoding {res['frames']} frames into {tmp_path / 'p.gif'}"
