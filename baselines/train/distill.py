"""DAgger: per-bay specialists distilled into one shared policy (``--algo dagger`` of the sb3 backend).

    mm-envs train --algo dagger --env mm_parking_v1 --seed 0 --out runs/dagger_s0

A run has two stages, both set by ``baselines/hyperparams/dagger.yml``:

1. **The specialists (teachers).** Each suite named in ``teachers`` (a bundled scenario, or a
   subset of one: ``random4[mm2]``, robot mm2 of random4 alone in its bay) is trained as a
   single-robot residual SAC, ``mm-envs train --algo sac --env MMParkingRandom-v1 --scenario
   SUITE`` with the entry's ``specialist`` overrides (by default warm-started from the shipped
   policy trained on new layouts), a run of its own in ``OUT/specialists/SUITE/`` that keeps its
   best policy on validation starts of that same suite (suite seed 1). ``specialist_workers`` of
   them train at a time, each in a process of its own. A teacher given as a ``.zip`` path is
   taken as it is.
2. **DAgger** (Ross, Gordon and Bagnell 2011) on the multi-robot mix of ``env_kwargs.scenario``
   (the batched multi-agent env through :func:`mm_envs.rl.sb3.make_vec_env`, one slot per
   agent): in round r every live agent acts with its teacher's action with probability
   ``beta0 * beta_decay**r`` and with the student's otherwise; every visited observation is
   labelled with the deterministic action of the teacher of that agent's bay (robot i of
   scenario s: ``teachers[s][i]``, which reads the agent's own features, the first entries of
   its observation) and kept in an aggregated dataset (the newest ``buffer_size`` rows, dead
   slots left out); after each round the student, an SB3 SAC actor that also reads the
   neighbour blocks, takes ``gradient_steps`` Adam steps on the mean squared error between its
   deterministic action and the labels, over minibatches of ``batch_size``.

The student is validated every ``eval_every`` agent steps on ``eval_episodes`` starts of each
scenario of the mix (suite seed 1) and the best is kept (``OUT/best_model.zip``); with
``--checkpoint-every N`` the student after each round that passed a multiple of N agent steps is
``OUT/checkpoints/dagger_STEPS_steps.zip``. It is saved as
an SB3 SAC zip whose actor is the distilled network (its critics are untrained: the zip is a
policy to run, not a learner to continue), carrying what its actions mean (``mm_envs_meta``)
and the teachers it was distilled from (``distilled_from``). The wall-time limit
(``time_limit_s``) counts the whole run, specialists included; ``train_info.json`` records the
CPU time of both stages (``specialists_cpu_time_s``, ``total_cpu_time_s`` with them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policies import SB3Policy, read_checkpoint_meta
from baselines.train.common import (
    RUN_SETTINGS,
    RunInfo,
    TimeBudget,
    Validator,
    check_settings,
    checkpoint_metadata,
    contract_differences,
    load_entry,
    parse_policy_kwargs,
    save_model,
    scenario_robots,
    shipped_path,
)
from baselines.train.spec import EvalSpec, RunSpec
from mm_envs.core._extras import require
from mm_envs.core.domain import load_scenario
from mm_envs.envs.config import EnvConfig, same_option
from mm_envs.eval.policy import Policy
from mm_envs.eval.suites import suite_robots

torch = require("torch", "rl", "training with stable-baselines3")
_sb3 = require("stable_baselines3", "rl", "training with stable-baselines3")
_adapters = require("mm_envs.rl.sb3", "rl", "training with stable-baselines3")

__all__ = [
    "SETTINGS",
    "TeacherSet",
    "bay_turn",
    "bay_target",
    "slot_teachers",
    "specialist_spec",
    "teacher_actions",
    "train_dagger",
]

#: the keys of a ``dagger.yml`` entry
SETTINGS = (
    *RUN_SETTINGS,
    "teachers",
    "specialist",
    "specialist_workers",
    "beta0",
    "beta_decay",
    "round_steps",
    "buffer_size",
    "batch_size",
    "gradient_steps",
    "learning_rate",
)
#: the env id of the specialists (single-robot residual SAC on one bay)
SPECIALIST_ENV = "MMParkingRandom-v1"


def specialist_spec(spec: RunSpec, suite: str, overrides: dict[str, Any], out: Path) -> RunSpec:
    """The run that trains the specialist of ``suite`` for the DAgger run ``spec``.

    :param spec: the DAgger run (its seed, validation seed, ``--quick`` and torch threads carry over).
    :param suite: a bundled scenario or a subset of its robots (``random4[mm2]``).
    :param overrides: the entry's ``specialist`` settings: ``time_limit_s``, ``eval_every``,
        ``eval_episodes``, and SAC hyperparameters (``warm_start``, ...) for ``--hyperparams``.
    :param out: the specialist's output directory.
    """
    hp = dict(overrides)
    limits = {k: hp.pop(k) for k in ("time_limit_s", "eval_every", "eval_episodes") if k in hp}
    if spec.quick:  # a smoke run: the specialists' own quick settings
        limits = {}
    return RunSpec(
        backend="sb3",
        algo="sac",
        env=SPECIALIST_ENV,
        scenario=suite,
        residual=True,
        seed=spec.seed,
        quick=spec.quick,
        out=str(out),
        checkpoint_every=0,
        torch_threads=spec.torch_threads,
        time_limit_s=None if "time_limit_s" not in limits else float(limits["time_limit_s"]),
        eval=EvalSpec(
            every=None if "eval_every" not in limits else int(limits["eval_every"]),
            episodes=None if "eval_episodes" not in limits else int(limits["eval_episodes"]),
            seed=spec.eval.seed,
        ),
        progress=False,
        hyperparams=hp,
    )


def _suite_dir(suite: str) -> str:
    """A directory name for a suite: ``random4[mm2]`` -> ``random4_mm2``."""
    return suite.replace("[", "_").replace("]", "").replace(",", "_")


def _checkpoint(teacher: str) -> Path | None:
    """A teacher that is a checkpoint: a ``.zip`` path, or the name of a shipped one
    (``baselines/checkpoints/NAME.zip``); ``None`` for a suite (a specialist the run trains)."""
    return Path(teacher) if teacher.endswith(".zip") else shipped_path(teacher)


def _is_path(teacher: str) -> bool:
    return _checkpoint(teacher.split("@", 1)[0]) is not None


def _bay(teacher: str) -> str | None:
    """The suite whose bay a teacher drives: a suite's own; ``CHECKPOINT@SUITE``'s SUITE (a
    checkpoint trained on that bay, e.g. ``sac_residual_random4_mm1@random4[mm1]``); ``None`` for
    a bare checkpoint (driving the robot it is given as it is)."""
    if "@" in teacher:
        return teacher.split("@", 1)[1]
    return None if _is_path(teacher) else teacher


def _teacher_table(hp: dict[str, Any], scenarios: list[str], where: str) -> dict[str, list[str]]:
    """``teachers``, checked: one entry per scenario of the mix, one teacher per robot."""
    table = hp.get("teachers")
    if not isinstance(table, dict):
        raise ValueError(f"{where} teachers: a mapping of scenario -> one teacher per robot, got {table!r}")
    missing = [sc for sc in scenarios if sc not in table]
    if missing:
        raise ValueError(f"{where} teachers: no entry for the scenario {missing[0]!r} of the mix {scenarios}")
    out: dict[str, list[str]] = {}
    for sc in scenarios:
        names = table[sc]
        n = scenario_robots(sc)
        if not isinstance(names, (list, tuple)) or len(names) != n or not all(isinstance(t, str) for t in names):
            raise ValueError(
                f"{where} teachers.{sc}: one teacher (a suite, a checkpoint or CHECKPOINT@SUITE) per robot, {n} of them, got {names!r}"
            )
        for k, t in enumerate(names):
            if "@" in t and _checkpoint(t.split("@", 1)[0]) is None:
                raise ValueError(
                    f"{where} teachers.{sc}[{k}]: {t!r}: left of @ must be a checkpoint (a .zip or a shipped name)"
                )
            bay = _bay(t)
            if bay is None:
                continue
            try:
                base, robots = suite_robots(bay)
                kept = load_scenario(base).subset(robots).n_robots if robots is not None else scenario_robots(base)
            except (ValueError, FileNotFoundError) as exc:
                raise ValueError(f"{where} teachers.{sc}[{k}]: {t!r}: {exc}") from None
            if kept != 1:
                raise ValueError(f"{where} teachers.{sc}[{k}]: {t!r} has {kept} robots; a specialist drives one")
        out[sc] = list(names)
    return out


def slot_teachers(table: dict[str, list[Any]], scenarios: list[str], n_envs: int) -> list[Any]:
    """The teacher of every slot of the mix's ``VecEnv`` (:func:`mm_envs.rl.sb3.make_vec_env`):
    robot i of env b of scenario s is slot (the slots of the scenarios before s) + b * n_s + i.

    :param table: scenario -> the teacher of each of its robots.
    :param scenarios: the mix, in order.
    :param n_envs: envs of each scenario.
    """
    return [t for sc in scenarios for _ in range(n_envs) for t in table[sc]]


def train_specialists(spec: RunSpec, hp: dict[str, Any], suites: list[str], budget: TimeBudget) -> dict[str, Any]:
    """Train the specialist of every suite of ``suites`` (``specialist_workers`` at a time, each
    in its own process: ``python -m baselines.train``), and return their kept policies and CPU
    time. A specialist whose directory holds a finished run already (``train_info.json`` status
    ``done``, e.g. of an interrupted DAgger run continued) is kept as it is.

    :param spec: the DAgger run.
    :param hp: its hyperparameters (``specialist``, ``specialist_workers``).
    :param suites: the suites to train.
    :param budget: the run's time limit (refused to start a specialist past it).
    """
    root = Path(spec.out) / "specialists"
    root.mkdir(parents=True, exist_ok=True)
    overrides = dict(hp.get("specialist") or {})
    workers = int(hp.get("specialist_workers", 1))
    if workers < 1:
        raise ValueError(f"dagger.yml specialist_workers must be >= 1, got {workers}")
    todo, running, done = list(suites), [], {}
    while todo or running:
        while todo and len(running) < workers:
            suite = todo.pop(0)
            out = root / _suite_dir(suite)
            info = out / "train_info.json"
            if info.is_file() and json.loads(info.read_text()).get("status") == "done":
                done[suite] = out
                continue
            sub = specialist_spec(spec, suite, overrides, out)
            cmd = [sys.executable, "-m", "baselines.train", *sub.to_argv(), "--overwrite"]
            log = open(root / f"{_suite_dir(suite)}.log", "w")  # noqa: SIM115 - closed when it ends
            if spec.verbose:
                print(f"specialist {suite}: {' '.join(cmd[1:])}", flush=True)
            running.append((suite, out, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), log))
        time.sleep(1.0)
        for item in list(running):
            suite, out, proc, log = item
            if proc.poll() is None:
                continue
            running.remove(item)
            log.close()
            if proc.returncode != 0:
                for _, _, other, other_log in running:
                    other.kill()
                    other_log.close()
                tail = (root / f"{_suite_dir(suite)}.log").read_text().strip().splitlines()[-3:]
                raise ValueError(
                    f"dagger.yml teachers: the specialist of {suite} stopped (exit {proc.returncode}; "
                    f"{root / (_suite_dir(suite) + '.log')}): {' | '.join(tail)}"
                )
            done[suite] = out
    cpu = 0.0
    kept = {}
    for suite, out in done.items():
        record = json.loads((out / "train_info.json").read_text())
        cpu += float(record.get("total_cpu_time_s", 0.0))
        kept[suite] = out / "best_model.zip" if (out / "best_model.zip").is_file() else out / "model.zip"
    return {"paths": kept, "cpu_time_s": round(cpu, 1)}


def _load_teacher(path: Path, env_kwargs: dict[str, Any], own: int, where: str) -> Any:
    """A teacher's SAC model, checked against the student's env: the same policy contract but
    for the neighbour layout, and an observation of exactly the student's own features."""
    meta = read_checkpoint_meta(path)
    if meta is None:
        raise ValueError(f"{where} {str(path)!r}: the checkpoint carries no training metadata")
    if meta.algo not in (None, "sac"):
        raise ValueError(f"{where} {str(path)!r}: a {meta.algo.upper()} checkpoint; the teachers are SAC policies")
    differ = contract_differences(meta, env_kwargs, where)
    if differ:
        raise ValueError(f"{where} {str(path)!r}: its policy options differ from the student's ({'; '.join(differ)})")
    model = _sb3.SAC.load(str(path), device="cpu")
    if int(model.observation_space.shape[0]) != own:
        raise ValueError(
            f"{where} {str(path)!r}: it observes {model.observation_space.shape[0]} entries, the student's own "
            f"features are {own}"
        )
    return model


def _turned(p: np.ndarray, phi: float, centre: np.ndarray) -> np.ndarray:
    """Points (..., 2) turned by ``phi`` about ``centre``."""
    c, s = np.cos(phi), np.sin(phi)
    d = p - centre
    return centre + np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)


def _same_segments(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Whether two sets of segments (k, 4) are equal, each segment either way round."""
    if a.shape != b.shape:
        return False
    left = [tuple(x) for x in b]
    for seg in a:
        flipped = np.r_[seg[2:], seg[:2]]
        hit = next((j for j, o in enumerate(left) if min(np.abs(seg - o).max(), np.abs(flipped - o).max()) < tol), None)
        if hit is None:
            return False
        left.pop(hit)
    return True


def bay_turn(scenario: Any, robot: int, teacher: Any, where: str, tol: float = 1e-2) -> float:
    """The turn phi [rad] about the workspace centre that maps ``robot``'s bay in ``scenario``
    onto the bay of ``teacher`` (a one-robot scenario), so that the teacher drives the robot
    through :meth:`~mm_envs.envs.records.ObservationLayout.rotate_world`: 0 for the same bay
    (the rest of the layout may differ: random1 teaches robot mm1 of random2); otherwise the
    turn must map the whole fixed layout onto the teacher's (the walls, the discs, every bay
    line), as random4's four radial bays map onto each other by quarter turns.

    :param scenario: the student's scenario.
    :param robot: the robot's index in it.
    :param teacher: the teacher's one-robot scenario.
    :param where: the teacher's entry, for messages.
    :param tol: [m] the tolerance of the positions (the bundled files give them to 1 mm).
    :raises ValueError: when no turn maps the bay onto the teacher's, or the layout onto itself.
    """
    mine, theirs = scenario.robots[robot].target, teacher.robots[0].target
    phi = float(np.angle(np.exp(1j * (theirs.angles[0] - mine.angles[0]))))
    w, h = scenario.workspace.width, scenario.workspace.height
    centre = np.array([w / 2, h / 2])
    ok = (
        (w, h) == (teacher.workspace.width, teacher.workspace.height)
        and np.allclose(mine.angles[1:], theirs.angles[1:], atol=1e-9)
        and np.abs(_turned(np.asarray(mine.end_effector), phi, centre) - theirs.end_effector).max() < tol
    )
    if not ok:
        raise ValueError(
            f"{where}: its bay (target {theirs.end_effector}, {theirs.angles}) is not robot {robot}'s of "
            f"{scenario.name} ({mine.end_effector}, {mine.angles}) under any turn about the workspace centre"
        )
    if abs(phi) < 1e-9:
        return 0.0
    quarter = abs(abs(phi) - np.pi / 2) < 1e-9
    if not (quarter and w == h) and abs(abs(phi) - np.pi) > 1e-9:
        raise ValueError(
            f"{where}: a turn of {np.degrees(phi):.1f} deg does not map the {w} x {h} workspace onto itself"
        )

    def fixed(sc: Any) -> tuple[np.ndarray, np.ndarray]:
        discs = np.array([[*o.center, o.radius] for o in sc.obstacles]).reshape(-1, 3)
        segs = np.array([seg for r in sc.robots for seg in r.bay] + list(sc.extra_bay_lines)).reshape(-1, 4)
        return discs, segs

    (d1, s1), (d2, s2) = fixed(scenario), fixed(teacher)
    if d1.size:
        d1 = np.c_[_turned(d1[:, :2], phi, centre), d1[:, 2]]
    s1 = np.c_[_turned(s1[:, :2], phi, centre), _turned(s1[:, 2:], phi, centre)]
    discs_ok = d1.shape == d2.shape and all(np.abs(d2 - d).max(axis=1).min() < tol for d in d1)
    if not (discs_ok and _same_segments(s1, s2, tol)):
        raise ValueError(
            f"{where}: a turn of {np.degrees(phi):.0f} deg maps robot {robot}'s bay of {scenario.name} onto the "
            "teacher's, but not the rest of the layout (discs, bay lines) onto the teacher's"
        )
    return phi


def _turns(table: dict[str, list[str]], scenarios: list[str], where: str) -> dict[str, list[float]]:
    """The turn of every robot of the mix onto its teacher's bay (:func:`bay_turn`; 0 for a bare checkpoint)."""
    turns: dict[str, list[float]] = {}
    for sc in scenarios:
        scenario = load_scenario(sc)
        turns[sc] = []
        for i, t in enumerate(table[sc]):
            bay = _bay(t)
            if bay is None:
                turns[sc].append(0.0)
                continue
            base, robots = suite_robots(bay)
            teacher = load_scenario(base) if robots is None else load_scenario(base).subset(robots)
            turns[sc].append(bay_turn(scenario, i, teacher, f"{where} teachers.{sc}[{i}] {t!r}"))
    return turns


def teacher_actions(model: Any, layout: Any, obs: np.ndarray, phi: float) -> np.ndarray:
    """A teacher's deterministic actions (B, 4) in [-1, 1] (SAC's squashed space) for agents whose
    bay the turn ``phi`` maps onto the teacher's: it reads their own features, turned
    (:meth:`~mm_envs.envs.records.ObservationLayout.rotate_world`) unless ``phi`` is 0.

    :param model: the teacher's SAC model.
    :param layout: the agents' observation layout.
    :param obs: their observations (B, >= own_size).
    :param phi: the turn [rad].
    """
    x = layout.rotate_world(obs, phi) if phi else obs[:, : layout.own_size]
    with torch.no_grad():
        return model.policy.actor(torch.as_tensor(x), deterministic=True).numpy()


def bay_target(obs: np.ndarray, layout: Any, width: float, height: float) -> np.ndarray:
    """The target (p1, p2, p3) (B, 3) of each agent, read back from its own features: the heading
    th1 from ``pose``, p3 = th1 - (th1 - p3) from ``angle_errors``, and the target position as
    the end effector minus ``target_offset`` turned out of the target's frame.

    :param obs: observations (B, >= own_size).
    :param layout: their :class:`~mm_envs.envs.records.ObservationLayout`.
    :param width: the workspace's width [m].
    :param height: its height [m].
    """
    sl = layout.slices()
    pose, err, off = obs[:, sl["pose"]], obs[:, sl["angle_errors"]], obs[:, sl["target_offset"]]
    th1 = np.arctan2(pose[:, 3], pose[:, 2])
    p3 = th1 - np.arctan2(err[:, 0], err[:, 1])
    diag = np.hypot(width, height)
    ee = np.stack([(pose[:, 0] + 1) * width / 2, (pose[:, 1] + 1) * height / 2], axis=1)
    c, s = np.cos(p3), np.sin(p3)
    d = off * diag
    target = ee - np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1)
    return np.c_[target, np.angle(np.exp(1j * p3))]


class TeacherSet(Policy):
    """The teachers of a DAgger run as one policy, each agent driven by its bay's teacher (with
    the bay's turn): what the student is distilled from, so its ceiling on the suites. The bay of
    an agent is read from its observation (:func:`bay_target`) and matched to the bays of the
    table's scenarios (within 0.3 m and 0.1 rad); an agent on no known bay is refused.

        mm-envs benchmark baselines.train.distill:TeacherSet   # dagger.yml's default teachers

    :param teachers: scenario -> one teacher per robot (``dagger.yml``'s ``teachers``: checkpoints
        or ``CHECKPOINT@SUITE``; a suite needs its run, :meth:`from_run`); default the YAML's.
    :param name: label.
    """

    action_mode = "residual"

    def __init__(self, teachers: dict[str, list[str]] | None = None, name: str = "teachers") -> None:
        if teachers is None:
            teachers = load_entry("dagger.yml", "mm_parking_v1", "env")["residual_overrides"]["teachers"]
        self._build(dict(teachers), {}, name)

    @classmethod
    def from_run(cls, run_dir: str | Path, name: str = "teachers") -> TeacherSet:
        """The teachers of a finished DAgger run (its ``train_info.json``: the table and the
        specialists it trained).

        :param run_dir: the run's output directory.
        :param name: label.
        """
        info = json.loads((Path(run_dir) / "train_info.json").read_text())
        self = cls.__new__(cls)
        self._build(info["teachers"], {t: Path(p) for t, p in info["specialists"].items()}, name)
        return self

    def _build(self, table: dict[str, list[str]], trained: dict[str, Path], name: str) -> None:
        scenarios = list(table)
        table = _teacher_table({"teachers": table}, scenarios, "teachers")
        turns = _turns(table, scenarios, "teachers")
        self.name = name
        self.bays: list[tuple[np.ndarray, str, float]] = []  # (p1, p2, p3), teacher, turn
        self.models: dict[str, Any] = {}
        contract = None
        for sc in scenarios:
            scenario = load_scenario(sc)
            self.width, self.height = scenario.workspace.width, scenario.workspace.height
            for i, t in enumerate(table[sc]):
                tg = scenario.robots[i].target
                self.bays.append((np.array([*tg.end_effector, tg.angles[0]]), t, turns[sc][i]))
                if t not in self.models:
                    path = _checkpoint(t.split("@", 1)[0]) or trained.get(t)
                    if path is None:
                        raise ValueError(f"teachers: {t!r} is a specialist of a run; use TeacherSet.from_run(RUN_DIR)")
                    pol = SB3Policy(path)
                    self.models[t] = pol.model
                    if contract is None:
                        contract = pol.env_kwargs
                    elif any(not same_option(contract[k], pol.env_kwargs[k]) for k in contract):
                        raise ValueError(f"teachers: {t!r} has other policy options than the first teacher")
        self.env_kwargs = dict(contract or {})
        self.layout = EnvConfig(action_mode="residual", **self.env_kwargs).observation_layout(1)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        tg = bay_target(obs, self.layout, self.width, self.height)
        keys = np.array([b[0] for b in self.bays])
        dist = np.linalg.norm(tg[:, None, :2] - keys[None, :, :2], axis=2)
        dang = np.abs(np.angle(np.exp(1j * (tg[:, None, 2] - keys[None, :, 2]))))
        which = np.argmin(dist + 10 * dang, axis=1)
        rows = np.arange(len(obs))
        bad = (dist[rows, which] > 0.3) | (dang[rows, which] > 0.1)
        if bad.any():
            raise ValueError(
                f"{self.name}: an agent's target {tg[bad][0].round(3).tolist()} is no bay of the teachers'"
            )
        act = np.zeros((len(obs), 4), dtype=np.float32)
        for k in np.unique(which):
            idx = np.flatnonzero(which == k)
            _, t, phi = self.bays[k]
            act[idx] = teacher_actions(self.models[t], self.layout, obs[idx], phi)
        return act


def train_dagger(spec: RunSpec, hp: dict[str, Any], env_kwargs: dict[str, Any], t_start: float) -> Path:
    """Run both stages of a DAgger run; returns ``OUT/model.zip``.

    :param spec: the resolved run (``env`` ``mm_parking_v1``, its limits resolved).
    :param hp: the ``dagger.yml`` entry with the run's overrides.
    :param env_kwargs: the student's env keywords (``scenario``: the mix).
    :param t_start: the run's start (``time.time()``).
    """
    where = f"dagger.yml {spec.env}"
    check_settings(hp, SETTINGS, f"{where} (or --hyperparams)")
    scenarios = env_kwargs.get("scenario")
    scenarios = [str(s) for s in (scenarios if isinstance(scenarios, (list, tuple)) else [scenarios])]
    table = _teacher_table(hp, scenarios, where)
    turns = _turns(table, scenarios, where)  # checked before any specialist trains
    layout = EnvConfig.from_kwargs(
        where, **{k: v for k, v in env_kwargs.items() if k != "scenario"}
    ).observation_layout(1)
    out = Path(spec.out)
    budget = TimeBudget(spec.time_limit_s, t_start)
    suites = list(dict.fromkeys(t for names in table.values() for t in names if not _is_path(t)))
    info = RunInfo(
        spec,
        env_id=spec.env,
        residual=True,
        n_envs=spec.n_envs,
        env_kwargs=env_kwargs,
        hyperparams={k: v for k, v in hp.items() if k != "env_kwargs"},
        hyperparam_overrides=spec.hyperparams,
        torch_threads=spec.torch_threads,
        teachers=table,
        teacher_turns_deg={sc: [round(float(np.degrees(p)), 3) for p in v] for sc, v in turns.items()},
    )
    stage1 = train_specialists(spec, hp, suites, budget)
    paths = {t: _checkpoint(t.split("@", 1)[0]) or stage1["paths"][t] for names in table.values() for t in names}
    info.data["specialists"] = {t: str(p) for t, p in paths.items()}
    info.data["specialists_cpu_time_s"] = stage1["cpu_time_s"]
    info.write()

    torch.set_num_threads(spec.torch_threads)
    own = layout.own_size
    teachers = {t: _load_teacher(p, env_kwargs, own, f"{where} teacher {t}") for t, p in paths.items()}
    venv = _adapters.make_vec_env("mm_parking_v1", n_envs=spec.n_envs, seed=spec.seed, **env_kwargs)
    # the slots of each (teacher, turn): one forward pass of that teacher per step
    keys = list(
        zip(slot_teachers(table, scenarios, spec.n_envs), slot_teachers(turns, scenarios, spec.n_envs), strict=True)
    )
    assert len(keys) == venv.num_envs
    groups = [(t, phi, np.array([j for j, k in enumerate(keys) if k == (t, phi)])) for t, phi in dict.fromkeys(keys)]

    model = _sb3.SAC(
        "MlpPolicy",
        venv,
        seed=spec.seed,
        verbose=0,
        device="cpu",
        buffer_size=1,  # the student learns from its own dataset below, not from SAC's replay
        learning_starts=0,
        policy_kwargs=parse_policy_kwargs(hp.get("policy_kwargs"), torch.nn),
    )
    actor = model.policy.actor
    optim = torch.optim.Adam(actor.parameters(), lr=float(hp.get("learning_rate", 1e-3)))
    meta = checkpoint_metadata("sb3", "sac", spec.env, env_kwargs, distilled_from={"algo": "dagger", "teachers": table})
    model.mm_envs_meta = meta
    validator = Validator(spec, scenarios, t_start)

    cap, batch = int(hp.get("buffer_size", 2_000_000)), int(hp.get("batch_size", 1024))
    round_steps, grad_steps = int(hp.get("round_steps", 200_000)), int(hp.get("gradient_steps", 500))
    beta0, decay = float(hp.get("beta0", 1.0)), float(hp.get("beta_decay", 0.5))
    obs_dim = int(venv.observation_space.shape[0])
    data_obs = np.zeros((cap, obs_dim), dtype=np.float32)
    data_act = np.zeros((cap, 4), dtype=np.float32)
    size = head = 0
    rng = np.random.default_rng(spec.seed)
    steps, rounds, losses, shares, parked_share = 0, 0, [], [], []
    obs = venv.reset()

    def labels(o: np.ndarray) -> np.ndarray:
        """The teachers' deterministic actions in [-1, 1] (SAC's squashed space), slot by slot."""
        a = np.zeros((o.shape[0], 4), dtype=np.float32)
        for t, phi, idx in groups:
            a[idx] = teacher_actions(teachers[t], layout, o[idx], phi)
        return a

    def student(o: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return actor(torch.as_tensor(o), deterministic=True).numpy()

    def validate() -> None:
        pol = SB3Policy.from_model(model, meta, name=f"{steps}_steps")
        validator.validate(
            pol, steps, {"timesteps": steps, "rounds": rounds}, lambda: save_model(model, out / "best_model.zip")
        )

    stopped = False
    while steps < spec.total_steps and not stopped:
        beta = beta0 * decay**rounds
        collected, taught, seen, ended, parked = 0, 0, 0, 0, 0
        while collected < round_steps and steps < spec.total_steps:
            live = venv.live
            target = labels(obs)
            mine = student(obs)
            use_teacher = rng.random(venv.num_envs) < beta
            act = np.where(use_teacher[:, None], target, mine)
            rows = np.flatnonzero(live)
            k = rows.size
            at = (head + np.arange(k)) % cap
            data_obs[at], data_act[at] = obs[rows], target[rows]
            head, size = (head + k) % cap, min(cap, size + k)
            taught, seen = taught + int(use_teacher[rows].sum()), seen + k
            obs, _, dones, infos = venv.step(model.policy.unscale_action(act))
            for j in np.flatnonzero(dones):  # an agent's episode ended: parked, or not
                if "episode" in infos[j]:
                    ended, parked = ended + 1, parked + bool(infos[j].get("is_success", False))
            steps += venv.num_envs
            collected += venv.num_envs
            if validator.due(steps):
                validate()
            if budget.limit_s > 0 and time.time() - t_start >= budget.limit_s:
                budget.stopped = stopped = True
                break
        if stopped:
            break
        rounds += 1
        shares.append(taught / max(seen, 1))
        parked_share.append(parked / max(ended, 1))
        x_all, y_all = torch.as_tensor(data_obs[:size]), torch.as_tensor(data_act[:size])
        for _ in range(grad_steps):
            idx = torch.as_tensor(rng.integers(0, size, size=batch))
            mean, _, _ = actor.get_action_dist_params(x_all[idx])
            loss = torch.mean((torch.tanh(mean) - y_all[idx]) ** 2)
            optim.zero_grad()
            loss.backward()
            optim.step()
        losses.append(float(loss.detach()))
        if spec.checkpoint_every > 0 and steps // spec.checkpoint_every > (steps - collected) // spec.checkpoint_every:
            (out / "checkpoints").mkdir(exist_ok=True)  # the student after a round that passed a multiple
            save_model(model, out / "checkpoints" / f"dagger_{steps}_steps.zip")
        if spec.verbose:
            print(
                f"round {rounds}: {steps} agent steps, beta {beta:.3f}, robots parked {parked_share[-1]:.2f}, "
                f"{size} rows, loss {losses[-1]:.4f}",
                flush=True,
            )
    if validator.every > 0 and (not validator.evaluations or validator.evaluations[-1]["timesteps"] != steps):
        validate()  # the last student is validated too, so the run keeps the best of all
    path = save_model(model, out / "model.zip")
    venv.close()
    children = os.times()
    info.finish(
        validator,
        budget,
        "total timesteps",
        total_timesteps=steps,
        rounds=rounds,
        dataset_rows=size,
        loss_per_round=[round(v, 5) for v in losses],
        teacher_share_per_round=[round(v, 3) for v in shares],
        # the robots that parked among those whose episode ended in each round (the mixed policy's)
        robots_parked_per_round=[round(v, 3) for v in parked_share],
        wall_time_s=round(time.time() - t_start, 1),
    )
    info.data["total_cpu_time_s"] = round(
        info.data["total_cpu_time_s"] + children.children_user + children.children_system, 1
    )  # the specialists' processes too: the run's budget on a shared machine
    info.write()
    return path
