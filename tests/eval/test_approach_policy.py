"""The benchmark's staged LbCS (lyapunov-staged, env option approach_waypoint)."""

from __future__ import annotations

from mm_envs.eval.policy import make_policy
from mm_envs.eval.rollout import run_episodes
from mm_envs.eval.suites import suite_starts


def test_the_benchmark_runs_the_staged_lbcs_as_the_env_applies_it():
    """lyapunov-staged is the zero residual of the staged env: on the validation starts of
    random4[mm1] its rollouts park episode 4 (as the env does, above) and lyapunov's do not;
    the episodes ran with the option."""
    starts = suite_starts("random4[mm1]", 5, 1)
    staged = make_policy("lyapunov-staged")
    assert staged.env_kwargs == {"approach_waypoint": (6.0, 4.5, 3.0), "wrap_heading": "always"}
    ep = run_episodes(staged, "random4[mm1]", starts, record=0)
    assert ep.config.approach_waypoint == (6.0, 4.5, 3.0) and ep.config.wrap_heading == "always"
    plain = run_episodes(make_policy("lyapunov"), "random4[mm1]", starts, record=0)
    assert plain.config.approach_waypoint is None
    assert ep.is_success[4, 0] and not plain.is_success[4, 0]


def test_the_benchmark_runs_the_routed_lbcs_as_the_env_applies_it():
    """lyapunov-routed is lyapunov-staged with approach_route: random4[mm1]'s validation start
    1, behind the upper line of mm1's bay, parks routed and not staged (tests/envs/test_approach.py)."""
    starts = suite_starts("random4[mm1]", 2, 1)
    routed = make_policy("lyapunov-routed")
    assert routed.env_kwargs == {**make_policy("lyapunov-staged").env_kwargs, "approach_route": True}
    ep = run_episodes(routed, "random4[mm1]", starts, record=0)
    assert ep.config.approach_route and ep.config.approach_waypoint == (6.0, 4.5, 3.0)
    staged = run_episodes(make_policy("lyapunov-staged"), "random4[mm1]", starts, record=0)
    assert ep.is_success[1, 0] and not staged.is_success[1, 0]
