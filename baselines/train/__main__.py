"""``python -m baselines.train ...``: the same flags as ``mm-envs train``."""

from __future__ import annotations

import argparse
import sys

from baselines.train import __doc__ as _doc
from baselines.train.cli import add_arguments, run

parser = argparse.ArgumentParser(prog="python -m baselines.train", description=(_doc or "").split("\n\n")[0])
add_arguments(parser)
sys.exit(run(parser.parse_args()))
