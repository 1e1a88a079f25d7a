"""``--algo dagger``: per-bay specialists distilled into one shared policy (baselines/train/distill.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.benchmark import run_benchmark  # noqa: E402
from baselines.policies import SB3Policy, read_checkpoint_meta  # noqa: E402
from baselines.train import RunSpec, train  # noqa: E402
from baselines.train.distill import slot_teachers, specialist_spec  # noqa: E402
from baselines.train.spec import EvalSpec  # noqa: E402
from mm_envs.cli import main  # noqa: E402
from mm_envs.rl.sb3 import make_vec_env  # noqa: E402

SHIPPED = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints"
LAYOUTS1 = str(SHIPPED / "sac_residual_layouts1.zip")


def test_slot_teachers_follow_the_mix_adapters_slots() -> None:
    """Slot k of the mix is robot (k - offset) % n of its scenario's part: its teacher is that robot's."""
    table = {"random1": ["a"], "random2": ["a", "b"], "random4": ["c", "d", "e", "f"]}
    scenarios = ["random2", "random1", "random4"]
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, scenario=scenarios, neighbour_slots=3)
    got = slot_teachers(table, scenarios, 2)
    assert len(got) == venv.num_envs == 2 * (2 + 1 + 4)
    for k in range(venv.num_envs):
        part, local = venv._part(k)
        robot = local % part.n
        assert got[k] == table[part.benv.scenario.name][robot], k
    venv.close()


def test_a_specialist_is_the_single_robot_residual_sac_of_its_suite(tmp_path: Path) -> None:
    parent = RunSpec(algo="dagger", env="mm_parking_v1", seed=3, eval=EvalSpec(seed=2), out=str(tmp_path))
    hp = {"warm_start": "sac_residual_layouts1", "time_limit_s": 60, "eval_every": 500, "eval_episodes": 7}
    sub = specialist_spec(parent, "random4[mm2]", hp, tmp_path / "s")
    assert (sub.algo, sub.env, sub.scenario, sub.residual, sub.seed) == (
        "sac",
        "MMParkingRandom-v1",
        "random4[mm2]",
        True,
        3,
    )
    assert (sub.time_limit_s, sub.eval.every, sub.eval.episodes, sub.eval.seed) == (60.0, 500, 7, 2)
    assert sub.hyperparams == {"warm_start": "sac_residual_layouts1"}  # the limits are flags, the rest hyperparameters
    assert "time_limit_s" in hp  # the entry itself is not consumed
    quick = specialist_spec(parent.replace(quick=True), "random1", hp, tmp_path / "q")
    assert quick.quick and quick.time_limit_s is None and quick.eval.every is None  # --quick's own limits


def test_a_specialist_run_validates_on_its_own_robots(tmp_path: Path) -> None:
    """``--scenario random4[mm2]``: the env runs robot mm2 alone, and so does its validation."""
    out = tmp_path / "spec"
    assert (
        main(["train", "--quick", "--algo", "sac", "--scenario", "random4[mm2]", "--no-progress", "--out", str(out)])
        == 0
    )
    info = json.loads((out / "train_info.json").read_text())
    assert info["env_kwargs"]["scenario"] == "random4" and info["env_kwargs"]["robots"] == ["mm2"]
    assert json.loads((out / "evaluations.json").read_text())["scenario"] == "random4[mm2]"
    # the env option robots alone validates on the same subset (it used to validate on all four robots)
    out2 = tmp_path / "opt"
    argv = ["train", "--quick", "--algo", "sac", "--scenario", "random4", "--hyperparams", "env_kwargs.robots=[1]"]
    assert main([*argv, "--no-progress", "--out", str(out2)]) == 0
    assert json.loads((out2 / "evaluations.json").read_text())["scenario"] == "random4[1]"


def _spec(tmp_path: Path, teachers: dict, scenarios: list[str], **hp) -> RunSpec:
    return RunSpec(
        algo="dagger",
        env="mm_parking_v1",
        seed=0,
        out=str(tmp_path / "dagger"),
        progress=False,
        verbose=0,
        hyperparams={"teachers": teachers, "env_kwargs": {"scenario": scenarios}, **hp},
    )


def test_the_student_learns_its_teachers_actions(tmp_path: Path) -> None:
    """A student distilled from one teacher on every robot acts as the teacher on states of new
    starts: its error is a fraction of an untrained network's."""
    from stable_baselines3 import SAC

    teachers = {"random1": [LAYOUTS1], "random2": [LAYOUTS1, LAYOUTS1]}
    hp = {"n_envs": 4, "n_timesteps": 12_000, "round_steps": 3_000, "gradient_steps": 400, "batch_size": 256}
    spec = _spec(tmp_path, teachers, ["random1", "random2"], eval_every=0, **hp)
    path = train(spec)
    info = json.loads((Path(spec.out) / "train_info.json").read_text())
    assert info["status"] == "done" and info["rounds"] == 4 and info["total_timesteps"] == 12_000
    assert info["specialists"] == {LAYOUTS1: LAYOUTS1}  # a .zip teacher is taken as it is
    share = info["teacher_share_per_round"]
    assert share[0] == 1.0 and 0.35 < share[1] < 0.65 and share[3] < 0.3  # beta0 = 1, halved per round
    assert 0 < info["dataset_rows"] <= 12_000  # the live slots' rows only
    # --checkpoint-every (the default 100k): no round passed a multiple; 3000 does at every round
    assert not (Path(spec.out) / "checkpoints").exists()
    meta = read_checkpoint_meta(path)
    assert meta is not None and meta.algo == "sac" and meta.options["neighbour_slots"] == 3

    student, teacher = SB3Policy(path), SB3Policy(LAYOUTS1)
    options = {**student.env_kwargs, "action_mode": "residual", "integrator_rtol": 1e-4}  # the student's env
    venv = make_vec_env("mm_parking_v1", n_envs=8, seed=123, scenario="random2", **options)
    untrained = SAC("MlpPolicy", venv, policy_kwargs={"net_arch": [256, 256]}, buffer_size=1, seed=1, device="cpu")
    obs = venv.reset()
    err, err0 = [], []
    for _ in range(60):
        a_t, _ = teacher.model.predict(obs[:, : teacher.obs_dim], deterministic=True)
        err.append(np.abs(student.model.predict(obs, deterministic=True)[0] - a_t).mean())
        err0.append(np.abs(untrained.predict(obs, deterministic=True)[0] - a_t).mean())
        obs, _, _, _ = venv.step(a_t)
    venv.close()
    assert np.mean(err) < 0.45 * np.mean(err0), (np.mean(err), np.mean(err0))  # 0.22 against 0.71 here


def test_a_quick_dagger_run_trains_its_specialists_and_leaves_a_policy_the_benchmark_takes(tmp_path: Path) -> None:
    out = tmp_path / "d"
    hp = [
        'teachers.random1=["random1"]',  # a specialist the run trains (--quick: a quick one)
        "teachers.random2=" + json.dumps(["random1", LAYOUTS1]),
        "teachers.random4=" + json.dumps([LAYOUTS1] * 4),
    ]
    argv = ["train", "--quick", "--algo", "dagger", "--seed", "1", "--no-progress"]  # its env by default
    assert main([*argv, "--checkpoint-every", "1400", "--hyperparams", *hp, "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["dagger_1400_steps.zip", "dagger_2800_steps.zip"]
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "done" and set(info["specialists"]) == {"random1", LAYOUTS1}
    spec_info = json.loads((out / "specialists" / "random1" / "train_info.json").read_text())
    assert spec_info["status"] == "done" and spec_info["seed"] == 1 and "--quick" in spec_info["command"]
    assert info["total_cpu_time_s"] > info["specialists_cpu_time_s"] > 0
    ev = json.loads((out / "evaluations.json").read_text())
    assert ev["scenario"] == ["random1", "random2", "random4"] and ev["episodes"] == 5
    with __import__("zipfile").ZipFile(out / "best_model.zip") as z:
        data = json.loads(z.read("data"))
    assert "distilled_from" in data["mm_envs_meta"]  # the teachers travel with the student
    res, _ = run_benchmark([f"d={out / 'best_model.zip'}"], episodes=1, out=None, suites=["random4"], progress=False)
    assert "skipped" not in res["suites"]["random4"]["policies"]["d"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--no-residual"], "--no-residual not taken"),
        (["--env", "MMParkingRandom-v1"], "dagger.yml has no entry for 'MMParkingRandom-v1'"),
        (["--hyperparams", 'teachers.random2=["random1"]'], "teachers.random2: one teacher"),
        (["--hyperparams", 'teachers.random4=["random4","random4","random4","random4"]'], "a specialist drives one"),
        (["--hyperparams", 'teachers.random1=["random2[mm9]"]'], "mm9"),
        (["--hyperparams", "beta=1"], "unknown key"),
    ],
)
def test_a_bad_dagger_setting_is_one_line_naming_it(tmp_path: Path, capsys, argv: list[str], needle: str) -> None:
    base = ["train", "--algo", "dagger", "--env", "mm_parking_v1", "--no-progress", "--out", str(tmp_path / "x")]
    if "--env" in argv:
        base = [a for a in base if a not in ("--env", "mm_parking_v1")]
    assert main([*base, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_the_default_teachers_are_shipped_and_turned_onto_every_bay_of_random4() -> None:
    from baselines.train.distill import _teacher_table, _turns
    from baselines.train.sb3 import resolve_hyperparams

    hp = resolve_hyperparams("dagger", "mm_parking_v1", True)
    scenarios = hp["env_kwargs"]["scenario"]
    table = _teacher_table(hp, scenarios, "dagger.yml")
    for names in table.values():
        for t in names:
            assert (SHIPPED / f"{t.split('@')[0]}.zip").is_file(), t
    turns = _turns(table, scenarios, "dagger.yml")
    # mm3's bay (target heading pi) onto mm1's (0), mm2's (-pi/2), mm3's own and mm4's (pi/2)
    np.testing.assert_allclose(np.abs(turns["random4"]), [np.pi, np.pi / 2, 0.0, np.pi / 2], atol=1e-12)
    assert turns["random1"] == [0.0] and turns["random2"] == [0.0, 0.0]


def test_a_turn_that_maps_the_bay_but_not_the_layout_is_refused() -> None:
    """random4 with its island moved 1 m off centre: mm3's bay still turns onto mm1's, the island
    does not, so mm3's teacher would see another workspace."""
    import dataclasses

    from baselines.train.distill import bay_turn
    from mm_envs.core.domain import load_scenario

    sc = load_scenario("random4")
    assert bay_turn(sc, 0, sc.subset([2]), "x") == pytest.approx(np.pi)
    moved = dataclasses.replace(sc, obstacles=(dataclasses.replace(sc.obstacles[0], center=(13.0, 14.0)),))
    with pytest.raises(ValueError, match="not the rest of the layout"):
        bay_turn(moved, 0, moved.subset([2]), "x")
    assert bay_turn(moved, 2, moved.subset([2]), "x") == 0.0  # its own bay: no turn, nothing to map


def test_a_teacher_on_a_bay_no_turn_maps_onto_its_own_is_refused() -> None:
    from baselines.train.distill import _turns

    with pytest.raises(ValueError, match="under any turn"):
        _turns({"random2": ["random2[mm2]", "random2[mm2]"]}, ["random2"], "x")
    with pytest.raises(ValueError, match="under any turn"):  # random1's bay is no bay of random4
        _turns({"random4": [f"{LAYOUTS1}@random1"] * 4}, ["random4"], "x")


@pytest.mark.parametrize("scenario", ["random2", "random4"])
def test_an_agents_bay_is_read_back_from_its_observation(scenario: str) -> None:
    from baselines.train.distill import bay_target
    from mm_envs.core.domain import load_scenario
    from mm_envs.envs.config import EnvConfig

    kw = {"action_mode": "residual", "neighbour_slots": 3, "wrap_heading": "always"}
    venv = make_vec_env("mm_parking_v1", n_envs=6, seed=5, scenario=scenario, **kw)
    obs = venv.reset()
    for _ in range(20):  # states away from the starts too
        obs, *_ = venv.step(np.zeros((venv.num_envs, 4), dtype=np.float32))
    live = venv.live
    venv.close()
    sc = load_scenario(scenario)
    truth = np.tile([[*r.target.end_effector, r.target.angles[0]] for r in sc.robots], (6, 1))
    got = bay_target(obs, EnvConfig(**kw).observation_layout(1), 28.0, 28.0)
    np.testing.assert_allclose(got[live, :2], truth[live, :2], atol=1e-3)
    np.testing.assert_allclose(np.cos(got[live, 2] - truth[live, 2]), 1.0, atol=1e-6)


def test_the_teacher_set_drives_each_agent_as_its_bays_teacher() -> None:
    """On random1 the teacher set is random1's teacher; on random4 robot mm1 it is the policy of
    mm3's bay on the observation turned by pi (the labels DAgger distils)."""
    from baselines.train.distill import TeacherSet

    pol = TeacherSet()
    assert pol.action_mode == "residual" and pol.env_kwargs["wrap_heading"] == "always"
    w1, l1 = SB3Policy(SHIPPED / "sac_residual_wrapped_random1.zip"), SB3Policy(LAYOUTS1)
    options = {**pol.env_kwargs, "action_mode": "residual"}
    for scenario, check in (("random1", "w1"), ("random4", "l1")):
        venv = make_vec_env("mm_parking_v1", n_envs=3, seed=2, scenario=scenario, **options)
        obs = venv.reset()
        venv.close()
        got = pol(obs)
        if check == "w1":
            want = w1(obs[:, : w1.obs_dim])
        else:
            turned = pol.layout.rotate_world(obs[0::4], np.pi)  # robot mm1 of each env
            want = l1(turned)
            got = got[0::4]
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_a_specialist_that_stops_is_one_line_naming_it_and_its_log(tmp_path: Path, capsys) -> None:
    out = tmp_path / "d"
    hp = ['teachers.random1=["random1"]', "specialist.learning_rate=-1"]
    assert main(["train", "--quick", "--algo", "dagger", "--no-progress", "--hyperparams", *hp, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the specialist of random1 stopped (exit 2" in err[0] and "Invalid learning rate" in err[0]
    assert str(out / "specialists" / "random1.log") in err[0]
