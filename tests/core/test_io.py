"""Atomic writes: an interrupted write leaves the previous artefact whole and no stray file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mm_envs
from mm_envs._io import atomic_path, write_text


def test_an_interrupted_write_keeps_the_old_file(tmp_path: Path) -> None:
    f = tmp_path / "best_model.zip"
    f.write_bytes(b"the good old checkpoint")
    with pytest.raises(KeyboardInterrupt), atomic_path(f) as tmp:
        assert tmp.parent == f.parent and tmp.suffix == ".zip" and tmp != f
        tmp.write_bytes(b"22 bytes of a new one")
        raise KeyboardInterrupt
    assert f.read_bytes() == b"the good old checkpoint"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best_model.zip"]
    write_text(f, "new")
    assert f.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["best_model.zip"]


def test_trajectory_save_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    traj = mm_envs.simulate(mm_envs.load_scenario("scenario1"), duration=1.0)
    npz, _ = traj.save(tmp_path)
    before = npz.read_bytes()

    def interrupted(file, **arrays):
        Path(file).write_bytes(b"half a record")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt):
        traj.save(tmp_path)
    assert npz.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json", "trajectory.npz"]
