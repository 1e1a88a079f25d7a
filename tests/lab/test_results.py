"""mm-envs results (leaderboards of benchmark runs) and mm-envs plot-training (learning curves)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from baselines.results import leaderboard, load_runs  # noqa: E402
from mm_envs.cli import main  # noqa: E402


def _fake_benchmark(d: Path, seed: int, rate: float) -> Path:
    d.mkdir(parents=True)
    m = {"episodes": 10, "n_robots": 2, "success_rate": rate, "success_ci": [max(0, rate - 0.2), min(1, rate + 0.2)]}
    m.update(robots_parked=rate, violation_rate=0.0, control_effort=0.01)
    data = {"seed": seed, "episodes": 10, "policies": ["lyapunov", "x"], "suites": {
        "random2": {"episodes": 10, "policies": {"lyapunov": m, "x": {**m, "success_rate": rate / 2}}},
        "random1": {"episodes": 10, "policies": {"x": {"skipped": "ValueError: too short"}}},
    }}  # fmt: skip
    (d / "benchmark.json").write_text(json.dumps(data))
    return d


def test_results_merges_runs_into_one_leaderboard(tmp_path: Path) -> None:
    a = _fake_benchmark(tmp_path / "run_a", 0, 0.6)
    b = _fake_benchmark(tmp_path / "run_b", 0, 0.2)
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nintro\n\n<!-- results:begin -->\nold table\n<!-- results:end -->\n\nafter\n")
    out = tmp_path / "lb"
    assert main(["results", str(a), str(b / "benchmark.json"), "--out", str(out), "--into", str(doc)]) == 0
    md = (out / "leaderboard.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| random2 |")]
    # sorted by success; names that both runs use labelled with their run
    assert [r.split(" | ")[1] for r in rows] == ["lyapunov (run_a)", "x (run_a)", "lyapunov (run_b)", "x (run_b)"]
    assert "| random1 | x (run_a) | skipped: ValueError: too short |" in md
    assert (out / "leaderboard.png").is_file()
    text = doc.read_text()
    assert "old table" not in text and md in text and text.startswith("# Results\n\nintro") and text.endswith("after\n")
    (tmp_path / "bad").mkdir()
    assert main(["results", str(tmp_path / "bad")]) == 2
    doc.write_text("no markers")
    assert main(["results", str(a), "--out", str(out), "--into", str(doc)]) == 2


def test_results_rewrites_a_named_section_and_leaves_the_others(tmp_path: Path, capsys) -> None:
    a = _fake_benchmark(tmp_path / "run_a", 0, 0.6)
    doc = tmp_path / "results.md"
    page = (
        "<!-- results:begin -->\nmain table\n<!-- results:end -->\n"
        "<!-- results:shared:begin -->\nold shared\n<!-- results:shared:end -->\nend\n"
    )
    doc.write_text(page)
    out = tmp_path / "lb"
    assert main(["results", str(a), "--out", str(out), "--into", str(doc), "--section", "shared"]) == 0
    text = doc.read_text()
    assert "main table" in text and "old shared" not in text and "| random2 | lyapunov |" in text
    assert text.index("<!-- results:shared:begin -->") < text.index("| random2 |") < text.index("end\n")
    capsys.readouterr()
    for bad in (["--section", "no such"], ["--section", "other"]):  # a bad name; no such section
        doc.write_text(page)
        assert main(["results", str(a), "--out", str(out), "--into", str(doc), *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("--section" in err or "results:other:begin" in err), err
        assert doc.read_text() == page


def test_results_tells_runs_of_another_chunk_size_apart(tmp_path: Path) -> None:
    """The chunk size is part of a benchmark's definition: the leaderboard names it."""
    whole = _fake_benchmark(tmp_path / "whole", 0, 0.6)
    chunked = _fake_benchmark(tmp_path / "chunked", 0, 0.6)
    data = json.loads((chunked / "benchmark.json").read_text())
    (chunked / "benchmark.json").write_text(json.dumps({**data, "chunk": 25}))
    md, _ = leaderboard(load_runs([whole, chunked]))
    assert "| lyapunov (whole) | 60% [40%, 80%] | 60% | 0% | 0.010 | whole (0, 10) |" in md
    assert "| lyapunov (chunked) | 60% [40%, 80%] | 60% | 0% | 0.010 | chunked (0, 10, chunk 25) |" in md


def test_plot_training_draws_several_runs(tmp_path: Path) -> None:
    for seed in (0, 1):
        d = tmp_path / f"cfg_s{seed}"
        d.mkdir()
        evs = [{"timesteps": t, "success_rate": 0.1 * k, "robots_parked": 0.2 * k} for k, t in enumerate((1000, 2000))]
        (d / "evaluations.json").write_text(json.dumps({"evaluations": evs}))
    out = tmp_path / "curves.png"
    assert main(["plot-training", str(tmp_path / "cfg_s0"), str(tmp_path / "cfg_s1"), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert main(["plot-training", str(tmp_path), "--out", str(out)]) == 2  # no evaluations.json there


def test_plot_training_refuses_an_out_without_an_image_suffix(tmp_path: Path, capsys) -> None:
    """The format is the suffix's: without one, one line naming the flag (it was matplotlib's
    complaint about the temporary file's name)."""
    assert main(["plot-training", str(tmp_path), "--out", str(tmp_path / "curves")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "argument --out" in err[-1] and "is no image file name" in err[-1]
    assert not (tmp_path / "curves").exists()


def test_runs_of_one_directory_name_are_told_apart(tmp_path: Path) -> None:
    # exp1/bench and exp2/bench: both runs' rows, each labelled by the part of its path that differs
    a = _fake_benchmark(tmp_path / "exp1" / "bench", 0, 0.6)
    b = _fake_benchmark(tmp_path / "exp2" / "bench", 0, 0.2)
    md, table = leaderboard(load_runs([a, b]))
    assert set(table["random2"]) == {
        "lyapunov (exp1/bench)",
        "x (exp1/bench)",
        "lyapunov (exp2/bench)",
        "x (exp2/bench)",
    }
    assert "| random2 | lyapunov (exp2/bench) | 20% [0%, 40%] |" in md
    with pytest.raises(ValueError, match="given twice"):
        load_runs([a, a / "benchmark.json"])


def test_runs_not_measured_on_the_same_starts_are_flagged(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _fake_benchmark(tmp_path / "a", 0, 0.6)
    b = _fake_benchmark(tmp_path / "b", 0, 0.2)
    same, _ = leaderboard(load_runs([a, b]))
    assert "Not comparable" not in same
    data = json.loads((b / "benchmark.json").read_text())
    data["suites"]["random2"]["episodes"] = 20
    (b / "benchmark.json").write_text(json.dumps(data))
    assert main(["results", str(a), str(b), "--out", str(tmp_path / "lb"), "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert "**Not comparable:** the rows of random2 come from runs of different" in captured.out
    assert "random1" not in captured.err and "warning: the rows of random2" in captured.err
    assert "| random2 | lyapunov (a) | 60% [40%, 80%] | 60% | 0% | 0.010 | a (0, 10) |" in captured.out
    assert "b (0, 20)" in captured.out  # the episode counts are shown


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ("{not json", "not a benchmark result"),
        ({"suites": []}, "no mapping 'suites'"),
        ({"suites": {"random2": {"policies": {"x": {"success_rate": 0.5}}}}}, "suites.random2.policies.x: missing"),
    ],
)
def test_a_malformed_result_names_the_file_and_key(tmp_path: Path, capsys: pytest.CaptureFixture[str], data, needle):
    f = tmp_path / "r" / "benchmark.json"
    f.parent.mkdir()
    f.write_text(data if isinstance(data, str) else json.dumps(data))
    assert main(["results", str(f.parent), "--out", str(tmp_path / "lb")]) == 2
    err = capsys.readouterr().err
    assert needle in err and str(f) in err and "Traceback" not in err


def test_multi_line_skip_reasons_stay_in_one_table_cell(tmp_path: Path) -> None:
    a = _fake_benchmark(tmp_path / "a", 0, 0.6)
    data = json.loads((a / "benchmark.json").read_text())
    data["suites"]["random1"]["policies"]["x"]["skipped"] = "ValueError: line one\nline | two"
    (a / "benchmark.json").write_text(json.dumps(data))
    md, _ = leaderboard(load_runs([a]))
    assert "| random1 | x | skipped: ValueError: line one line / two | | | | a (0, 10) |" in md


def test_malformed_evaluations_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "run_s0"
    d.mkdir()
    (d / "evaluations.json").write_text(json.dumps({"evaluations": [{"timesteps": 1}]}))
    assert main(["plot-training", str(d), "--out", str(tmp_path / "c.png")]) == 2
    err = capsys.readouterr().err
    assert "'evaluations' must be a list of records with 'timesteps' and 'success_rate'" in err and str(d) in err


def test_training_curves_come_from_each_backends_logs(tmp_path: Path) -> None:
    """plot-training's last panel: SB3's TensorBoard rollout/success_rate, or BenchMARL's
    robots-parked CSV with frames turned into agent steps."""
    from torch.utils.tensorboard import SummaryWriter

    from baselines.results import training_curve

    sb3 = tmp_path / "sb3_s0"
    w = SummaryWriter(str(sb3 / "tb" / "sac_1"))
    for step, v in ((100, 0.1), (200, 0.4)):
        w.add_scalar("rollout/success_rate", v, step)
    w.close()
    steps, vals = training_curve(sb3)
    np.testing.assert_array_equal(steps, [100, 200])
    np.testing.assert_allclose(vals, [0.1, 0.4], atol=1e-6)
    bm = tmp_path / "masac_s0"
    scalars = bm / "benchmarl" / "exp" / "exp" / "scalars"
    scalars.mkdir(parents=True)
    (scalars / "mm_parking_robots_parked.csv").write_text("0,0.25\n2,0.5\n")
    (scalars / "counters_total_frames.csv").write_text("0,4000\n1,8000\n2,12000\n")
    (bm / "train_info.json").write_text(json.dumps({"total_frames": 12000, "total_timesteps": 24000}))
    steps, vals = training_curve(bm)
    np.testing.assert_array_equal(steps, [8000, 24000])  # 2 agents per frame
    np.testing.assert_array_equal(vals, [0.25, 0.5])
    assert training_curve(tmp_path) is None
