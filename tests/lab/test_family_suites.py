"""The layout families as benchmark suites: held-out layouts and starts for suite seed 0,
training layouts for validation; render and roa take a family with ``--layout-seed``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import mm_envs
from mm_envs import cli
from mm_envs.eval import (
    LyapunovPolicy,
    ZeroPolicy,
    evaluate,
    run_episodes,
    suite_layouts,
    suite_options,
    suite_scenario,
    suite_starts,
)


@pytest.mark.parametrize("family", ["layouts1", "layouts2", "layouts4"])
def test_suite_seed_0_draws_held_out_layouts_and_validation_training_ones(family: str) -> None:
    held = suite_layouts(family, 40, 0)
    val = suite_layouts(family, 40, 1)
    assert {mm_envs.LayoutFamily.split(int(s)) for s in held} == {"test"}
    assert {mm_envs.LayoutFamily.split(int(s)) for s in val} == {"train"}
    assert suite_options(family, 0) == {"layout_split": "heldout"} and suite_options(family, 1) == {
        "layout_split": "train"
    }
    assert suite_options("random2", 0) == {} and suite_layouts("random2", 3, 0) is None
    np.testing.assert_array_equal(held, suite_layouts(family, 40, 0))  # the same every time
    fam = mm_envs.load_family(family)
    starts = suite_starts(family, 5, 0)
    assert starts.shape == (5, fam.robots, 9)
    for e in range(5):  # each start is one of its layout's (inside D(L) of that layout)
        mm_envs.with_start(fam.scenario(int(held[e])), starts[e])
    np.testing.assert_array_equal(starts, suite_starts(family, 5, 0))
    assert not np.array_equal(starts, suite_starts(family, 5, 1))


def test_a_family_suite_scores_each_episode_on_its_own_layout() -> None:
    """The position error is the mean distance of each final end effector to the target of its
    own episode's layout (not of one layout for all)."""
    fam = mm_envs.load_family("layouts1")
    seeds = suite_layouts("layouts1", 3, 0)
    starts = suite_starts("layouts1", 3, 0)
    kw = {"time_limit": 0.2, "layout_split": "heldout"}
    ep = run_episodes(ZeroPolicy(), "layouts1", starts, layout_seeds=seeds, **kw)
    assert [sc.name for sc in ep.scenarios] == [f"layouts1-{s}" for s in seeds]
    targets = np.array([fam.scenario(int(s)).robots[0].target.end_effector for s in seeds])
    want = np.hypot(*(ep.state[:, 0, :2] - targets).T).mean()
    wrong = np.hypot(*(ep.state[:, 0, :2] - targets[0]).T).mean()
    metrics, _ = evaluate(ZeroPolicy(), "layouts1", starts, layout_seeds=seeds, chunk=2, **kw)
    assert metrics["episodes"] == 3 and abs(want - wrong) > 1.0
    assert metrics["position_error"] == pytest.approx(want, abs=1e-9)
    assert suite_scenario("layouts1", layout_seed=int(seeds[1])) == fam.scenario(int(seeds[1]))


def test_run_episodes_needs_the_layouts_of_a_family_and_checks_their_split() -> None:
    starts = suite_starts("layouts1", 2, 0)
    with pytest.raises(ValueError, match="layout family's 2 episodes need their 2 layout seeds"):
        run_episodes(LyapunovPolicy(), "layouts1", starts, time_limit=0.1)
    # held-out layouts in an env of the training split are refused, naming the layout
    with pytest.raises(ValueError, match="is a heldout layout, and this env has layout_split='train'"):
        run_episodes(LyapunovPolicy(), "layouts1", starts, layout_seeds=suite_layouts("layouts1", 2, 0), time_limit=0.1)
    with pytest.raises(ValueError, match="layout_seeds: 'random1' is a scenario"):
        run_episodes(LyapunovPolicy(), "random1", suite_starts("random1", 2, 0), layout_seeds=np.zeros(2, int))


def test_the_benchmark_runs_family_suites_on_held_out_layouts(tmp_path: Path) -> None:
    from baselines.benchmark import run_benchmark

    run = run_benchmark(
        ["zero"], episodes=3, seed=0, out=tmp_path / "b", suites=["layouts2"], progress=False, time_limit=0.5, chunk=2
    )
    suite = run.results["suites"]["layouts2"]
    assert suite["layout_split"] == "heldout" and suite["episodes"] == 3
    assert suite["layout_seeds"] == suite_layouts("layouts2", 3, 0).tolist()
    assert (tmp_path / "b" / "trajectories_layouts2.png").is_file()


def test_render_and_roa_take_a_family_with_a_layout_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fam = mm_envs.load_family("layouts1")
    out = tmp_path / "roa"
    argv = ["roa", "layouts1", "--layout-seed", "3", "--grid", "2", "--headings", "1", "--out", str(out)]
    assert cli.main([*argv, "--no-plots"]) == 0
    assert json.loads((out / "roa.json").read_text())["layout_seed"] == 3
    mapped = mm_envs.load_scenario(out / "layout.toml")
    assert mm_envs.scenario_to_toml(mapped) == mm_envs.scenario_to_toml(fam.scenario(3))
    capsys.readouterr()
    for bad, says in (
        (["roa", "layouts1", "--out", str(tmp_path / "x")], "is a layout family: choose the layout"),
        (["roa", "random1", "--layout-seed", "2", "--out", str(tmp_path / "y")], "'random1' is not a layout family"),
        (["render", "random1", "--layout-seed", "2", "--out", str(tmp_path / "r.gif")], "not a layout family"),
        (["render", "layouts1", "--layout-seed", "-1", "--out", str(tmp_path / "r.gif")], "non-negative integer"),
    ):
        try:
            code = cli.main(bad)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err.strip()
        assert says in err and len(err.splitlines()) == 1, err
