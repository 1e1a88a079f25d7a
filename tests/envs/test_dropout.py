"""Robot subsets (the ``robots`` option) and robot dropout at reset (``robot_dropout``).

The strongest check: an env with dropout in which robot j is absent equals, step for step,
the env of the subset scenario without j, for the remaining robots (states, rewards,
observations minus the neighbour padding), in residual and in acceleration mode.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.core.domain import load_scenario, sample_start
from mm_envs.envs.config import POLICY_OPTIONS, EnvConfig
from mm_envs.envs.task import ParkingTask


def _pair(scenario: str, absent: list[int], B: int, **kw) -> tuple[ParkingTask, ParkingTask, list[int]]:
    """A dropout task with ``absent`` dropped in every row, and the task of the subset without them."""
    n = load_scenario(scenario).n_robots
    keep = [i for i in range(n) if i not in absent]
    full = ParkingTask(EnvConfig(scenario=scenario, robot_dropout=0.5, **kw), B)
    sub = ParkingTask(EnvConfig(scenario=scenario, robots=tuple(keep), **kw), B)
    return full, sub, keep


@pytest.mark.parametrize(
    ("mode", "absent", "scale", "tol"),
    [
        ("residual", [3], 0.3, 1e-9),  # the last robot: the same bay-line order, equal to round-off
        ("residual", [1], 0.3, 1e-9),  # a robot in the middle: its bay lines are summed last
        ("residual", [0, 2], 0.3, 1e-9),
        ("acceleration", [1], 0.15, 0.0),
    ],
)
def test_an_absent_robot_is_the_subset_scenario_without_it(mode, absent, scale, tol):
    B = 4
    sc = load_scenario("random4")
    rng = np.random.default_rng(7)
    starts = np.stack([sample_start(sc, rng) for _ in range(B)])
    full, sub, keep = _pair("random4", absent, B, action_mode=mode, end_on_failure=False)
    present = np.ones((B, 4), dtype=bool)
    present[:, absent] = False
    a, b = full.reset(None, starts, present), sub.reset(None, starts[:, keep])
    D = b.obs.shape[2]  # the subset has fewer neighbour blocks: the dropout env pads them
    # equal up to the order in which L sums the bay lines (an absent robot's are the subset's last)
    np.testing.assert_allclose(a.obs[:, keep, :D], b.obs, rtol=0, atol=1e-6)
    assert not a.obs[:, keep, D:].any() and not a.obs[:, absent].any()
    np.testing.assert_allclose(a.lyapunov[:, keep], b.lyapunov, rtol=1e-13)  # no term of an absent robot in any L
    np.testing.assert_allclose(a.avoidance_minima[:, keep], b.avoidance_minima, rtol=1e-13)
    assert (a.lyapunov[:, absent] == 0).all() and np.isinf(a.avoidance_minima[:, absent]).all()
    ran = 0
    for t in range(80):
        act = scale * rng.uniform(-1, 1, (B, 4, 4))
        live = full.active.copy()
        a, b = full.step(act), sub.step(act[:, keep])
        ran += int(live[:, keep].sum())
        np.testing.assert_allclose(full.state[:, keep], sub.state, rtol=0, atol=tol, err_msg=f"step {t}")
        np.testing.assert_allclose(a.obs[:, keep, :D], b.obs, rtol=0, atol=max(tol, 1e-6), err_msg=f"step {t}")
        np.testing.assert_allclose(a.rewards[:, keep], b.rewards, rtol=0, atol=max(tol, 1e-9), err_msg=f"step {t}")
        np.testing.assert_array_equal(full.active[:, keep], sub.active, err_msg=f"step {t}")
        np.testing.assert_array_equal(full.violation[:, keep], sub.violation, err_msg=f"step {t}")
        np.testing.assert_array_equal(full.is_success[:, keep], sub.is_success, err_msg=f"step {t}")
        assert not a.obs[:, keep, D:].any()
        # the absent robot: never active, reward 0, never parked or a violation, its state unchanged
        assert not full.active[:, absent].any() and not a.rewards[:, absent].any()
        assert not full.is_success[:, absent].any() and (full.violation[:, absent] == -1).all()
        np.testing.assert_array_equal(full.state[:, absent], starts[:, absent])
        assert not a.obs[:, absent].any() and not a.present[:, absent].any() and a.present[:, keep].all()
    assert ran > 100  # the robots drove: not a comparison of crashed episodes


@pytest.mark.parametrize("mode", ["residual", "acceleration"])
def test_an_absent_robot_is_no_obstacle(mode):
    # robot 1 stands exactly where robot 0 starts: with both present the start is outside D(L)
    sc = load_scenario("random2")
    x = sample_start(sc.subset([0]), np.random.default_rng(0))
    starts = np.concatenate([x, x])[None]
    with pytest.raises(mm_envs.ScenarioError, match="moving"):
        mm_envs.with_start(sc, starts[0])
    task = ParkingTask(EnvConfig(scenario="random2", action_mode=mode, robot_dropout=0.5), 1)
    out = task.reset(None, starts, np.array([[True, False]]))
    assert np.isinf(out.avoidance_minima[0, 0, 3:5]).all()  # no antitarget, no moving obstacle
    for _ in range(40):  # robot 0 drives off through robot 1's body (residual: under the LbCS)
        out = task.step(np.zeros((1, 2, 4)))
        assert task.violation[0, 0] == -1
    assert np.hypot(*(task.state[0, 0, :2] - x[0, :2])) > 0.5 or mode == "acceleration"


def test_dropout_zero_is_todays_env_and_leaves_the_generator_alone():
    cfg = EnvConfig(scenario="random4")
    assert cfg.robot_dropout == 0.0 and cfg.robots is None
    task = ParkingTask(cfg, 2)
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    assert task.presence(rng) is None and rng.bit_generator.state == state
    assert task.world.present.all()
    # the options are not policy options: no checkpoint contract changes
    assert "robots" not in POLICY_OPTIONS and "robot_dropout" not in POLICY_OPTIONS


def test_dropout_keeps_at_least_one_robot_and_p_one_keeps_exactly_one():
    task = ParkingTask(EnvConfig(scenario="random4", robot_dropout=1.0), 1)
    rng = np.random.default_rng(0)
    draws = np.stack([task.presence(rng) for _ in range(400)])
    assert (draws.sum(axis=1) == 1).all()
    assert (draws.mean(axis=0) > 0.15).all()  # each robot is the one, about 1/4 of the time
    task = ParkingTask(EnvConfig(scenario="random4", robot_dropout=0.3), 1)
    draws = np.stack([task.presence(rng) for _ in range(2000)])
    assert (draws.sum(axis=1) >= 1).all()
    np.testing.assert_allclose(draws.mean(), 0.7, atol=0.03)


def test_seeds_reproduce_the_dropped_robots_and_the_starts_of_a_seed_stay():
    def episodes(seed, p):
        env = mm_envs.parallel_env("random4", robot_dropout=p)
        out = []
        env.reset(seed=seed)
        for _ in range(4):
            _, infos = env.reset()
            out.append(([infos[a]["present"] for a in env.possible_agents], env.physical_state))
        return out

    a, b = episodes(11, 0.5), episodes(11, 0.5)
    assert [p for p, _ in a] == [p for p, _ in b]
    assert len({tuple(p) for p, _ in a}) > 1  # the robots change from reset to reset
    for (_, xa), (_, xb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(xa, xb)
    # the first start of a seed does not depend on dropout (drawn before the robots)
    env = mm_envs.parallel_env("random4")
    env.reset(seed=11)
    first = mm_envs.parallel_env("random4", robot_dropout=0.5)
    first.reset(seed=11)
    np.testing.assert_array_equal(env.physical_state, first.physical_state)


def test_the_parallel_env_reports_an_absent_robot_in_both_agent_modes():
    # find a seed with a dropped robot (reproducible: the seed fixes it)
    def make(mode):
        return mm_envs.parallel_env("random2", robot_dropout=0.5, finished_agents=mode, action_mode="residual")

    seed = next(s for s in range(50) if not all(i["present"] for i in make("stay").reset(seed=s)[1].values()))
    leave = make("leave")
    obs, infos = leave.reset(seed=seed)
    gone = [a for a in leave.possible_agents if a not in leave.agents]
    assert len(gone) == 1 and set(obs) == set(infos) == set(leave.agents)
    stay = make("stay")
    obs, infos = stay.reset(seed=seed)
    (absent,) = gone
    assert stay.agents == stay.possible_agents and infos[absent]["present"] is False
    assert not obs[absent].any()
    ended = False
    while not ended:  # the LbCS parks the present robot; the absent one stays done until the end
        obs, rew, term, trunc, infos = stay.step({a: np.zeros(4, np.float32) for a in stay.agents})
        assert rew[absent] == 0.0 and not obs[absent].any() and infos[absent]["is_success"] is False
        ended = not stay.agents
        if not ended:
            assert not term[absent] and not trunc[absent]
    assert term[absent] and all(term.values())  # every agent terminated on the last step
    live = next(a for a in stay.possible_agents if a != absent)
    assert infos[live]["is_success"]


def test_centralised_success_means_every_present_robot_parked():
    env = gym.make("MMParking-v1", scenario="random2", robot_dropout=0.5, action_mode="residual")
    seed = next(s for s in range(50) if not env.reset(seed=s)[1]["present"].all())
    obs, info = env.reset(seed=seed)
    n = 2
    D = obs.size // n
    absent = int(np.flatnonzero(~info["present"])[0])
    assert not obs[absent * D : (absent + 1) * D].any()
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(np.zeros(4 * n, np.float32))
        done = term or trunc
    assert term and info["is_success"] and not info["parked"][absent] and info["parked"].sum() == 1


def test_batched_faces_draw_each_envs_robots_from_its_own_seed():
    B = 4
    benv = mm_envs.batched_parallel_env(B, scenario="random4", robot_dropout=0.5)
    _, infos = benv.reset(seed=20)
    np.testing.assert_array_equal(infos["agent_mask"], infos["present"])
    for b in range(B):
        single = mm_envs.parallel_env("random4", robot_dropout=0.5)
        _, inf = single.reset(seed=20 + b)
        np.testing.assert_array_equal(infos["present"][b], [inf[a]["present"] for a in single.possible_agents])
    vec = gym.make_vec(
        "MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point", scenario="random4", robot_dropout=0.5
    )
    _, vinfo = vec.reset(seed=20)
    np.testing.assert_array_equal(vinfo["present"], infos["present"])


@pytest.mark.parametrize("face", ["parallel", "batched", "gym"])
def test_the_robots_option_is_the_subset_scenario_in_every_face(face):
    kw = {"scenario": "random2", "robots": ("mm2",)}
    if face == "parallel":
        env = mm_envs.parallel_env(**kw)
        agents, structure = env.possible_agents, env.observation_structure
    elif face == "batched":
        env = mm_envs.batched_parallel_env(2, **kw)
        agents, structure = env.possible_agents, env.observation_structure
    else:
        env = gym.make("MMParking-v1", **kw).unwrapped
        agents, structure = ["mm_0"], {k.split("/")[1]: v for k, v in env.observation_structure.items()}
    assert agents == ["mm_0"] and structure["neighbours"] == 0
    assert env.scenario.name == "random2[mm2]" and env.scenario.robots[0].name == "mm2"
    assert env.scenario.extra_bay_lines == load_scenario("random2").robots[0].bay


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"robots": [5]}, r"robots\[0\]: robot index out of range, 'random2' has robots 0..1, got 5"),
        ({"robots": ["mm9"]}, r"robots\[0\]: 'random2' has no robot named 'mm9'"),
        ({"robots": []}, r"robots must be None or a non-empty sequence"),
        ({"robots": [1.5]}, r"robots\[0\] must be a robot index \(int\) or name \(str\), got 1.5"),
        ({"robots": [0, "mm1"]}, r"robots\[1\]: robot 0 \('mm1'\) is already robots\[0\]"),
        ({"robot_dropout": -0.1}, r"robot_dropout must be a number in \[0, 1\], got -0.1"),
        ({"robot_dropout": 1.5}, r"robot_dropout must be a number in \[0, 1\], got 1.5"),
        ({"robot_dropout": True}, r"robot_dropout must be a number in \[0, 1\], got True"),
    ],
)
def test_bad_robots_and_dropout_are_refused_naming_the_field(kw, message):
    with pytest.raises(ValueError, match=message):
        mm_envs.parallel_env("random2", **kw)


def test_one_robot_may_be_given_alone():
    assert EnvConfig(robots="mm2").robots == ("mm2",) and EnvConfig(robots=1).robots == (1,)
    assert mm_envs.parallel_env("random2", robots=1).scenario.name == "random2[mm2]"
