"""Training: one :class:`~baselines.train.spec.RunSpec`, three backends (also ``mm-envs train``).

    python -m baselines.train --algo sac --env MMParkingRandom-v1 --residual --seed 0 --out runs/sac
    python -m baselines.train --backend benchmarl --algo masac --scenario random2 --out runs/masac
    python -m baselines.train --backend rllib --algo ppo --num-env-runners 2 --out runs/rllib_ppo
    python -m baselines.train --from runs/sac --out runs/sac_again   # repeat a run from its run_spec.json

:data:`BACKENDS` maps each backend's name to its class, imported only when a run of that
backend starts (:func:`get_backend`): ``sb3`` (:mod:`baselines.train.sb3`, PPO or SAC, one
shared policy for the multi-agent env), ``benchmarl`` (:mod:`baselines.train.benchmarl`, MASAC
or MAPPO with a centralised critic) and ``rllib`` (:mod:`baselines.train.rllib`, PPO, APPO or
SAC on Ray). What they share (hyperparameter files, validation and best-model selection, the
wall-time limit, the run's records) is :mod:`baselines.train.common`.

Every run writes ``OUT/run_spec.json`` (its resolved spec, every default spelled out),
``OUT/train_info.json`` (the command that repeats it, the settings, the figures),
``OUT/evaluations.json`` when it validates, and its policies (the backend's ``artifacts``).

Importing this package (and :mod:`baselines.train.spec`, :mod:`baselines.train.cli`) imports
the standard library only.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from baselines.rundir import prepare_out
from baselines.train.spec import ALGOS, RUN_SPEC, EvalSpec, RunSpec

__all__ = ["BACKENDS", "RUN_ARTEFACTS", "EvalSpec", "RunSpec", "get_backend", "train"]

#: backend name -> ``module:class``, imported when a run of that backend starts
BACKENDS: dict[str, str] = {
    "sb3": "baselines.train.sb3:Sb3Backend",
    "benchmarl": "baselines.train.benchmarl:BenchmarlBackend",
    "rllib": "baselines.train.rllib:RllibBackend",
}
assert set(BACKENDS) == set(ALGOS), "every backend of the registry declares its algorithms in spec.ALGOS"


def get_backend(name: str) -> Any:
    """The backend ``name`` of :data:`BACKENDS` (its module imported now).

    :param name: ``sb3``, ``benchmarl`` or ``rllib``.
    :return: an instance of its class, a :class:`baselines.train.common.Backend`.
    """
    if name not in BACKENDS:
        raise ValueError(f"backend (--backend): {name!r} is not one of {list(BACKENDS)}")
    module, _, cls = BACKENDS[name].partition(":")
    return getattr(importlib.import_module(module), cls)()


#: what a run of any backend writes into its directory (run_spec.json, train_info.json mark a run)
RUN_ARTEFACTS = (
    RUN_SPEC,
    "train_info.json",
    "evaluations.json",
    "progress.csv",
    "model.zip",
    "best_model.zip",
    "policy.pt",
    "best_policy.pt",
    "policy",
    "best_policy",
    "checkpoint",
    "checkpoints",
    "tb",
    "benchmarl",
    "specialists",
)


def train(spec: RunSpec, overwrite: bool = False) -> Path:
    """Run ``spec`` with its backend; returns the path of the last policy.

    A directory that holds a run already is refused before anything is written, unless the
    run continues it (``spec.resume``: its validation history, and so its best model, carry
    on) or ``overwrite`` says to replace it (the old run's files are removed first).

    :param spec: the run.
    :param overwrite: replace a run that ``spec.out`` holds already (``--overwrite``).
    """
    spec = spec.quick_run()  # --quick: its overrides, recorded in the run's spec
    out = Path(spec.out)
    if spec.resume is None or overwrite:
        prepare_out(out, RUN_ARTEFACTS, overwrite, "a training run")
    return get_backend(spec.backend).train(spec)
