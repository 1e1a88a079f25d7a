"""Shared by the equivalence tests of the batched faces: a PettingZoo step as arrays over the
agents, and the comparison of one batched env's row with it."""

from __future__ import annotations

import numpy as np


def agent_rows(env, obs, rew=None, term=None, trunc=None, infos=None, *, info_keys=()) -> dict[str, np.ndarray]:
    """A parallel env's reset or step output as arrays over its agents (the info keys ``info_keys``)."""
    agents = env.possible_agents
    out = {"obs": np.stack([obs[a] for a in agents])}
    if rew is not None:
        out["rew"] = np.array([rew[a] for a in agents])
        out["term"] = np.array([term[a] for a in agents])
        out["trunc"] = np.array([trunc[a] for a in agents])
    if infos is not None:
        for k in info_keys:
            out[k] = np.stack([np.asarray(infos[a][k]) for a in agents])
    return out


def assert_row(batched: dict, b: int, single: dict, where: str) -> None:
    """Row ``b`` of every batched array equals the single env's, exactly."""
    for key, value in single.items():
        np.testing.assert_array_equal(batched[key][b], value, err_msg=f"{where}: {key}")
