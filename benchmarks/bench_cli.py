"""Start-up time of the command line, side by side with a bare interpreter.

    python benchmarks/bench_cli.py [--rounds 15]

Each round runs, in turn, ``python -c "import argparse"`` (the floor: an interpreter and
argparse), ``mm-envs --help`` and ``mm-envs COMMAND --help`` of every lab command, each as
a fresh process; the medians over rounds and their ratio to the floor are printed (the
goal: at most 5x). Alternating the commands within every round keeps the VM's drifting
speed out of the ratios. Both are run twice over: directly (this interpreter and the
console script installed beside it) and as a shell finds them on ``PATH`` (a launcher such
as pyenv's shims adds the same start-up to both), each against its own floor.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=15, help="rounds (default 15)")
    args = p.parse_args()
    direct = Path(sys.executable).with_name("mm-envs")
    launchers = {"direct": (sys.executable, str(direct) if direct.is_file() else None)}
    on_path = (shutil.which("python"), shutil.which("mm-envs"))
    if all(on_path) and on_path != launchers["direct"]:
        launchers["on PATH"] = on_path
    for kind, (python, script) in launchers.items():
        entry = [script] if script else [python, "-m", "mm_envs"]
        cases = {
            "python -c 'import argparse'": [python, "-c", "import argparse"],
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
        print(f"{kind}: {python}, {entry[0]}")
        print(f"  {'command':32s} {'median [s]':>10s} {'range [s]':>15s} {'x floor':>8s}")
        for name, ts in times.items():
            med = statistics.median(ts)
            print(f"  {name:32s} {med:10.3f} {min(ts):7.3f}-{max(ts):.3f} {med / floor:8.1f}")


if __name__ == "__main__":
    main()
