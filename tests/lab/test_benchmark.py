"""The benchmark with checkpoints (SB3, the rl extra): loading, action modes, centralised
policies, configurations of seeds, side-by-side renders, and the policy contract."""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import imageio.v2 as imageio  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

from baselines.benchmark import run_benchmark  # noqa: E402
from baselines.policies import SB3Policy  # noqa: E402
from baselines.report import markdown_table  # noqa: E402
from mm_envs.cli import main  # noqa: E402
from mm_envs.envs.config import DEFAULT_ACTION_SCALE, EnvConfig  # noqa: E402
from mm_envs.eval import make_policy, run_episodes  # noqa: E402
from mm_envs.eval.metrics import evaluate  # noqa: E402
from mm_envs.eval.suites import suite_starts  # noqa: E402
from mm_envs.rl.sb3 import make_vec_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# the shipped residual policy (README "Shipped policy")
CHECKPOINT = ROOT / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


def test_shipped_checkpoint_loads_and_runs() -> None:
    """The shipped residual policy loads, runs on single and multi-robot suites and
    carries the command that trained it."""
    assert CHECKPOINT.is_file()
    meta = json.loads(CHECKPOINT.with_suffix(".json").read_text())
    assert "train" in meta["command"] and meta["residual"] is True
    pol = SB3Policy(CHECKPOINT)
    assert pol.action_mode == "residual" and pol.obs_dim == 27
    # the env options that change what its action means come from its training metadata
    trained = {
        "action_scale": tuple(meta["env_kwargs"]["action_scale"]),
        "action_deadband": meta["env_kwargs"]["action_deadband"],
        "speed_guard": meta["env_kwargs"]["speed_guard"],
        "wrap_heading": "always",
    }
    assert {k: pol.env_kwargs[k] for k in trained} == trained
    # the others are spelled out too, as the env's defaults were when it was trained
    defaults = EnvConfig(action_mode="residual")
    assert all(pol.env_kwargs[k] == getattr(defaults, k) for k in pol.env_kwargs if k not in trained)
    assert pol.env_kwargs["speed_guard"] > 0.0
    m, _ = evaluate(pol, "random1", suite_starts("random1", 4, 0), time_limit=5.0)
    assert m["episodes"] == 4
    m, _ = evaluate(pol, "random4", suite_starts("random4", 1, 0), time_limit=2.0)
    assert m["n_robots"] == 4


@pytest.mark.parametrize(
    ("name", "algo", "residual"),
    [
        ("ppo_residual_random1", "ppo", True),
        ("sac_residual_random1", "sac", True),
        ("sac_residual_long_random1", "sac", True),
        ("sac_residual_guided_random1", "sac", True),
        ("ppo_pure_random1", "ppo", False),
        ("sac_pure_random1", "sac", False),
        ("sac_residual_layouts1", "sac", True),  # trained on new layouts (the layouts1 family)
    ],
)
def test_benchmark_checkpoints_load_in_their_action_mode(name: str, algo: str, residual: bool) -> None:
    """The other checkpoints of the README's table: the sibling .json says how they were
    trained, and a pure (non-residual) policy is evaluated in acceleration mode."""
    path = CHECKPOINT.parent / f"{name}.zip"
    assert path.is_file() and path.stat().st_size < 2_000_000
    meta = json.loads(path.with_suffix(".json").read_text())
    assert ("baselines.train" in meta["command"] or "mm-envs train" in meta["command"]) and meta["algo"] == algo
    assert meta["residual"] is residual
    pol = SB3Policy(path)
    assert pol.action_mode == ("residual" if residual else "acceleration") and pol.obs_dim == 27

    trained_scale = meta["env_kwargs"].get("action_scale", DEFAULT_ACTION_SCALE)
    assert tuple(pol.env_kwargs["action_scale"]) == tuple(trained_scale)
    assert (tuple(trained_scale) != DEFAULT_ACTION_SCALE) == residual
    m, _ = evaluate(pol, "random1", suite_starts("random1", 2, 0), time_limit=3.0)
    assert m["episodes"] == 2


def test_benchmark_takes_a_centralised_checkpoint_and_skips_suites_it_cannot_run(tmp_path: Path) -> None:
    """An SB3 checkpoint of MMParking-v1 (one network for both robots of scenario1) runs on
    the two-robot suites; on the one-robot suite it is skipped, with the reason, and the run
    goes on (table, JSON and plots)."""

    model = PPO("MlpPolicy", make_vec_env("MMParking-v1", n_envs=2, action_mode="residual"), n_steps=8, batch_size=16)
    with torch.no_grad():  # a zero residual: the LbCS, through the centralised network
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    model.mm_envs_meta = {"algo": "ppo", "env_id": "MMParking-v1", "residual": True, "env_kwargs": {}}
    model.save(str(tmp_path / "central.zip"))
    res, _ = run_benchmark(
        ["lyapunov", f"central={tmp_path / 'central.zip'}"],
        episodes=2,
        out=tmp_path / "bench",
        suites=["scenario1", "random1"],
        progress=False,
    )
    s1 = res["suites"]["scenario1"]["policies"]
    assert s1["central"] == s1["lyapunov"] and s1["central"]["success_rate"] == 1.0
    skipped = res["suites"]["random1"]["policies"]["central"]["skipped"]
    assert "centralised policy of 2 robots" in skipped
    assert res["suites"]["random1"]["policies"]["lyapunov"]["episodes"] == 2
    saved = json.loads((tmp_path / "bench" / "benchmark.json").read_text())
    assert saved["suites"]["random1"]["policies"]["central"] == {"skipped": skipped}
    assert f"| random1 | central | skipped: {skipped} |" in markdown_table(res)
    assert (tmp_path / "bench" / "success_rates.png").is_file()
    assert (tmp_path / "bench" / "trajectories_random1.png").is_file()


def test_render_a_checkpoint_side_by_side_with_the_lbcs(tmp_path: Path) -> None:
    """mm-envs render --policy CHECKPOINT --compare lyapunov: one animation, panels side by
    side under their labels, from the same start; each panel's episode is the policy's own."""

    ckpt = ROOT / "baselines/checkpoints/sac_residual_wrapped_random1.zip"
    out = tmp_path / "cmp.gif"
    args = ["render", "random2", "--policy", str(ckpt), "--compare", "lyapunov", "--seed", "4"]
    assert main([*args, "--time-limit", "2", "--every", "5", "--out", str(out)]) == 0
    frames = imageio.mimread(out)
    alone = tmp_path / "alone.gif"
    assert main(["render", "random2", "--seed", "4", "--time-limit", "2", "--every", "5", "--out", str(alone)]) == 0
    single = imageio.mimread(alone)
    assert len(frames) == len(single) and frames[0].shape[1] == 2 * single[0].shape[1]
    assert frames[0].shape[0] > single[0].shape[0]  # the label strip
    # the right panel is the LbCS alone, frame for frame, below its label
    h = single[0].shape[0]
    w = single[0].shape[1]

    def diff(a: np.ndarray, b: np.ndarray) -> float:  # GIF palettes differ a little between files
        return float(np.abs(a[..., :3].astype(int) - b[..., :3].astype(int)).mean())

    assert diff(frames[-1][-h:, w:], single[-1]) < 0.5
    assert diff(frames[-1][-h:, :w], single[-1]) > 4 * diff(frames[-1][-h:, w:], single[-1])  # it drives elsewhere


def test_benchmark_aggregates_a_configuration_of_seeds(tmp_path: Path) -> None:
    """NAME=P1,P2 and NAME=GLOB: each checkpoint benchmarked as NAME[k], the configuration's
    per-run success, mean, range and IQM in the JSON and the Markdown."""

    src = ROOT / "baselines/checkpoints"
    for k, stem in enumerate(["sac_residual_wrapped_random1", "sac_residual_guided_random1"]):
        d = tmp_path / f"seed{k}"
        d.mkdir()
        shutil.copy(src / f"{stem}.zip", d / "best_model.zip")
        shutil.copy(src / f"{stem}.json", d / "best_model.json")
    res, _ = run_benchmark(
        [
            "lyapunov",
            f"sac={tmp_path}/seed*/best_model.zip",
            f"pair={tmp_path}/seed1/best_model.zip,{src}/ppo_residual_random1.zip",
        ],
        episodes=6,
        out=None,
        suites=["random1"],
        progress=False,
    )
    assert res["configurations"] == {"sac": ["sac[0]", "sac[1]"], "pair": ["pair[0]", "pair[1]"]}
    pols = res["suites"]["random1"]["policies"]
    assert set(pols) == {"lyapunov", "sac[0]", "sac[1]", "pair[0]", "pair[1]"}
    assert pols["sac[1]"] == pols["pair[0]"]  # the same checkpoint
    agg = res["aggregates"]["sac"]["suites"]["random1"]
    runs = [pols["sac[0]"]["success_rate"], pols["sac[1]"]["success_rate"]]
    assert agg["success_per_run"] == runs and agg["mean"] == pytest.approx(np.mean(runs))
    assert (agg["min"], agg["max"]) == (min(runs), max(runs))
    assert agg["iqm_ci"][0] <= agg["iqm"] <= agg["iqm_ci"][1]
    prof = res["aggregates"]["sac"]["performance_profile"]
    assert prof["tau"][0] == 0.0 and prof["tau"][-1] == 1.0
    assert prof["fraction"][0] == np.mean([r > 0 for r in runs]) and prof["fraction"][-1] == 0.0
    poi = res["aggregates"]["sac"]["probability_of_improvement"]["pair"]
    assert 0.0 <= poi <= 1.0
    assert "| sac | random1 | 2 |" in markdown_table(res)
    with pytest.raises(ValueError, match="matches no file"):
        run_benchmark([f"x={tmp_path}/nothing*/m.zip"], episodes=1, out=None, suites=["random1"], progress=False)


def test_shipped_shared_policy_runs_on_every_robot_count() -> None:
    """sac_shared_mix.zip: one network (27 own + 3 x 14 neighbour entries) for 1, 2 and 4
    robots, with the settings and the command of its run (seed 2, kept by validation)."""
    path = CHECKPOINT.parent / "sac_shared_mix.zip"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith(
        "python -m baselines.train --algo sac --env mm_parking_v0 --residual --seed 2"
    )  # as trained (v0)
    assert meta["env_kwargs"]["scenario"] == ["random1", "random2", "random4"] and meta["slots"] == 28
    assert meta["validation"]["best"]["timesteps"] == 4000024 and meta["stopped_by"] == "time limit 3600 s"
    pol = SB3Policy(path)
    assert pol.obs_dim == 27 + 3 * 14 and pol.env_kwargs["neighbour_slots"] == 3
    assert pol.env_kwargs["wrap_heading"] == "always" and pol.action_mode == "residual"
    for suite, n in (("random1", 1), ("random2", 2), ("random4", 4)):
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=2.0)
        assert m["n_robots"] == n and m["episodes"] == 2


def test_shipped_dagger_policy_runs_on_every_robot_count_and_names_its_teachers() -> None:
    """dagger_mix.zip: the student of --algo dagger (seed 1, kept by validation), the shared
    observation of sac_shared_mix, its teachers recorded (inside the zip and beside it)."""
    path = CHECKPOINT.parent / "dagger_mix.zip"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"] == "mm-envs train --algo dagger --seed 1 --out runs/dagger_s1" and meta["algo"] == "dagger"
    assert meta["teachers"]["random4"] == ["sac_residual_layouts1@random4[mm3]"] * 4
    assert meta["teacher_turns_deg"]["random4"] == [180.0, -90.0, 0.0, 90.0]  # each bay onto mm3's
    sel = meta["selected"]["validation_best_per_seed"]
    assert max(sel, key=sel.get) == "1"
    pol = SB3Policy(path)
    assert pol.obs_dim == 27 + 3 * 14 and pol.env_kwargs["neighbour_slots"] == 3 and pol.action_mode == "residual"
    shared = SB3Policy(CHECKPOINT.parent / "sac_shared_mix.zip").env_kwargs  # written before the newer options
    assert {k: pol.env_kwargs[k] for k in shared} == shared
    with zipfile.ZipFile(path) as z:
        assert json.loads(z.read("data"))["mm_envs_meta"]["distilled_from"]["teachers"] == meta["teachers"]
    for suite, n in (("random1", 1), ("random2", 2), ("random4", 4)):
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=2.0)
        assert m["n_robots"] == n and m["episodes"] == 2


def _shipped_shared_policy(path: Path) -> SB3Policy:
    """A shipped shared-SAC checkpoint, after checking its record: the preset's default
    command, and the seed kept by validation among seeds 0, 1, 2."""
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith("mm-envs train --algo sac --env mm_parking_v1 --residual --seed ")
    sel = meta["selected"]["validation_best_per_seed"]
    assert sorted(sel) == ["0", "1", "2"] and str(meta["seed"]) == max(sel, key=sel.get)
    return SB3Policy(path)


def test_shipped_staged_policy_carries_the_staged_lbcs_and_runs_on_every_robot_count() -> None:
    """sac_shared_staged.zip: the shared SAC preset's default command (kept by validation
    among three seeds) on the staged LbCS; the option travels with it, so the benchmark runs
    it on the staged env, and a call asking for another approach is refused."""
    path = CHECKPOINT.parent / "sac_shared_staged.zip"
    pol = _shipped_shared_policy(path)
    assert tuple(pol.env_kwargs["approach_waypoint"]) == (6.0, 4.5, 3.0) and pol.env_kwargs["wrap_heading"] == "always"
    assert pol.obs_dim == 27 + 3 * 14 and pol.action_mode == "residual"
    with pytest.raises(ValueError, match="approach_waypoint: the checkpoint was trained with"):
        SB3Policy(path, env_kwargs={"approach_waypoint": 3.0})
    for suite, n in (("random1", 1), ("random2", 2), ("random4", 4)):
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=2.0)
        assert m["n_robots"] == n and m["episodes"] == 2


def test_shipped_routed_policy_carries_the_routed_lbcs_and_runs_on_every_robot_count() -> None:
    """sac_shared_routed.zip: the preset's default command with approach_route (kept by
    validation among three seeds); the route travels with it. The staged checkpoint, written
    before the option existed, trained without it: a call asking for it is refused."""
    path = CHECKPOINT.parent / "sac_shared_routed.zip"
    pol = _shipped_shared_policy(path)
    assert pol.env_kwargs["approach_route"] is True and tuple(pol.env_kwargs["approach_waypoint"]) == (6.0, 4.5, 3.0)
    with pytest.raises(
        ValueError, match="approach_route: the checkpoint was trained with True, the call asks for False"
    ):
        SB3Policy(path, env_kwargs={"approach_route": False})
    staged = CHECKPOINT.parent / "sac_shared_staged.zip"
    with pytest.raises(
        ValueError, match="approach_route: the checkpoint was trained with False, the call asks for True"
    ):
        SB3Policy(staged, env_kwargs={"approach_route": True})
    for suite, n in (("random1", 1), ("random2", 2), ("random4", 4)):
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=2.0)
        assert m["n_robots"] == n and m["episodes"] == 2


# ---------------------------------------------------------------- checkpoint metadata and the contract


def test_a_checkpoint_refuses_an_option_it_was_not_trained_with() -> None:
    with pytest.raises(ValueError, match=r"\.zip: dt: the checkpoint was trained with 0\.05, the call asks for 0\.1$"):
        SB3Policy(CHECKPOINT, env_kwargs={"dt": 0.1})
    with pytest.raises(ValueError, match="action_mode: the checkpoint was trained with 'residual'"):
        SB3Policy(CHECKPOINT, action_mode="acceleration")
    with pytest.raises(ValueError, match="'time_limit' is not a policy option"):
        SB3Policy(CHECKPOINT, env_kwargs={"time_limit": 5.0})
    # an option its metadata does not name had its default: asking for another is refused
    with pytest.raises(
        ValueError, match="approach_waypoint: the checkpoint was trained with None, the call asks for 3.0"
    ):
        SB3Policy(CHECKPOINT, env_kwargs={"approach_waypoint": 3.0})
    agreed = SB3Policy(
        CHECKPOINT, action_mode="residual", env_kwargs={"dt": 0.05, "action_scale": [1.0, 30.0, 0.6, 0.6]}
    )
    assert agreed.env_kwargs == SB3Policy(CHECKPOINT).env_kwargs


def test_the_benchmark_refuses_an_env_option_that_contradicts_a_checkpoint() -> None:
    with pytest.raises(ValueError, match="dt: the policy's actions are meant for 0.05, the call asks for 0.1"):
        run_benchmark([str(CHECKPOINT)], episodes=1, out=None, suites=["random1"], progress=False, dt=0.1)


def _sidecar(tmp_path: Path, env_kwargs: dict[str, object], residual: object = True) -> Path:
    """A copy of the shipped checkpoint without its embedded metadata, with a sidecar JSON."""
    from stable_baselines3 import SAC

    model = SAC.load(str(CHECKPOINT), device="cpu")
    del model.mm_envs_meta
    path = tmp_path / "ckpt.zip"
    model.save(str(path))
    path.with_suffix(".json").write_text(json.dumps({"algo": "sac", "residual": residual, "env_kwargs": env_kwargs}))
    return path


def test_one_reader_of_checkpoint_metadata_names_the_file_and_the_key(tmp_path: Path) -> None:
    from baselines.policies import read_checkpoint_meta

    path = _sidecar(tmp_path, {"action_scale": [1, 2, 3, 4], "substeps": 3, "time_limit": 40.0})
    meta = read_checkpoint_meta(path)
    assert meta.source == str(path.with_suffix(".json")) and meta.action_mode == "residual"
    assert meta.options == {"action_scale": (1, 2, 3, 4), "substeps": 3}  # time_limit is the task's
    assert SB3Policy(path).env_kwargs == meta.options
    bad = _sidecar(tmp_path, {"action_deadband": 1.5})
    with pytest.raises(
        ValueError, match=r"ckpt\.json: env_kwargs: action_deadband must be a number in \[0, 1\), got 1\.5"
    ):
        SB3Policy(bad)
    unknown = _sidecar(tmp_path, {"action_sclae": [1, 2, 3, 4]})
    with pytest.raises(ValueError, match=r"ckpt\.json: env_kwargs: unknown option 'action_sclae'"):
        read_checkpoint_meta(unknown)
    clash = _sidecar(tmp_path, {"action_mode": "acceleration"}, residual=True)
    with pytest.raises(
        ValueError, match=r"ckpt\.json: env_kwargs: action_mode 'acceleration' contradicts residual=True"
    ):
        read_checkpoint_meta(clash)


def test_the_reader_serves_rllib_directories(tmp_path: Path) -> None:
    from baselines.policies import RLLIB_META, read_checkpoint_meta

    module = tmp_path / "run" / "best_policy"
    module.mkdir(parents=True)
    (module / "module_state.pkl").write_bytes(b"")
    (module / "class_and_ctor_args.pkl").write_bytes(b"")
    (module / RLLIB_META).write_text(
        json.dumps({"algo": "ppo", "residual": False, "env_kwargs": {"neighbour_slots": 3}})
    )
    meta = read_checkpoint_meta(module)
    assert (meta.algo, meta.action_mode, meta.options) == ("ppo", "acceleration", {"neighbour_slots": 3})


def test_a_torchrl_policy_refuses_an_option_it_was_not_trained_with() -> None:
    pytest.importorskip("torchrl")
    from baselines.policies import TorchRLPolicy

    path = ROOT / "baselines" / "checkpoints" / "masac_random2.pt"
    pol = TorchRLPolicy(path)
    assert pol.env_kwargs["action_deadband"] == 0.1
    with pytest.raises(ValueError, match=r"masac_random2\.pt: action_deadband: the checkpoint was trained with 0\.1"):
        TorchRLPolicy(path, env_kwargs={"action_deadband": 0.0})


def test_a_torchrl_file_without_its_agent_count_is_named(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from baselines.policies import TORCHRL_FORMAT, TorchRLPolicy

    bad = tmp_path / "bad.pt"
    torch.save({"format": TORCHRL_FORMAT, "policy": None, "meta": {}}, bad)
    with pytest.raises(ValueError, match=r"bad\.pt: a TorchRL policy file needs 'policy' and a positive integer "):
        TorchRLPolicy(bad)


def test_a_trajectory_panel_is_titled_with_its_own_episode(monkeypatch, tmp_path: Path) -> None:
    """The panel shows episode 0 of a suite: its title gives that episode's outcome, not the
    suite's success rate (which the success figure shows)."""
    import baselines.benchmark as bm

    titles: dict[str, dict[str, str]] = {}
    monkeypatch.setattr(
        bm, "trajectory_grid", lambda suite, paths, labels, path, **kw: titles.setdefault(suite, labels)
    )
    res, _ = run_benchmark(["lyapunov", "zero"], episodes=3, out=tmp_path / "b", suites=["random2"], progress=False)
    ep = run_episodes(make_policy("lyapunov"), "random2", suite_starts("random2", 3, 0), 1)
    parked = int(ep.is_success[0].sum())
    assert titles["random2"]["lyapunov"] == f"{parked}/2 parked"
    # the zero policy in acceleration mode: episode 0 ends with no robot parked
    assert titles["random2"]["zero"].startswith("0/2 parked")
    assert res["suites"]["random2"]["policies"]["lyapunov"]["episodes"] == 3


def test_quick_runs_ten_episodes_and_refuses_an_episode_count_beside_it(tmp_path: Path, capsys) -> None:
    out = tmp_path / "quick"
    argv = ["benchmark", "lyapunov", "--quick", "--suites", "random1", "--no-plots", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 0
    saved = json.loads((out / "benchmark.json").read_text())
    assert saved["episodes"] == 10 and saved["suites"]["random1"]["policies"]["lyapunov"]["episodes"] == 10
    capsys.readouterr()
    assert main([*argv, "--episodes", "5", "--out", str(tmp_path / "both")]) == 2
    err = capsys.readouterr().err
    assert "give --quick or --episodes, not both" in err and "Traceback" not in err
    assert not (tmp_path / "both").exists()
