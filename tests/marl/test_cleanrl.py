"""A CleanRL-style PPO loop (examples/cleanrl_ppo.py) over gym.make_vec, in a subprocess."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "cleanrl_ppo.py"


def test_cleanrl_ppo_loop_runs_whole_episodes() -> None:
    cmd = [
        sys.executable,
        str(SCRIPT),
        "--total-timesteps",
        "4096",
        "--num-envs",
        "8",
        "--num-steps",
        "256",
        "--update-epochs",
        "2",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = dict(re.findall(r"(\w+)=([^,\s]+)", done.stdout.splitlines()[-1]))
    assert done.stdout.splitlines()[-1].startswith("summary:")
    assert int(summary["global_step"]) == 4096
    assert int(summary["episodes"]) >= 1  # SAME_STEP autoreset: episodes end and restart
    assert math.isfinite(float(summary["pg_loss"])) and math.isfinite(float(summary["v_loss"]))


def test_cleanrl_script_rejects_a_bad_flag_with_exit_code_2() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--num-envs", "0"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "--num-envs must be a positive integer, got 0" in done.stderr
