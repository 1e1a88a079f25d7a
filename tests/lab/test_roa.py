"""Region-of-attraction maps: the grid of starts, and verdicts equal to the env's own endings."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import mm_envs  # noqa: E402
from baselines.roa import INFEASIBLE, OUTCOMES, roa_map, roa_starts  # noqa: E402
from mm_envs.core.parking import end_modes  # noqa: E402
from mm_envs.eval.policy import LyapunovPolicy  # noqa: E402
from mm_envs.scenario import end_effector_to_platform_center  # noqa: E402


def test_roa_starts_put_the_platform_on_the_grid() -> None:
    sc = mm_envs.load_scenario("scenario1")
    states, feasible, axes = roa_starts(sc, 1, 8, 4)
    assert states.shape == (4, 8, 8, 2, 9) and feasible.shape == (4, 8, 8)
    np.testing.assert_allclose(axes["x"], (np.arange(8) + 0.5) * 28 / 8)
    np.testing.assert_allclose(axes["headings"], [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    base = sc.initial_state()
    np.testing.assert_array_equal(states[..., 0, :], np.broadcast_to(base[0], (4, 8, 8, 9)))  # the other robot
    k, r, c = 2, 3, 5
    x = states[k, r, c, 1]
    center = end_effector_to_platform_center(tuple(x[:2]), tuple(x[2:5]), sc.robot)
    np.testing.assert_allclose(center, (axes["x"][c], axes["y"][r]), atol=1e-9)
    assert x[2] == 0.0 and tuple(x[3:5]) == tuple(base[1, 3:5]) and not x[5:].any()
    # feasible exactly where every avoidance function is positive
    for idx in np.ndindex(4, 8, 8):
        inside = all((v > 0).all() for v in mm_envs.avoidance(sc, states[idx]).values())
        assert inside == feasible[idx]
    assert feasible.any() and not feasible.all()


@pytest.mark.parametrize(("scenario", "robot"), [("random1", 0), ("scenario1", 1)])
def test_roa_verdicts_equal_the_envs_own_episode_endings(scenario: str, robot: int) -> None:
    m = roa_map(scenario, LyapunovPolicy(), robot=robot, grid=6, headings=3)
    sc = mm_envs.load_scenario(scenario)
    states, feasible, _ = roa_starts(sc, robot, 6, 3)
    assert ((m.outcome == INFEASIBLE) == ~feasible).all()
    rng = np.random.default_rng(0)
    cells = np.argwhere(feasible)
    seen = set()
    for k in rng.permutation(len(cells))[:8]:
        idx = tuple(cells[k])
        env = mm_envs.parallel_env(scenario=scenario, action_mode="residual")
        obs, infos = env.reset(options={"state": states[idx]})
        agent = env.possible_agents[robot]
        steps, park_step = 0, None
        while env.agents:
            obs, rew, term, trunc, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
            steps += 1
            if park_step is None and infos[agent]["is_success"]:
                park_step = steps
        verdict = OUTCOMES[m.outcome[idx]]
        seen.add(verdict)
        parked = np.array([[infos[a]["is_success"] for a in env.possible_agents]])
        viol = np.array([[infos[a]["violation_family"] for a in env.possible_agents]])
        mode = end_modes(sc, env.physical_state[None], parked, viol)[0][robot]
        want = {"elsewhere": "timeout"}.get(mode, mode)
        assert verdict == want, (idx, verdict, mode)
        if verdict == "parked":
            assert m.park_time[idx] == pytest.approx(park_step * env.config.dt)
        else:
            assert np.isnan(m.park_time[idx])
    assert len(seen) >= 2, seen  # the sample covers more than one outcome


def test_roa_cli_writes_maps_and_the_difference(tmp_path: Path, capsys) -> None:
    from mm_envs.cli import main

    out = tmp_path / "roa"
    args = [
        "roa",
        "random1",
        "--grid",
        "5",
        "--headings",
        "2",
        "--policy",
        "lyapunov",
        "--compare",
        "zero",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    info = json.loads((out / "roa.json").read_text())
    data = np.load(out / "roa.npz")
    assert data["outcome"].shape == (2, 5, 5) and list(data["outcomes"]) == list(OUTCOMES)
    assert info["counts"]["parked"] == int((data["outcome"] == 0).sum())
    assert info["vs"]["policy"] == "zero" and info["vs"]["counts"]["parked"] == 0  # zero acceleration never parks
    assert info["vs"]["gained"] == info["counts"]["parked"] > 0 and info["vs"]["lost"] == 0  # gains of --policy
    for png in ("roa.png", "roa_vs.png", "roa_vs_policy.png"):
        assert (out / png).stat().st_size > 1000
    # stdout is a few lines in words, not the JSON record: the shares of roa.json's counts
    printed = capsys.readouterr().out
    assert "{" not in printed and len(printed.splitlines()) <= 8, printed
    feasible = info["feasible_starts"]
    assert f"lyapunov: parks {info['counts']['parked'] / feasible:.0%} of {feasible:,} starts inside D(L)" in printed
    assert f"zero: parks 0% of {info['vs']['feasible_starts']:,} starts" in printed
    assert main(["roa", "random1", "--robot", "mm7", "--out", str(out)]) == 2
    assert main(["roa", "random1", "--grid", "0", "--out", str(out)]) == 2


def test_roa_refuses_bad_flags_and_a_used_out_before_any_work(tmp_path: Path, capsys) -> None:
    from mm_envs.cli import main

    out = tmp_path / "roa"
    for argv, needle in (
        (["--grid", "100000"], "80,000,000,000 starts; at most 1,048,576"),
        (["--grid", "3000"], "at most 1,048,576"),
        (["--headings", "nan"], "--headings"),
        (["--grid", "-2"], "--grid"),
    ):
        assert main(["roa", "random1", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, err
        assert not out.exists(), "--out is created only once the flags are good"
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["roa", "random1", "--grid", "2", "--headings", "1", "--out", str(blocker)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert main(["roa", "random1", "--grid", "2", "--headings", "1", "--no-plots", "--out", str(out)]) == 0
    (out / "roa.png").write_bytes(b"a map of the old run")
    assert main(["roa", "random1", "--grid", "2", "--headings", "1", "--no-plots", "--out", str(out)]) == 2
    assert "holds a region-of-attraction map already" in capsys.readouterr().err
    argv = ["roa", "random1", "--grid", "2", "--headings", "1", "--no-plots", "--out", str(out), "--overwrite"]
    assert main(argv) == 0
    assert not (out / "roa.png").exists(), "no file of the old run is left beside the new one"
    assert sorted(p.name for p in out.iterdir()) == ["roa.json", "roa.npz", "run_info.json"]


def test_the_robot_is_named_by_its_scenario_name_its_agent_id_or_its_index() -> None:
    from baselines.roa import _robot_index

    assert [_robot_index("scenario1", r) for r in ("mm2", "mm_1", "1")] == [1, 1, 1]
    assert _robot_index("scenario1", None) == 0
    with pytest.raises(ValueError, match=r"agents \['mm_0', 'mm_1'\]"):
        _robot_index("scenario1", "mm_2")
