"""Residual RL, safety filter, SB3 adapters, benchmark, shipped checkpoint (training: tests/lab/)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs import parallel_env

ROOT = Path(__file__).resolve().parents[2]
# the shipped residual policy (README "Shipped policy")
CHECKPOINT = ROOT / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


# ---------------------------------------------------------------- residual / Lyapunov policy


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_lyapunov_policy_is_the_lbcs(scenario: str) -> None:
    """The Lyapunov policy (zero residual) driven through the batched policy interface
    reproduces the closed-loop LbCS of ``mm_envs.simulate``."""
    from baselines.policies import LyapunovPolicy

    pol = LyapunovPolicy()
    assert pol.action_mode == "residual"
    traj = mm_envs.simulate(scenario, duration=10.0)
    env = parallel_env(scenario, action_mode=pol.action_mode, freeze_parked=False, time_limit=10.0)
    obs, _ = env.reset()
    k = 0
    while env.agents:
        batch = np.stack([obs[a] for a in env.agents])
        act = pol(batch)
        assert act.shape == (len(env.agents), 4)
        obs, *_ = env.step({a: act[i] for i, a in enumerate(env.agents)})
        k += 1
        assert np.abs(env.physical_state - traj.states[k]).max() < 1e-6
    assert k == 200


def test_reference_policy_outputs_the_observed_reference() -> None:
    """In acceleration mode the reference policy returns clip(u_LbCS / scale) of the
    observation (indices 19-22), which is the env's info["reference_action"]."""
    from baselines.policies import ReferencePolicy

    env = parallel_env("scenario2")
    obs, infos = env.reset()
    pol = ReferencePolicy()
    for _ in range(5):
        batch = np.stack([obs[a] for a in env.agents])
        act = pol(batch)
        for i, a in enumerate(env.agents):
            np.testing.assert_array_equal(act[i], infos[a]["reference_action"])
        obs, _, _, _, infos = env.step({a: act[i] for i, a in enumerate(env.agents)})


# ---------------------------------------------------------------- safety filter


def _lyapunov_along(safety_filter: bool, seed: int, steps: int = 200) -> np.ndarray:
    env = gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=safety_filter, max_episode_steps=steps)
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    L = [info["lyapunov"]]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        L.append(info["lyapunov"])
        done = term or trunc
    return np.array(L)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_safety_filter_keeps_lyapunov_decreasing(seed: int) -> None:
    """With the filter on, L never increases along an episode driven by random residuals;
    without it, the same residuals make L increase."""
    L = _lyapunov_along(True, seed)
    assert np.all(np.diff(L) <= 1e-9 * np.maximum(1.0, L[:-1])), np.diff(L).max()
    assert L[-1] < L[0]
    L_raw = _lyapunov_along(False, seed)
    assert np.diff(L_raw).max() > 1e-3


def test_safety_filter_multi_robot_parallel_env() -> None:
    """The filter also holds for the sum over robots in the two-robot ParallelEnv (no
    robot is frozen early: freeze_parked=False)."""
    env = parallel_env(
        "random2", action_mode="residual", safety_filter=True, freeze_parked=False, max_episode_steps=150
    )
    rng = np.random.default_rng(5)
    env.reset(seed=5)
    L = [mm_envs.LyapunovController(env.scenario).lyapunov(env.physical_state)]
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})
        L.append(mm_envs.LyapunovController(env.scenario).lyapunov(env.physical_state))
    L = np.array(L)
    assert np.all(np.diff(L) <= 1e-9 * np.maximum(1.0, L[:-1]))


def test_safety_filter_option_validation() -> None:
    with pytest.raises(ValueError, match="safety_filter"):
        gym.make("MMParkingRandom-v0", safety_filter=True)  # acceleration mode
    with pytest.raises(ValueError, match="safety_kappa"):
        gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=True, safety_kappa=1.0)


def test_safety_filter_off_is_unchanged() -> None:
    """safety_filter=False (default) is bit-identical to not passing it."""
    a = gym.make("MMParkingRandom-v0", action_mode="residual")
    b = gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=False)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        act = rng.uniform(-0.3, 0.3, 4).astype(np.float32)
        oa, _, te, tr, _ = a.step(act)
        ob, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        if te or tr:
            break


# ---------------------------------------------------------------- SB3 adapters


def test_vector_adapter_matches_separate_envs() -> None:
    """VectorEnvAdapter: SB3 semantics (same-step reset, terminal_observation,
    TimeLimit.truncated, episode stats) against separate gym envs with the same seeds."""
    from mm_envs.rl.sb3 import make_vec_env

    B, steps = 3, 25
    venv = make_vec_env("MMParkingRandom-v0", n_envs=B, seed=10, action_mode="residual", max_episode_steps=steps)
    envs = [gym.make("MMParkingRandom-v0", action_mode="residual", max_episode_steps=steps) for _ in range(B)]
    obs = venv.reset()
    ref = [e.reset(seed=10 + i)[0] for i, e in enumerate(envs)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(2 * steps + 3):
        act = rng.uniform(-1, 1, (B, 4)).astype(np.float32)
        obs, rew, done, infos = venv.step(act)
        for i, e in enumerate(envs):
            o, r, te, tr, info = e.step(act[i])
            assert rew[i] == pytest.approx(r, abs=1e-5)
            assert done[i] == (te or tr)
            if te or tr:
                ends += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                assert infos[i]["episode"]["l"] >= 1
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ends >= B


def test_parallel_adapter_slots_and_dead_agents() -> None:
    """ParallelEnvAdapter: one slot per agent; an agent that finishes early reports done
    once with its terminal observation, then plays a dead episode (reward 0, actions
    ignored) until its copy resets; observations equal a plain ParallelEnv's."""
    from mm_envs.rl.sb3 import ParallelEnvAdapter

    kw = dict(scenario="scenario1", action_mode="residual", time_limit=40.0, finished_agents="leave")
    adapter = ParallelEnvAdapter([lambda: parallel_env(**kw) for _ in range(2)], seed=0)
    assert adapter.num_envs == 4
    plain = parallel_env(**kw)
    obs = adapter.reset()
    pobs, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs[0], pobs["mm_0"])
    np.testing.assert_array_equal(obs[1], pobs["mm_1"])
    zeros = np.zeros((4, 4), dtype=np.float32)
    done_steps: dict[int, list[int]] = {k: [] for k in range(4)}
    dead_seen = False
    for t in range(1, 801):
        obs, rew, done, infos = adapter.step(zeros)
        if plain.agents:
            po, pr, pte, ptr, _ = plain.step({a: np.zeros(4) for a in plain.agents})
            for i, a in enumerate(("mm_0", "mm_1")):
                if a in po:
                    assert rew[i] == pytest.approx(pr[a], abs=1e-6)
                    if not done[i]:
                        np.testing.assert_array_equal(obs[i], po[a])
                    else:
                        np.testing.assert_array_equal(infos[i]["terminal_observation"], po[a])
                else:
                    assert rew[i] == 0.0
        for k in range(4):
            if done[k]:
                done_steps[k].append(t)
                dead_seen |= bool(infos[k].get("dead"))
                assert "terminal_observation" in infos[k]
    # scenario1 under the LbCS: both robots park, at different times
    first = [done_steps[0][0], done_steps[1][0]]
    assert first[0] != first[1]
    assert dead_seen
    # the copy resets once both are done: the later robot's end and the dead slot's end coincide
    later = max(first)
    assert later in done_steps[0] and later in done_steps[1]


# ---------------------------------------------------------------- benchmark


def test_wilson_interval() -> None:
    from baselines.benchmark import wilson_interval

    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_benchmark_tiny_suite_writes_every_field(tmp_path: Path) -> None:
    from baselines.benchmark import run_benchmark

    kw = dict(episodes=2, seed=3, suites=("scenario1", "random1", "random2"), progress=False, time_limit=3.0)
    res = run_benchmark(["lyapunov", "zero", "random"], out=tmp_path, **kw)
    for f in ("benchmark.json", "benchmark.md", "success_rates.png", "trajectories_random1.png"):
        assert (tmp_path / f).stat().st_size > 0, f
    data = json.loads((tmp_path / "benchmark.json").read_text())
    fields = {
        "episodes",
        "n_robots",
        "successes",
        "success_rate",
        "success_ci",
        "robots_parked",
        "violation_rate",
        "violations",
        "time_to_park",
        "position_error",
        "angle_error",
        "min_clearance",
        "control_effort",
    }
    for suite in kw["suites"]:
        for name in ("lyapunov", "zero", "random"):
            m = data["suites"][suite]["policies"][name]
            assert fields <= set(m), fields - set(m)
            assert set(m["violations"]) == {*mm_envs.FAMILIES, "integration"}
    assert data["suites"]["random2"]["policies"]["lyapunov"]["n_robots"] == 2
    # same seeds, same numbers
    again = run_benchmark(["lyapunov", "zero", "random"], out=None, **kw)
    assert json.dumps(again["suites"]) == json.dumps(res["suites"])
    other = run_benchmark(["lyapunov"], out=None, **{**kw, "seed": 4})
    a = res["suites"]["random1"]["policies"]["lyapunov"]
    b = other["suites"]["random1"]["policies"]["lyapunov"]
    assert a["position_error"] != b["position_error"]
    md = (tmp_path / "benchmark.md").read_text()
    assert "| random2 (n=2, 2 ep.) | lyapunov |" in md


def test_benchmark_cli(tmp_path: Path) -> None:
    from mm_envs.cli import main

    code = main(
        [
            "benchmark",
            "lyapunov",
            "--episodes",
            "1",
            "--suites",
            "random1",
            "--time-limit",
            "1",
            "--no-plots",
            "--no-progress",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    assert (tmp_path / "benchmark.json").is_file()
    assert main(["benchmark", "no-such-policy", "--no-progress", "--out", str(tmp_path)]) == 2


def test_shipped_checkpoint_loads_and_runs() -> None:
    """The shipped residual policy loads, runs on single and multi-robot suites and
    carries the command that trained it."""
    from baselines.benchmark import evaluate, suite_starts
    from baselines.policies import SB3Policy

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
    from mm_envs.envs.config import EnvConfig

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
    ],
)
def test_benchmark_checkpoints_load_in_their_action_mode(name: str, algo: str, residual: bool) -> None:
    """The other checkpoints of the README's table: the sibling .json says how they were
    trained, and a pure (non-residual) policy is evaluated in acceleration mode."""
    from baselines.benchmark import evaluate, suite_starts
    from baselines.policies import SB3Policy

    path = CHECKPOINT.parent / f"{name}.zip"
    assert path.is_file() and path.stat().st_size < 2_000_000
    meta = json.loads(path.with_suffix(".json").read_text())
    assert ("baselines.train" in meta["command"] or "mm-envs train" in meta["command"]) and meta["algo"] == algo
    assert meta["residual"] is residual
    pol = SB3Policy(path)
    assert pol.action_mode == ("residual" if residual else "acceleration") and pol.obs_dim == 27
    from mm_envs.envs.config import DEFAULT_ACTION_SCALE

    trained_scale = meta["env_kwargs"].get("action_scale", DEFAULT_ACTION_SCALE)
    assert tuple(pol.env_kwargs["action_scale"]) == tuple(trained_scale)
    assert (tuple(trained_scale) != DEFAULT_ACTION_SCALE) == residual
    m, _ = evaluate(pol, "random1", suite_starts("random1", 2, 0), time_limit=3.0)
    assert m["episodes"] == 2


def test_import_mm_envs_does_not_import_torch() -> None:
    code = (
        "import sys, gymnasium as gym, mm_envs, mm_envs.cli; mm_envs.cli.build_parser(); "
        "gym.make('MMParkingRandom-v0').reset(seed=0); mm_envs.envs.parallel_env().reset(); "
        "sys.exit(int('torch' in sys.modules or 'stable_baselines3' in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0


# ---------------------------------------------------------------- failure modes


def test_failure_modes_agree_with_the_benchmark_and_the_geometry() -> None:
    from baselines.benchmark import evaluate, suite_starts
    from baselines.policies import make_policy
    from mm_envs.core.parking import END_MODES, behind_bay_wall

    sc = mm_envs.load_scenario("random1")
    target = np.array(sc.robots[0].target.end_effector)
    bay = sc.robots[0].bay
    assert behind_bay_wall(np.array([22.6, 26.7]), target, bay)  # above the upper wall
    assert not behind_bay_wall(np.array([22.0, 22.0]), target, bay)  # in the bay mouth
    assert not behind_bay_wall(np.array([5.0, 5.0]), target, bay)  # beyond the walls' extent
    starts = suite_starts("random1", 12, 0)
    m, _ = evaluate(make_policy("lyapunov"), "random1", starts, failure_modes=True)
    modes = m["end_modes"]
    assert sum(modes.values()) == 12 and set(modes) <= set(END_MODES)
    assert modes["parked"] == m["successes"]
    assert modes["behind a bay wall"] > 0  # the LbCS's typical trap is among the first 12 starts


def test_benchmark_takes_a_centralised_checkpoint_and_skips_suites_it_cannot_run(tmp_path: Path) -> None:
    """An SB3 checkpoint of MMParking-v0 (one network for both robots of scenario1) runs on
    the two-robot suites; on the one-robot suite it is skipped, with the reason, and the run
    goes on (table, JSON and plots)."""
    import torch
    from stable_baselines3 import PPO

    from baselines.benchmark import markdown_table, run_benchmark
    from mm_envs.rl.sb3 import make_vec_env

    model = PPO("MlpPolicy", make_vec_env("MMParking-v0", n_envs=2, action_mode="residual"), n_steps=8, batch_size=16)
    with torch.no_grad():  # a zero residual: the LbCS, through the centralised network
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    model.mm_envs_meta = {"algo": "ppo", "env_id": "MMParking-v0", "residual": True, "env_kwargs": {}}
    model.save(str(tmp_path / "central.zip"))
    res = run_benchmark(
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


def test_benchmark_takes_a_python_callable(tmp_path: Path) -> None:
    """``module:attr``: a function of (B, D) observations (zeros: the LbCS in residual
    mode), a Policy subclass, or a callable with a wrong output, skipped with the reason."""
    (tmp_path / "my_policies.py").write_text(
        "import numpy as np\n"
        "from baselines.policies import ZeroPolicy\n"
        "def lbcs(obs):\n    return np.zeros((obs.shape[0], 4))\n"
        "def wrong(obs):\n    return np.zeros((obs.shape[0], 3))\n"
        "class Coast(ZeroPolicy):\n    pass\n"
    )
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    cmd = [sys.executable, "-m", "mm_envs", "benchmark", "lyapunov", "my_policies:lbcs", "bad=my_policies:wrong"]
    cmd += ["my_policies:Coast", "--suites", "scenario1", "--no-plots", "--no-progress", "--out", str(tmp_path / "b")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "and plots" not in res.stdout
    pols = json.loads((tmp_path / "b" / "benchmark.json").read_text())["suites"]["scenario1"]["policies"]
    assert pols["lbcs"] == pols["lyapunov"]
    assert pols["bad"] == {"skipped": "ValueError: bad returned actions of shape (2, 3) for 2 observations"}
    assert pols["zero"]["action_mode"] == "acceleration"  # the Policy subclass, its own name
    bad = subprocess.run(
        [sys.executable, "-m", "mm_envs", "benchmark", "my_policies:missing", "--suites", "scenario1"],
        capture_output=True, text=True, timeout=600, cwd=ROOT, env=env,
    )  # fmt: skip
    assert bad.returncode == 2 and "has no attribute 'missing'" in bad.stderr and "Traceback" not in bad.stderr


def test_an_ended_episode_keeps_its_final_state_while_its_batch_runs() -> None:
    """Episodes run together end as each would alone: an episode ended by a violation is
    not stepped on (its robots drifting) while the rest of the batch runs, so the final
    states, and the posture errors and end modes read from them, are its own."""
    from baselines.benchmark import run_episodes, suite_starts
    from baselines.policies import ZeroPolicy

    starts = suite_starts("random2", 8, 0)
    together = run_episodes(ZeroPolicy(), "random2", starts, record=0, time_limit=6.0)
    ended_early = (together.violation >= 0).any(axis=1)
    assert ended_early.any() and not ended_early.all()  # some end before the others
    for k in range(starts.shape[0]):
        alone = run_episodes(ZeroPolicy(), "random2", starts[k : k + 1], record=0, time_limit=6.0)
        np.testing.assert_array_equal(together.state[k], alone.state[0])
        np.testing.assert_array_equal(together.violation[k], alone.violation[0])


def test_control_effort_is_stable_in_the_number_of_episodes() -> None:
    """The effort metric (median over episodes of the clipped normalised |u|^2) barely moves
    as episodes are added, and stays in [0, 1] under the LbCS's start spikes (the former
    unclipped mean read 2.7, 14.1 and 83.7 on random2 at 20, 50 and 100 episodes)."""
    from baselines.benchmark import evaluate, suite_starts
    from baselines.policies import LyapunovPolicy

    starts = suite_starts("random2", 100, 0)
    e = [evaluate(LyapunovPolicy(), "random2", starts[:k])[0]["control_effort"] for k in (20, 50, 100)]
    assert all(0.0 < x <= 1.0 for x in e)
    assert max(e) / min(e) < 1.1, e
    spike = evaluate(LyapunovPolicy(), "scenario2", suite_starts("scenario2", 1, 0))[0]["control_effort"]
    assert 0.0 < spike <= 1.0


def test_render_a_checkpoint_side_by_side_with_the_lbcs(tmp_path: Path) -> None:
    """mm-envs render --policy CHECKPOINT --compare lyapunov: one animation, panels side by
    side under their labels, from the same start; each panel's episode is the policy's own."""
    import imageio.v2 as imageio

    from mm_envs.cli import main

    ckpt = ROOT / "baselines/checkpoints/sac_residual_wrapped_random1.zip"
    out = tmp_path / "cmp.gif"
    args = ["render", "random2", "--policy", str(ckpt), "--compare", "lyapunov", "--seed", "4"]
    assert main([*args, "--duration", "2", "--every", "5", "--out", str(out)]) == 0
    frames = imageio.mimread(out)
    alone = tmp_path / "alone.gif"
    assert main(["render", "random2", "--seed", "4", "--duration", "2", "--every", "5", "--out", str(alone)]) == 0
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


def test_render_refuses_an_unknown_policy_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from mm_envs.cli import main

    assert main(["render", "scenario1", "--policy", "no_such_policy", "--out", "x.gif"]) == 2
    err = capsys.readouterr().err
    assert "--policy no_such_policy: unknown policy" in err and "Traceback" not in err


def test_aggregate_estimators_match_their_definitions() -> None:
    from baselines.aggregate import iqm, performance_profile, probability_of_improvement, stratified_bootstrap_ci

    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])
    assert iqm(x) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))  # 2 of 8 trimmed from each end
    assert iqm([0.3, 0.5, 0.9]) == pytest.approx(np.mean([0.3, 0.5, 0.9]))  # 3 runs: nothing trimmed
    s = np.array([[0.1, 0.5], [0.2, 0.6], [0.3, 0.7]])
    lo, hi = stratified_bootstrap_ci(s, reps=500)
    assert 0.1 <= lo <= iqm(s) <= hi <= 0.7
    assert stratified_bootstrap_ci(s, reps=500) == (lo, hi)  # seeded
    assert stratified_bootstrap_ci(np.full((3, 2), 0.4), reps=50) == (pytest.approx(0.4), pytest.approx(0.4))
    np.testing.assert_allclose(performance_profile(s, [0.0, 0.25, 0.65]), [1.0, 4 / 6, 1 / 6])
    assert probability_of_improvement(s + 1, s) == 1.0 and probability_of_improvement(s, s + 1) == 0.0
    assert probability_of_improvement(s, s) == pytest.approx(0.5)


def test_benchmark_aggregates_a_configuration_of_seeds(tmp_path: Path) -> None:
    """NAME=P1,P2 and NAME=GLOB: each checkpoint benchmarked as NAME[k], the configuration's
    per-run success, mean, range and IQM in the JSON and the Markdown."""
    import shutil

    from baselines.benchmark import markdown_table, run_benchmark

    src = ROOT / "baselines/checkpoints"
    for k, stem in enumerate(["sac_residual_wrapped_random1", "sac_residual_guided_random1"]):
        d = tmp_path / f"seed{k}"
        d.mkdir()
        shutil.copy(src / f"{stem}.zip", d / "best_model.zip")
        shutil.copy(src / f"{stem}.json", d / "best_model.json")
    res = run_benchmark(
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
    from baselines.benchmark import evaluate, suite_starts
    from baselines.policies import SB3Policy

    path = CHECKPOINT.parent / "sac_shared_mix.zip"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith("python -m baselines.train --algo sac --env mm_parking_v0 --residual --seed 2")
    assert meta["env_kwargs"]["scenario"] == ["random1", "random2", "random4"] and meta["slots"] == 28
    assert meta["validation"]["best"]["timesteps"] == 4000024 and meta["stopped_by"] == "time limit 3600 s"
    pol = SB3Policy(path)
    assert pol.obs_dim == 27 + 3 * 14 and pol.env_kwargs["neighbour_slots"] == 3
    assert pol.env_kwargs["wrap_heading"] == "always" and pol.action_mode == "residual"
    for suite, n in (("random1", 1), ("random2", 2), ("random4", 4)):
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=2.0)
        assert m["n_robots"] == n and m["episodes"] == 2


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
