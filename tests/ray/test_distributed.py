"""``mm-envs benchmark --ray`` and ``mm-envs roa --ray``: the same files as the serial runs,
on a local Ray instance and on a simulated two-node cluster; the misuse of their flags."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("tqdm")

from baselines.benchmark import chunk_episodes, run_benchmark  # noqa: E402
from baselines.distributed import ray_session, run_tasks  # noqa: E402
from mm_envs.cli import main  # noqa: E402
from mm_envs.eval.policy import RandomPolicy, ZeroPolicy  # noqa: E402
from mm_envs.eval.rollout import concat_episodes  # noqa: E402
from mm_envs.eval.suites import chunk_starts, suite_starts  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SUITES = ("scenario1", "random1", "random2")
# small and quick, but the random policy's draws depend on the chunks (asserted below),
# so a wrong cut or merge shows
KW: dict[str, Any] = dict(episodes=6, chunk=4, seed=0, suites=SUITES, progress=False, plots=False, time_limit=4.0)
FIELDS = ("state", "is_success", "violation", "park_step", "min_clearance", "effort")


@pytest.fixture
def local_ray() -> Iterator[Any]:
    """A local Ray instance of 2 CPUs for the test, shut down after it."""
    try:
        with ray_session(num_cpus=2) as r:
            yield r
    finally:
        ray.shutdown()


@pytest.fixture
def two_nodes() -> Iterator[Any]:
    """Two Ray nodes of one CPU each on this machine, the driver not connected."""
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        yield cluster
    finally:
        ray.shutdown()
        cluster.shutdown()


def _central() -> ZeroPolicy:
    """A policy object that cannot run these suites: a centralised one of 1 robot, whose
    one-robot batches fail too (actions (B, 4) for (B, 1, D) observations), with the chunk's B
    in the reason."""
    pol = ZeroPolicy(name="central1")
    pol.joint = 1
    return pol


def test_benchmark_on_ray_is_the_serial_benchmark(tmp_path: Path, local_ray: Any) -> None:
    pols: list[Any] = ["lyapunov", "random", "zero", RandomPolicy(seed=5, name="random5"), _central()]
    serial, _ = run_benchmark(pols, out=tmp_path / "serial", **KW)
    on_ray, _ = run_benchmark(pols, out=tmp_path / "ray", ray=True, **KW)
    text = (tmp_path / "serial" / "benchmark.json").read_text()
    assert (tmp_path / "ray" / "benchmark.json").read_text() == text
    assert (tmp_path / "ray" / "benchmark.md").read_text() == (tmp_path / "serial" / "benchmark.md").read_text()
    data = json.loads(text)
    assert data["chunk"] == 4 and "wall_time_s" not in data
    assert serial == on_ray
    # the reason of the first failing chunk (B = 4), the same on both paths
    reason = data["suites"]["random1"]["policies"]["central1"]["skipped"]
    assert reason.startswith("ValueError: ") and "(4,4)" in reason and "(2,4)" not in reason, reason
    assert "centralised policy of 1 robots" in data["suites"]["random2"]["policies"]["central1"]["skipped"]

    info = json.loads((tmp_path / "ray" / "run_info.json").read_text())
    assert info["execution"] == "ray" and info["chunk"] == 4 and info["address"] is None
    assert info["tasks"] == 5 * (1 + 2 + 2) and info["cluster_cpus"] == 2 and len(info["nodes"]) == 1
    assert info["wall_time_s"] >= info["ray_start_s"] >= 0
    sinfo = json.loads((tmp_path / "serial" / "run_info.json").read_text())
    assert sinfo["execution"] == "serial" and sinfo["tasks"] == info["tasks"] and sinfo["nodes"] is None

    # the equality is not vacuous: the policies differ, and the chunks change the result,
    # so a Ray path that ran a suite whole, or cut it otherwise, would not match
    r2 = data["suites"]["random2"]["policies"]
    assert r2["random"] != r2["zero"] != r2["lyapunov"] and r2["random"] != r2["random5"]
    whole, _ = run_benchmark(pols[:3], out=None, **{**KW, "chunk": None})
    assert whole["chunk"] is None
    for suite in ("random1", "random2"):
        assert whole["suites"][suite]["policies"]["random"] != serial["suites"][suite]["policies"]["random"]
    # a deterministic per-row policy's results are the chunks' whatever the cut: an ended
    # episode is not stepped on while the rest of its batch runs
    assert whole["suites"]["random2"]["policies"]["zero"] == serial["suites"]["random2"]["policies"]["zero"]
    assert whole["suites"]["scenario1"] == data["suites"]["scenario1"] | {
        "policies": {k: v for k, v in data["suites"]["scenario1"]["policies"].items() if k in pols[:3]}
    }


def test_ray_tasks_come_back_in_order(local_ray: Any) -> None:
    """The per-episode arrays of the chunks run as Ray tasks, merged, are the serial run's
    arrays in the same order (the scores are means, blind to order; the arrays are not)."""
    starts = suite_starts("random2", 10, 0)
    chunks = chunk_starts(starts, 3)
    assert [c.shape[0] for c in chunks] == [3, 3, 3, 1]
    env = {"time_limit": 4.0}
    for spec in ("random", "zero"):
        calls = [(spec, 0, "random2", c, int(k == 0), env) for k, c in enumerate(chunks)]
        got, info = run_tasks(chunk_episodes, calls)
        assert info["tasks"] == 4
        serial = [chunk_episodes(RandomPolicy(0) if spec == "random" else ZeroPolicy(), *a[1:]) for a in calls]
        merged, want = concat_episodes(got), concat_episodes(serial)
        for f in FIELDS:
            assert np.array_equal(getattr(merged, f), getattr(want, f)), (spec, f)
        assert len(merged.paths) == 1 and np.array_equal(merged.paths[0], want.paths[0])
        wrong = concat_episodes(got[::-1])
        assert not np.array_equal(wrong.state, want.state)


def test_benchmark_cli_on_two_nodes_is_the_serial_benchmark(tmp_path: Path, two_nodes: Any) -> None:
    args = ["benchmark", "lyapunov", "random", "zero", "--episodes", "6", "--chunk", "3", "--suites", "random1"]
    args += ["random2", "--time-limit", "4", "--no-plots", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "serial")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--ray", "--address", two_nodes.address]) == 0
    assert (tmp_path / "ray" / "benchmark.json").read_text() == (tmp_path / "serial" / "benchmark.json").read_text()
    info = json.loads((tmp_path / "ray" / "run_info.json").read_text())
    assert info["address"] == two_nodes.address and info["cluster_cpus"] == 2 and info["tasks"] == 12
    assert len(info["nodes"]) == 2, info  # both nodes ran tasks
    assert not ray.is_initialized()  # the session the command joined is left


def test_roa_on_ray_is_the_serial_map(tmp_path: Path, local_ray: Any) -> None:
    args = ["roa", "random1", "--grid", "4", "--headings", "2", "--batch", "8", "--policy", "random"]
    args += ["--compare", "lyapunov", "--no-plots"]
    assert main([*args, "--out", str(tmp_path / "serial")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    assert (tmp_path / "ray" / "roa.json").read_text() == (tmp_path / "serial" / "roa.json").read_text()
    a, b = np.load(tmp_path / "serial" / "roa.npz"), np.load(tmp_path / "ray" / "roa.npz")
    assert sorted(a.files) == sorted(b.files)
    for key in a.files:
        assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key
    # not vacuous: the maps hold several outcomes, spread over several batches
    feasible = a["outcome"] >= 0
    assert len(set(a["vs_outcome"][feasible].tolist())) > 1 and np.isfinite(a["vs_park_time"]).any()
    batches = -(-int(feasible.sum()) // 8)
    assert batches >= 2
    info = json.loads((tmp_path / "ray" / "run_info.json").read_text())
    assert info["execution"] == "ray" and info["batch"] == 8 and info["tasks"] == 2 * batches
    assert set(info["policies"]) == {"random", "lyapunov"} and info["policies"]["random"]["tasks"] == batches
    assert "wall_time_s" not in json.loads((tmp_path / "ray" / "roa.json").read_text())


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["benchmark", "lyapunov", "--address", "auto"], "--address"),
        (["benchmark", "lyapunov", "--chunk", "0"], "--chunk"),
        (["benchmark", "lyapunov", "--chunk", "-3", "--ray"], "--chunk"),
        (["roa", "random1", "--address", "127.0.0.1:6379"], "--address"),
    ],
)
def test_misused_flags_exit_2_with_one_line(
    argv: list[str], flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*argv, "--no-progress" if argv[0] == "benchmark" else "--no-plots", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert flag in err and err.count("\n") == 0, err
    assert not ray.is_initialized() and not (tmp_path / "benchmark.json").exists()


def test_without_ray_installed(tmp_path: Path) -> None:
    """With ``ray`` unimportable the serial benchmark runs, and ``--ray`` fails with the extra's name."""
    block = "import sys; sys.modules['ray'] = None; from mm_envs.cli import main; sys.exit(main(sys.argv[1:]))"
    args = ["benchmark", "zero", "--episodes", "1", "--suites", "random1", "--time-limit", "1", "--no-plots"]
    args += ["--no-progress", "--out", str(tmp_path)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    ok = subprocess.run([sys.executable, "-c", block, *args], capture_output=True, text=True, cwd=ROOT, env=env)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert json.loads((tmp_path / "run_info.json").read_text())["execution"] == "serial"
    bad = subprocess.run([sys.executable, "-c", block, *args, "--ray"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "ray" in bad.stderr and "Traceback" not in bad.stderr, bad.stderr[-2000:]


def test_an_address_where_nothing_listens_fails_at_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.perf_counter()
    argv = ["benchmark", "lyapunov", "--ray", "--address", "127.0.0.1:1", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert time.perf_counter() - t0 < 15.0
    assert "nothing accepts connections at 127.0.0.1:1" in err and err.count("\n") == 0, err
    assert not ray.is_initialized()
