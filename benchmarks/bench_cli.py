"""Start-up time of the command line, side by side with a bare interpreter.

    python benchmarks/bench_cli.py [--rounds 15]

Each round runs, in turn, ``python -c "import argparse"`` (the floor: an interpreter and
argparse), ``mm-envs --help`` and ``mm-envs COMMAND --help`` of every lab command, each as
a fresh process; the medians over rounds and their ratio to the floor are printed (the
goal: at most 5x). Alternating the commands within every round keeps the VM's drifting
speed out of the ratios.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=15, help="rounds (default 15)")
    args = p.parse_args()
    script = shutil.which("mm-envs")
    entry = [script] if script else [sys.executable, "-m", "mm_envs"]
    cases = {
        "python -c 'import argparse'": [sys.executable, "-c", "import argparse"],
        "mm-envs --help": [*entry, "--help"],
        **{f"mm-envs {c} --help": [*entry, c, "--help"] for c in ("benchmark", "train", "render", "roa", "sweep")},
    }
    for cmd in cases.values():  # warm the file cache
        _wall(cmd)
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for name, cmd in cases.items():
            times[name].append(_wall(cmd))
    floor = statistics.median(times["python -c 'import argparse'"])
    print(f"{'command':32s} {'median [s]':>10s} {'range [s]':>15s} {'x floor':>8s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:32s} {med:10.3f} {min(ts):7.3f}-{max(ts):.3f} {med / floor:8.1f}")


if __name__ == "__main__":
    main()
