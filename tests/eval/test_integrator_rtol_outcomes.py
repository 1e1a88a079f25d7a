"""What ``integrator_rtol`` changes in evaluated episodes: nothing under the LbCS, and the
evaluation runs at the default whatever a policy states."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.core.integrator import DEFAULT_RTOL
from mm_envs.eval import LyapunovPolicy, suite_starts
from mm_envs.eval.policy import Policy
from mm_envs.eval.rollout import episode_end_modes, policy_config, run_episodes


@pytest.mark.parametrize("scenario", ["random2", "random4"])
def test_the_lbcs_ends_every_episode_as_at_the_default(scenario: str) -> None:
    """Under the LbCS (zero residual) the relaxed tolerance of the training presets changes
    no robot's outcome on 100 starts: parked, violations, end modes."""
    starts = suite_starts(scenario, 100, 0)
    ref = run_episodes(LyapunovPolicy(), scenario, starts)
    relaxed = run_episodes(LyapunovPolicy(), scenario, starts, integrator_rtol=1e-4)
    assert ref.config.integrator_rtol == DEFAULT_RTOL and relaxed.config.integrator_rtol == 1e-4
    np.testing.assert_array_equal(relaxed.is_success, ref.is_success)
    np.testing.assert_array_equal(relaxed.violation, ref.violation)
    assert episode_end_modes(relaxed) == episode_end_modes(ref)
    assert ref.is_success.any()  # the comparison covers parked robots
    assert not np.array_equal(relaxed.state, ref.state)  # the option took effect


def test_a_policy_cannot_carry_a_tolerance_into_its_evaluation() -> None:
    class Relaxed(Policy):
        action_mode = "residual"
        env_kwargs = {"integrator_rtol": 1e-4}  # noqa: RUF012 - read only

        def __call__(self, obs: np.ndarray) -> np.ndarray:
            return np.zeros((len(obs), 4), dtype=np.float32)

    # a policy cannot carry it into its evaluation: it defines the test, not the policy
    with pytest.raises(ValueError, match="integrator_rtol, which define"):
        policy_config(Relaxed(), "random2")
    assert policy_config(LyapunovPolicy(), "random2").integrator_rtol == DEFAULT_RTOL
