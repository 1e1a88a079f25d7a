"""Speed figures of two git revisions, measured side by side in one run.

    python benchmarks/compare_revisions.py OLD_REV [NEW_REV] [--rounds 3] [--scripts bench_core.py bench_env.py]

Why side by side: the machines this project is benchmarked on (shared VMs) change speed by
up to 2x from hour to hour, so a figure measured today cannot be compared with one written
down yesterday (or even an hour ago). This script measures both revisions in the same run,
interleaved, so that both see the same machine:

* every revision given as a git rev gets a temporary ``git worktree add --detach``; the
  working tree (NEW_REV omitted, or the word ``WORKTREE``) is the repository as it is on
  disk, uncommitted changes included. Temporary worktrees are removed at the end, also on
  an error or Ctrl-C;
* a quick check subprocess per tree verifies that ``import mm_envs`` with
  ``PYTHONPATH=<tree>`` and ``cwd=<tree>`` resolves to that tree's own copy (the editable
  install of the main checkout must not shadow it); the run aborts otherwise;
* each tree runs each script once unmeasured (numba compiles into that tree's on-disk cache);
* then, for every round, each tree runs its OWN copy of each script (``<tree>/benchmarks/
  <script>``), in the order old, new, new, old, ... (alternating per round and per script,
  so that a slow drift of the machine does not favour one side);
* every figure printed by the scripts is parsed generically: a line ``LABEL: ...`` with
  numbers followed by units. A figure is keyed by its script, its label and the text around
  it (numbers masked), so the same line from old and new pair up even if the scripts' code
  changed; only the printed labels have to stay the same;
* a table per script: median of old and new, new/old, the change as ``+x% faster`` /
  ``-x% slower`` (throughput units such as steps/s or ``x real time``: higher is better;
  times such as s, ms, us: lower is better), and the min-max spread of each side. A ``~``
  marks a change inside the spread (the two ranges overlap).

Exit code: 0 when every run succeeded, 1 when some benchmark run failed (its figures are
missing from the table), 2 on a setup error (unknown revision, a tree importing the wrong
mm_envs copy, a missing script).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

WORKTREE = "WORKTREE"
DEFAULT_SCRIPTS = ("bench_core.py", "bench_env.py")

TIME_UNITS = {"ns": 1e-9, "us": 1e-6, "µs": 1e-6, "ms": 1e-3, "s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0}
SCALES = {"k": 1e3, "M": 1e6, "G": 1e9}

# a number: 1,234,567 or 12.5 or 1e-3; not part of a word (v0, B=64 are in labels anyway)
_NUM = r"(?<![\w.])[-+]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\d])"
# a number, an optional scale word (k, M, G standing alone) and an optional unit word
_FIGURE = re.compile(
    rf"(?P<num>{_NUM})(?:\s*(?P<scale>[kMG])(?=[\s,;)]|$))?(?P<unit>\s*[A-Za-zµ%][\w\-/%µ]*)?",
)
_LABELLED = re.compile(r"^(?P<label>[^:]*?\S)\s*:\s+(?P<rest>.*\d.*)$")
_COMPARISON = re.compile(r"(?:[<>]=?|==|≥|≤)\s*$")


class SetupError(RuntimeError):
    """A problem that makes the comparison meaningless (reported, exit code 2)."""


# --------------------------------------------------------------------------- parsing


@dataclass
class Figure:
    """One number with a unit on a labelled output line."""

    key: str  # label | text around the number, numbers masked (pairs old with new)
    value: float
    unit: str  # as printed, with the scale word ("M robot-evaluations/s")
    kind: str  # "rate" (higher is better), "time" (lower is better) or "count"


def unit_kind(unit: str) -> str:
    """'time', 'rate' or 'count' for a unit word (without its scale)."""
    u = unit.strip()
    if u in TIME_UNITS:
        return "time"
    if u == "x" or re.search(r"/(?:ns|us|µs|ms|s|sec|min|h)$", u):
        return "rate"
    return "count"


def parse_figures(text: str) -> tuple[list[Figure], list[str]]:
    """Every figure in a script's stdout, and the lines without figures (headers).

    A figure line is ``LABEL: rest`` (the label ends at the first colon followed by a
    space). ``rest`` is cut into segments at ``,``, ``;``, `` = `` and at an opening
    parenthesis that follows a speed figure in the same segment. In every segment, each
    number followed by a unit is a figure; a number without a unit (``1,234,567,`` or
    ``4.56 M in a compiled loop``) takes the unit of the next speed figure on the line, or
    else of the previous one. Numbers after a comparison (``goal >= 20,000``) are targets,
    not measurements, and are skipped. The figure's key is the label plus the segment
    text with the speed numbers masked as ``#`` (count numbers such as ``2 threads`` stay,
    they describe the figure).
    """
    figures: list[Figure] = []
    plain: list[str] = []
    for raw in text.splitlines():
        line = raw.rstrip()
        m = _LABELLED.match(line.strip())
        if not m:
            if line.strip():
                plain.append(line.strip())
            continue
        label = " ".join(m["label"].split())
        line_figs = _parse_rest(label, m["rest"])
        if line_figs:
            figures.extend(line_figs)
        else:
            plain.append(line.strip())
    return figures, plain


@dataclass
class _Tok:
    start: int
    end: int
    value: float
    scale: str
    unit: str  # base unit, "" when none
    kind: str  # rate/time/count/"" (unitless, to inherit)
    num_end: int = 0  # end of the number itself (masked as '#')


def _parse_rest(label: str, rest: str) -> list[Figure]:
    toks: list[_Tok] = []
    for m in _FIGURE.finditer(rest):
        if _COMPARISON.search(rest[: m.start()]):
            continue
        value = float(m["num"].replace(",", ""))
        scale = m["scale"] or ""
        unit = (m["unit"] or "").strip()
        kind = unit_kind(unit) if unit else ""
        end = m.end()
        if unit and kind == "count" and (scale or not unit[0].isalpha() or unit in {"in", "per", "at", "and", "of"}):
            # "4.56 M in a compiled loop": the word is text, not a unit
            end = m.end("scale") if scale else m.end("num")
            unit, kind = "", ""
        toks.append(_Tok(m.start(), end, value, scale, unit, kind, m.end("num")))
    if not toks:
        return []
    # unitless numbers take the unit of the next speed figure, else of the previous one
    speed = [t for t in toks if t.kind in ("rate", "time")]
    if not speed:
        return []
    kept: list[_Tok] = []
    for t in toks:
        if t.kind == "":
            donor = next((s for s in speed if s.start > t.start), None) or next(
                (s for s in reversed(speed) if s.start < t.start), None
            )
            t.unit, t.kind = donor.unit, donor.kind
        kept.append(t)
    # segments
    cuts: list[tuple[int, int]] = []  # (start, end) of separators
    seg_has_speed = False
    ti = 0
    i = 0
    while i < len(rest):
        while ti < len(kept) and kept[ti].end <= i:
            seg_has_speed |= kept[ti].kind in ("rate", "time")
            ti += 1
        if ti < len(kept) and kept[ti].start <= i < kept[ti].end:
            i = kept[ti].end
            continue
        ch = rest[i]
        if ch in ",;" or (ch == "(" and seg_has_speed):
            cuts.append((i, i + 1))
            seg_has_speed = False
        elif rest.startswith(" = ", i):
            cuts.append((i, i + 3))
            seg_has_speed = False
            i += 3
            continue
        i += 1
    bounds = [0] + [c[1] for c in cuts]
    ends = [c[0] for c in cuts] + [len(rest)]
    figs: list[Figure] = []
    used: set[str] = set()

    def unique(key: str) -> str:
        k, nth = key, 1
        while k in used:
            nth += 1
            k = f"{key} [{nth}]"
        used.add(k)
        return k

    for s0, s1 in zip(bounds, ends, strict=True):
        seg_toks = [t for t in kept if s0 <= t.start < s1]
        if not seg_toks:
            continue
        # mask the speed numbers of the segment; keep counts ("2 threads") as description
        masked = ""
        pos = s0
        for t in seg_toks:
            masked += rest[pos : t.start]
            masked += "#" if t.kind in ("rate", "time") else rest[t.start : t.num_end]
            pos = t.num_end
        masked += rest[pos:s1]
        text = " ".join(masked.replace("(", " ( ").replace(")", " ) ").split())
        text = text.replace("( ", "(").replace(" )", ")")
        text = _trim_parens(text)
        for t in seg_toks:
            unit = f"{t.scale} {t.unit}".strip()
            if t.kind == "count":
                # a count alone in its segment is a figure of its own ("1897 steps")
                if any(o.kind in ("rate", "time") for o in seg_toks):
                    continue
                seg_text = re.sub(_NUM, "#", text, count=1)
                figs.append(Figure(unique(f"{label} | {seg_text}"), t.value, unit, "count"))
                continue
            figs.append(Figure(unique(f"{label} | {text}"), t.value, unit, t.kind))
    return figs


def _trim_parens(text: str) -> str:
    """Drop unbalanced leading '(' / trailing ')' left over from cutting a line."""
    text = text.strip()
    while text.endswith(")") and text.count(")") > text.count("("):
        text = text[:-1].rstrip()
    while text.startswith("(") and text.count("(") > text.count(")"):
        text = text[1:].lstrip()
    return text


# --------------------------------------------------------------------------- trees


@dataclass
class Tree:
    """One side of the comparison: a checkout the scripts run in."""

    name: str  # "old" / "new"
    rev: str  # the revision as given, or WORKTREE
    path: Path
    desc: str  # commit and subject, for the header
    temporary: bool  # a worktree this script created (and removes)


def git(repo: Path, *args: str, check: bool = True) -> str:
    res = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if check and res.returncode != 0:
        raise SetupError(f"git {' '.join(args)} failed: {res.stderr.strip()}")
    return res.stdout.strip()


def make_tree(repo: Path, name: str, rev: str, created: list[Path]) -> Tree:
    if rev == WORKTREE:
        head = git(repo, "log", "-1", "--format=%h %s")
        dirty = len(git(repo, "status", "--porcelain").splitlines())
        return Tree(name, rev, repo, f"working tree (HEAD {head}; {dirty} uncommitted changes)", False)
    sha = git(repo, "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}", check=False)
    if not sha:
        raise SetupError(f"unknown revision {rev!r}")
    tmp = Path(tempfile.mkdtemp(prefix=f"mm-envs-compare-{name}-"))
    created.append(tmp)
    git(repo, "worktree", "add", "--detach", str(tmp), sha)
    return Tree(name, rev, tmp, git(repo, "log", "-1", "--format=%h %s", sha), True)


def remove_trees(repo: Path, created: list[Path]) -> None:
    for tmp in created:
        subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(tmp)], capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
    if created:
        subprocess.run(["git", "-C", str(repo), "worktree", "prune"], capture_output=True)


def tree_env(tree: Tree) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree.path)  # exactly the tree: no other copy ahead of it
    env.pop("PYTHONSAFEPATH", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def check_import(tree: Tree) -> str:
    """The mm_envs a script in this tree imports; raises SetupError if it is not the tree's."""
    if not (tree.path / "mm_envs").is_dir():
        raise SetupError(f"{tree.name} tree ({tree.path}) has no mm_envs/ package")
    code = "import mm_envs; print(mm_envs.__file__)"
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=tree.path, env=tree_env(tree), capture_output=True, text=True
    )
    if res.returncode != 0:
        raise SetupError(f"{tree.name} tree ({tree.path}): `import mm_envs` fails:\n{res.stderr.strip()}")
    got = Path(res.stdout.splitlines()[0]).resolve()
    want = (tree.path / "mm_envs").resolve()
    if not got.is_relative_to(want):
        raise SetupError(
            f"{tree.name} tree ({tree.path}) imports the wrong mm_envs: {got} (expected under {want}). "
            "Something ahead of PYTHONPATH on sys.path (an editable install's finder, a .pth file, "
            "a sitecustomize) shadows the tree's copy; the comparison would measure the same code twice."
        )
    return str(got)


# --------------------------------------------------------------------------- running


@dataclass
class Results:
    """Every measured value, per script, figure key and tree."""

    values: dict[str, dict[str, dict[str, list[float]]]] = field(default_factory=dict)
    units: dict[tuple[str, str], tuple[str, str]] = field(default_factory=dict)
    order: dict[str, list[str]] = field(default_factory=dict)
    headers: dict[tuple[str, str], list[str]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def add(self, script: str, tree: str, figures: list[Figure]) -> None:
        per = self.values.setdefault(script, {})
        order = self.order.setdefault(script, [])
        for f in figures:
            if f.key not in per:
                per[f.key] = {}
                order.append(f.key)
            per[f.key].setdefault(tree, []).append(f.value)
            self.units.setdefault((script, f.key), (f.unit, f.kind))


def supports_quick(script: Path) -> bool:
    """Whether the script has a ``--quick`` option (looked up in its source, never by running it)."""
    try:
        return '"--quick"' in script.read_text(encoding="utf-8")
    except OSError:
        return False


def run_script(tree: Tree, script: str, quick: bool, timeout: float) -> subprocess.CompletedProcess[str]:
    path = tree.path / "benchmarks" / script
    cmd = [sys.executable, str(path)]
    if quick and supports_quick(path):
        cmd.append("--quick")
    try:
        return subprocess.run(cmd, cwd=tree.path, env=tree_env(tree), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        out = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        return subprocess.CompletedProcess(cmd, -1, out, f"timed out after {timeout:g} s")


def measure(trees: list[Tree], scripts: list[str], args: argparse.Namespace, raw_dir: Path | None) -> Results:
    res = Results()
    if args.warmup:
        for tree in trees:
            for script in scripts:
                t = time.perf_counter()
                p = run_script(tree, script, quick=True, timeout=args.timeout)
                note = "" if p.returncode == 0 else f"  FAILED (exit {p.returncode}): {_tail(p.stderr)}"
                log(f"warm-up {tree.name:3s} {script}: {time.perf_counter() - t:5.1f} s{note}")
    old, new = trees
    for r in range(args.rounds):
        for i, script in enumerate(scripts):
            # old, new, new, old, ...: alternate per round and per script
            pair = (old, new) if (r + i) % 2 == 0 else (new, old)
            for tree in pair:
                t = time.perf_counter()
                p = run_script(tree, script, quick=args.quick, timeout=args.timeout)
                dt = time.perf_counter() - t
                if raw_dir is not None:
                    (raw_dir / f"round{r + 1}-{tree.name}-{Path(script).stem}.txt").write_text(
                        p.stdout + ("\n--- stderr ---\n" + p.stderr if p.stderr else ""), encoding="utf-8"
                    )
                figures, plain = parse_figures(p.stdout)
                if p.returncode != 0:
                    msg = f"round {r + 1}, {tree.name} {script}: exit {p.returncode}: {_tail(p.stderr)}"
                    res.failures.append(msg)
                    log("  FAILED " + msg)
                res.add(script, tree.name, figures)
                res.headers.setdefault((script, tree.name), plain)
                log(f"round {r + 1}/{args.rounds} {tree.name:3s} {script}: {dt:5.1f} s, {len(figures)} figures")
    return res


def _tail(text: str, lines: int = 6) -> str:
    rows = [ln for ln in text.strip().splitlines() if ln.strip()]
    return "\n    ".join(rows[-lines:]) if rows else "(no stderr)"


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- report


def fmt(v: float) -> str:
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.4g}"


def spread(vals: list[float]) -> str:
    return f"{fmt(min(vals))}-{fmt(max(vals))}" if len(vals) > 1 else fmt(vals[0])


def change(kind: str, old: float, new: float) -> str:
    """'+x% faster' / '-x% slower' from the medians, by the direction of the unit."""
    if old == 0 or new == 0:
        return "n/a"
    speedup = new / old if kind == "rate" else old / new
    pct = (speedup - 1.0) * 100.0
    return f"{pct:+.1f}% {'faster' if pct >= 0 else 'slower'}"


def report(res: Results, trees: list[Tree], scripts: list[str], counts: bool) -> None:
    old, new = trees
    print()
    print(f"old: {old.rev}  = {old.desc}  ({old.path})")
    print(f"new: {new.rev}  = {new.desc}  ({new.path})")
    for script in scripts:
        per = res.values.get(script, {})
        print()
        print(f"== {script}")
        for tree in trees:
            for h in res.headers.get((script, tree.name), [])[:3]:
                print(f"   {tree.name}: {h}")
        rows: list[list[str]] = []
        count_rows: list[list[str]] = []
        for key in res.order.get(script, []):
            unit, kind = res.units[(script, key)]
            o = per[key].get("old", [])
            n = per[key].get("new", [])
            mo = statistics.median(o) if o else None
            mn = statistics.median(n) if n else None
            if kind == "count":
                if counts:
                    count_rows.append(
                        [
                            key,
                            unit,
                            fmt(mo) if o else "-",
                            fmt(mn) if n else "-",
                            spread(o) if o else "-",
                            spread(n) if n else "-",
                        ]
                    )
                continue
            if o and n:
                ratio = f"{mn / mo:.3f}" if mo else "n/a"
                ch = change(kind, mo, mn)
                overlap = min(n) <= max(o) and min(o) <= max(n)
                if overlap and ch != "n/a":
                    ch += " ~"
            else:
                ratio, ch = "-", "only " + ("old" if o else "new")
            rows.append(
                [
                    key,
                    unit + (" (lower better)" if kind == "time" else ""),
                    fmt(mo) if o else "-",
                    fmt(mn) if n else "-",
                    ratio,
                    ch,
                    spread(o) if o else "-",
                    spread(n) if n else "-",
                ]
            )
        if not rows:
            print("   (no figures parsed)")
            continue
        _table(["figure", "unit", "old median", "new median", "new/old", "change", "old min-max", "new min-max"], rows)
        if count_rows:
            print()
            _table(["count", "unit", "old median", "new median", "old min-max", "new min-max"], count_rows)
    if res.failures:
        print()
        print("failed runs (their figures are missing):")
        for f in res.failures:
            print("  " + f)


def _table(head: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    right = {i for i, h in enumerate(head) if h not in ("figure", "count", "unit", "change")}

    def line(cells: list[str]) -> str:
        return "  ".join(
            c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    print(line(head).rstrip())
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(line(r).rstrip())


# --------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python benchmarks/compare_revisions.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("old_rev", metavar="OLD_REV", help="baseline git revision (commit, branch, tag, HEAD~1, ...)")
    ap.add_argument(
        "new_rev",
        metavar="NEW_REV",
        nargs="?",
        default=WORKTREE,
        help=f"revision to compare; {WORKTREE} (the default) is the working tree on disk, uncommitted changes included",
    )
    ap.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="measured runs of each script per tree; medians and spreads are over these (default: 3)",
    )
    ap.add_argument(
        "--scripts",
        nargs="+",
        default=list(DEFAULT_SCRIPTS),
        metavar="SCRIPT",
        help="benchmark scripts, as file names inside each tree's benchmarks/ directory (default: bench_core.py bench_env.py)",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="pass --quick to the scripts that have that option (bench_env.py: 1 s per measurement); "
        "the warm-up runs always use it where available",
    )
    ap.add_argument(
        "--no-warmup", dest="warmup", action="store_false", help="skip the unmeasured warm-up run per tree and script"
    )
    ap.add_argument(
        "--counts",
        action="store_true",
        help="also print a table of the non-speed numbers (steps, episodes, ...) found on the figure lines",
    )
    ap.add_argument("--raw", type=Path, metavar="DIR", help="save every measured run's stdout/stderr into DIR")
    ap.add_argument(
        "--timeout",
        type=float,
        default=1800.0,
        help="seconds after which one script run is abandoned (default: %(default)g)",
    )
    ap.add_argument(
        "--repo",
        type=Path,
        default=Path(__file__).resolve().parent.parent,
        help="the git repository (default: the one holding this script)",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.rounds < 1:
        build_parser().error("--rounds must be >= 1")
    # SIGTERM -> SystemExit, so that the worktrees are removed by the finally below
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    created: list[Path] = []
    try:
        repo = Path(git(args.repo, "rev-parse", "--show-toplevel"))
        trees = [make_tree(repo, "old", args.old_rev, created), make_tree(repo, "new", args.new_rev, created)]
        for tree in trees:
            missing = [s for s in args.scripts if not (tree.path / "benchmarks" / s).is_file()]
            if missing:
                raise SetupError(f"{tree.name} tree ({tree.rev}) has no benchmarks/{', benchmarks/'.join(missing)}")
            log(f"{tree.name}: {tree.rev} = {tree.desc}; imports {check_import(tree)}")
        raw_dir = None
        if args.raw is not None:
            raw_dir = args.raw.resolve()
            raw_dir.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        res = measure(trees, args.scripts, args, raw_dir)
        report(res, trees, args.scripts, args.counts)
        print(
            f"\n{args.rounds} round(s), {time.perf_counter() - t:.0f} s; '~': the min-max ranges overlap (within noise)"
        )
        return 1 if res.failures else 0
    except SetupError as e:
        log(f"error: {e}")
        return 2
    finally:
        remove_trees(args.repo, created)


if __name__ == "__main__":
    sys.exit(main())
