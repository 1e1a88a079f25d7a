"""``python -m mm_envs``: the command-line interface (see :mod:`mm_envs.cli`)."""

import sys

from .cli import main

sys.exit(main())
