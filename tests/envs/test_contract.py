"""The policy contract of EnvConfig: every field says whether it is a policy option."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from mm_envs.envs.config import POLICY, POLICY_OPTIONS, EnvConfig, same_option


def test_every_field_says_whether_it_is_a_policy_option() -> None:
    """A new field must be marked: an unmarked one would silently stay out of (or in) the
    contract that checkpoints record."""
    unmarked = [f.name for f in fields(EnvConfig) if not isinstance(f.metadata.get(POLICY), bool)]
    assert not unmarked, f"mark these EnvConfig fields with metadata={{POLICY: True/False}}: {unmarked}"
    assert POLICY_OPTIONS == tuple(f.name for f in fields(EnvConfig) if f.metadata[POLICY])


def test_the_contract_holds_what_changes_an_action_or_an_observation() -> None:
    cfg = EnvConfig(action_mode="residual", substeps=4, avoidance_scales=(1, 2, 3, 4, 5, 6, 7), time_limit=9.0)
    contract = cfg.policy_contract()
    assert list(contract) == list(POLICY_OPTIONS)
    assert contract["substeps"] == 4 and contract["avoidance_scales"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert contract["action_mode"] == "residual" and contract["speed_guard"] == 0.2  # as resolved
    assert contract["action_scale"] == [5.0, 10.0, 2.0, 2.0]
    for task_option in ("scenario", "time_limit", "position_tolerance", "reward_weights", "render_mode"):
        assert task_option not in contract
    assert json.loads(json.dumps(contract)) == contract  # JSON-ready
    # a checkpoint's recorded contract rebuilds the same policy options
    again = EnvConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in contract.items()})
    assert again.policy_contract() == contract


@pytest.mark.parametrize(
    ("a", "b", "same"),
    [((1.0, 2.0), [1.0, 2.0], True), ((1.0, 2.0), [1.0, 2.5], False), (0.05, 0.1, False), (None, None, True)],
)
def test_same_option_reads_json_lists_as_tuples(a: object, b: object, same: bool) -> None:
    assert same_option(a, b) is same
