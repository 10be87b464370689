"""Mutation strength of the controller tests and the scenario files (cosmic-ray).

    ./run pip install -e '.[mutation]'                      # once: cosmic-ray, a dev extra
    ./run python benchmarks/mutation.py --workers 2 --json out/mutation.json   # every mutant
    ./run python benchmarks/mutation.py --sample-total 90 --seed 16 --json out/mutation.json
    ./run python benchmarks/mutation.py --rerun out/mutation.json --tests NEW_TEST_FILES...

What it mutates, in a scratch copy of the committed tree (``git archive HEAD``; the checkout is
never touched):

- ``controller/guards.py``, ``controller/faults.py`` and the supervisor's modules with
  cosmic-ray's operators, restricted to the single-point faults an engineer makes: a comparison
  flipped or its boundary moved (``<`` to ``<=`` or ``>=``), a ``not`` added or dropped, ``and``
  for ``or`` and back, ``True`` for ``False`` and back, a number changed (cosmic-ray's number
  replacer: +/- 1);
- the transition table (``controller/machine.py``, ``TRANSITIONS``) with operators of its
  own, since a table is data to cosmic-ray: two rows that share a source swapped (priority),
  one guard condition dropped from a row.

Each mutant runs the behaviour tests listed in ``TESTS`` (below; ``-x``; the files that import
the mutated module first, then the others; ``test_controller_scenarios.py`` runs every scenario
file of ``examples/scenarios``; the stateful test in its dev profile), not the README-chart or
law-table checks, which do not count, nor the closed-loop bench tests. A mutant is *killed* when
a test fails, *survived* when all pass, *incompetent* when the mutated code cannot even be
imported or the run times out (counted apart, as cosmic-ray does). Survivors listed in
``EQUIVALENT`` (below, with the reason) are equivalent: no behaviour can tell them apart. The
figure: killed / (killed + survived - equivalent).
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import math
import os
import queue
import random
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COPY = ["controller", "calibrations", "tests/controller_tests", "examples", "benchmarks", "docs"]
COPY_FILES = ["pyproject.toml", "README.md"]
# the supervisor is split into its parts (issue 18): the mode loop and each part it calls
MODULES = [
    "controller/guards.py",
    "controller/faults.py",
    "controller/supervisor.py",
    "controller/sequencer.py",
    "controller/synchronisers.py",
    "controller/control_laws.py",
    "controller/launch.py",
    "controller/output_guards.py",
    "controller/shifting.py",
    "controller/starter.py",
    "controller/fault_policy.py",
    "controller/hill_hold.py",
]
TABLE = "controller/machine.py"
# cosmic-ray operators kept: the single-point faults an engineer makes (see the docstring)
KEEP = re.compile(
    r"core/(ReplaceComparisonOperator_(Lt_LtE|LtE_Lt|Gt_GtE|GtE_Gt|Lt_GtE|GtE_Lt|Gt_LtE|LtE_Gt)"
    r"|AddNot|ReplaceUnaryOperator_Delete_Not|ReplaceAndWithOr|ReplaceOrWithAnd"
    r"|ReplaceTrueWithFalse|ReplaceFalseWithTrue|NumberReplacer)$"
)
# The fastest killers first, with -x (after the files that import the mutated module): a killed
# mutant costs the tests up to the first failure, a survivor the whole list. The closed-loop bench
# tests are not run (they killed none of the survivors of the hand-run campaign); the README
# chart and law-table checks do not count.
TESTS = [
    "tests/controller_tests/test_output_guards.py",
    "tests/controller_tests/test_guard_edges.py",
    "tests/controller_tests/test_control_laws_balance.py",
    "tests/controller_tests/test_standstill_policy.py",
    "tests/controller_tests/test_engine_drive_restart.py",
    "tests/controller_tests/test_hill_hold.py",
    "tests/controller_tests/test_launch_clutch.py",
    "tests/controller_tests/test_fault_policy_counts.py",
    "tests/controller_tests/test_synchronisers.py",
    "tests/controller_tests/test_key_on_sequence.py",
    "tests/controller_tests/test_release_timeout.py",
    "tests/controller_tests/test_fault_ranges.py",
    "tests/controller_tests/test_fault_reaction.py",
    "tests/controller_tests/test_no_false_faults_rules.py",
    "tests/controller_tests/test_shift_unloading.py",
    "tests/controller_tests/test_controller_edges.py",
    "tests/controller_tests/test_controller_scenarios.py",
    "tests/controller_tests/test_controller_units.py",
    "tests/controller_tests/test_controller_calibration.py",
    "tests/controller_tests/test_scenario_file.py",
    "tests/controller_tests/test_controller_stateful.py",
]
TEST_COMMAND = f"{sys.executable} -m pytest -x -q -p no:cacheprovider " + " ".join(TESTS)
# the stateful test in its quicker profile (30 examples x 30 steps, derandomized)
TEST_ENV = {"HHB_HYPOTHESIS_PROFILE": "hhb-controller-dev"}
# (module, operator, enclosing definition, the mutated line's text stripped) -> why no behaviour
# can tell the mutant apart
EQUIVALENT: dict[tuple[str, str, str, str], str] = {
    ("controller/faults.py", "core/NumberReplacer", "__init__", "self._frozen_v = 0"): (
        "the first step has no previous speed (pv is None) and sets the counter to 0 before "
        "it is read: its initial value is never used"
    ),
    ("controller/faults.py", "core/NumberReplacer", "__init__", "self._frozen_p = 0"): (
        "as _frozen_v: overwritten on the first step before it is read"
    ),
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_GtE_Gt",
        "step",
        "n_frozen = self._frozen_v if self._frozen_v >= self._frozen_p else self._frozen_p",
    ): "the larger of two counters: when they are equal either branch gives the same value",
    (
        "controller/control_laws.py",
        "core/ReplaceFalseWithTrue",
        "__init__",
        "self.engine_wanted = False",
    ): ("StandstillPolicy.decide sets engine_wanted on every tick before anything reads it"),
    **{
        ("controller/faults.py", "core/NumberReplacer", "", line): (
            "a valid bound moved inwards by 1 where it equals the nominal bound: a value is "
            "checked against the nominal range first and passed on when inside it, so the "
            "valid bound is only ever compared with values already outside the nominal one "
            "(the outward move, and every other number of the row, are killed by "
            "test_fault_ranges)"
        )
        for line in (
            '("c0_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("c1_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("c2_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("accumulator_pressure_pa", -0.2e6, 45.0e6, 0.0, 45.0e6, 0.0),',
            '("pm_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),',
            '("ring_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),',
            '("carrier_speed_radps", -50.0, 320.0, -50.0, 320.0, 0.0),',
            '("accumulator_gas_temperature_k", 200.0, 450.0, 200.0, 450.0, 300.0),',
            '("engine_speed_radps", -20.0, 320.0, 0.0, 320.0, 0.0),',
            '("vehicle_speed_mps", -0.5, 40.0, 0.0, 40.0, 0.0),',
        )
    },
    (
        "controller/control_laws.py",
        "core/ReplaceFalseWithTrue",
        "decide",
        "hydraulics_inhibited: bool = False,",
    ): (
        "the default of StandstillPolicy.decide: the supervisor, its only caller in the "
        "controller, always passes the fault policy's value"
    ),
    **{
        ("controller/sequencer.py", "core/NumberReplacer", "reset", line): (
            "ClutchSequencer.reset's lock-wait / back-off counters: they count only for "
            "clutches a mode wants ON, OFF (the mode reset leaves the controller in) wants none, "
            "and every transition out of it calls on_mode_change, which zeroes them first"
        )
        for line in ("self.wait = [0, 0, 0]", "self.backoff = [0, 0, 0]")
    },
    (
        "controller/faults.py",
        "core/NumberReplacer",
        "__init__",
        "self.n = 0  # samples in the window (0: no window)",
    ): (
        "_FrozenWindow's initial count: a monitor's first step has no previous sample (pv, pp "
        "None), so it calls stop(), which sets n = 0 before any sample is taken"
    ),
    **{
        (
            "controller/faults.py",
            "core/NumberReplacer",
            where,
            "overspeed = (wpm if wpm >= 0.0 else -wpm) > c.pm_overspeed_radps",
        ): (
            "the P/M speed's magnitude with the sign test moved to +-1: only speeds within "
            "1 rad/s of zero change, and they stay far below any over-speed limit the "
            "calibration allows (500 rpm and up)"
        )
        for where in ("step", "_check_limits")  # before and after issue 18's split
    },
    **{
        ("controller/output_guards.py", op, where, line): (
            "a clamp's boundary moved (<= to <, >= to >): at the bound itself both branches "
            "give the bound (NaN still goes to the lower bound)"
        )
        for op in (
            "core/ReplaceComparisonOperator_LtE_Lt",
            "core/ReplaceComparisonOperator_GtE_Gt",
        )
        for where, line in (
            ("clamp", "if x >= lo:"),
            ("clamp", "return x if x <= hi else hi"),
            ("guard_outputs", "x = (x if x <= 1.0 else 1.0) if x >= -1.0 else -1.0"),
            (
                "guard_outputs",
                "throttle = (throttle if throttle <= 1.0 else 1.0) if throttle >= 0.0 else 0.0",
            ),
            (
                "guard_outputs",
                "friction = (friction if friction <= fmax else fmax) if friction >= 0.0 else 0.0",
            ),
            ("guard_outputs", "c0 = cmd[0] = (c0 if c0 <= 1.0 else 1.0) if c0 >= 0.0 else 0.0"),
            ("guard_outputs", "c1 = cmd[1] = (c1 if c1 <= 1.0 else 1.0) if c1 >= 0.0 else 0.0"),
            ("guard_outputs", "c2 = cmd[2] = (c2 if c2 <= 1.0 else 1.0) if c2 >= 0.0 else 0.0"),
        )
    },
    ("controller/sequencer.py", "core/NumberReplacer", "reset", "self.prev = [0.0, 0.0, 0.0]"): (
        "one initial command moved to -1.0 (the +1.0 moves are killed by "
        "test_key_on_sequence): every use of prev asks whether it is > 0.0 (same as 0.0), "
        "and the interlock's == 0.0 only matters in a tick that releases a clutch, which the "
        "first tick cannot (nothing is applied before it); the output guards overwrite prev "
        "at the end of that tick"
    ),
    **{
        ("controller/sequencer.py", "core/NumberReplacer", where, "cmd[i] = 1.0"): (
            "a clutch commanded 2.0 instead of 1.0 (the 0.0 move is killed: it never engages): "
            "the output guards clamp every capacity into [0, 1] before it leaves the "
            "controller, and nothing in between asks more than whether it is > 0.0"
        )
        for where in ("step", "_release", "_engage")  # before and after issue 18's split
    },
    (TABLE, "table/SwapRows", "", "hydraulic_restart <-> engine_launch"): (
        "hydraulic_restart needs the engine stopped, engine_launch needs it running: they never "
        "hold together, so their order cannot matter"
    ),
}


@dataclass
class Mutant:
    module: str
    operator: str
    occurrence: int
    line: int
    text: str  # the source line mutated
    where: str = ""  # the enclosing definition (cosmic-ray's definition_name)
    outcome: str = ""  # killed, survived, incompetent
    equivalent: str = ""  # the reason, when listed in EQUIVALENT
    seconds: float = 0.0


def _scratch(rev: str = "HEAD") -> Path:
    """A copy of the committed tree (``rev``) in a temporary folder."""
    tmp = Path(tempfile.mkdtemp(prefix="hhb-mutation-"))
    archive = subprocess.run(
        ["git", "archive", rev, *COPY, *COPY_FILES], cwd=ROOT, capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive.stdout, check=True)
    return tmp


def _cosmic_ray(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("cosmic-ray")
    return subprocess.run([str(exe), *args], cwd=cwd, capture_output=True, text=True)


def cosmic_ray_mutants(work: Path, module: str) -> list[Mutant]:
    """The kept mutants cosmic-ray generates for one module."""
    cfg = work / "cr.toml"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{module}"\n'
        "timeout = 300.0\n"
        "excluded-modules = []\n"
        f"test-command = {json.dumps(TEST_COMMAND)}\n"
        '[cosmic-ray.distributor]\nname = "local"\n',
        encoding="utf-8",
    )
    session = work / "session.sqlite"
    session.unlink(missing_ok=True)
    init = _cosmic_ray("init", str(cfg), str(session), cwd=work)
    if init.returncode != 0:
        raise SystemExit(f"cosmic-ray init failed:\n{init.stderr}")
    dump = _cosmic_ray("dump", str(session), cwd=work)
    lines = (work / module).read_text(encoding="utf-8").splitlines()
    out = []
    for row in dump.stdout.splitlines():
        job, _ = json.loads(row)
        for m in job["mutations"]:
            if KEEP.match(m["operator_name"]):
                line = m["start_pos"][0]
                out.append(
                    Mutant(
                        module,
                        m["operator_name"],
                        m["occurrence"],
                        line,
                        lines[line - 1].strip(),
                        str(m.get("definition_name") or ""),
                    )
                )
    return sorted(out, key=lambda m: (m.line, m.operator, m.occurrence))


def _table_rows(source: str) -> tuple[ast.List, list[ast.Dict]]:
    tree = ast.parse(source)
    for node in tree.body:
        if isinstance(node, ast.AnnAssign | ast.Assign):
            target = node.target if isinstance(node, ast.AnnAssign) else node.targets[0]
            if isinstance(target, ast.Name) and target.id == "TRANSITIONS":
                assert isinstance(node.value, ast.List)
                rows = [e for e in node.value.elts if isinstance(e, ast.Dict)]
                return node.value, rows
    raise SystemExit(f"{TABLE}: no TRANSITIONS list")


def _field(row: ast.Dict, key: str) -> ast.expr:
    for k, v in zip(row.keys, row.values, strict=True):
        if isinstance(k, ast.Constant) and k.value == key:
            return v
    raise KeyError(key)


def _sources(row: ast.Dict) -> set[str]:
    return {ast.unparse(n) for n in ast.walk(_field(row, "source")) if isinstance(n, ast.Attribute)}


def table_mutants(source: str) -> list[tuple[Mutant, str]]:
    """(mutant, mutated machine.py source): adjacent rows sharing a source swapped (some
    sources are expanded lists, so 'sharing' is judged on the literal names), each condition
    of each row with more than one dropped."""
    lines = source.splitlines(keepends=True)
    _, rows = _table_rows(source)

    def span(node: ast.expr) -> tuple[int, int]:
        return node.lineno, node.end_lineno or node.lineno

    def trig(row: ast.Dict) -> str:
        t = _field(row, "trigger")
        return str(t.value) if isinstance(t, ast.Constant) else "?"

    out: list[tuple[Mutant, str]] = []
    for i in range(len(rows) - 1):
        a, b = rows[i], rows[i + 1]
        shared = _sources(a) & _sources(b) or (
            {ast.unparse(_field(a, "source"))} & {ast.unparse(_field(b, "source"))}
        )
        if not shared:
            continue
        (a0, a1), (b0, b1) = span(a), span(b)
        text_a = "".join(lines[a0 - 1 : a1])
        text_b = "".join(lines[b0 - 1 : b1])
        new = "".join(lines[: a0 - 1]) + text_b + "".join(lines[a1 : b0 - 1]) + text_a
        new += "".join(lines[b1:])
        m = Mutant(TABLE, "table/SwapRows", i, a0, f"{trig(a)} <-> {trig(b)}")
        out.append((m, new))
    for i, row in enumerate(rows):
        conds = _field(row, "conditions")
        if not isinstance(conds, ast.List) or len(conds.elts) < 2:
            continue
        for j, c in enumerate(conds.elts):
            kept = [ast.unparse(e) for k, e in enumerate(conds.elts) if k != j]
            c0, c1 = span(conds)
            head = lines[c0 - 1][: conds.col_offset]
            tail = lines[c1 - 1][conds.end_col_offset or 0 :]
            new = "".join(lines[: c0 - 1]) + head + "[" + ", ".join(kept) + "]" + tail
            new += "".join(lines[c1:])
            m = Mutant(
                TABLE,
                "table/DropCondition",
                i * 10 + j,
                c.lineno,
                f"{trig(row)} without {ast.unparse(c)}",
            )
            out.append((m, new))
    return out


# The test runner each scratch copy keeps: one Python process that has imported what every test
# run imports anyway (numpy, scipy, pydantic, transitions, pytest; not hypothesis, a pytest plugin
# that imported early could not be assertion-rewritten) and forks a child per group of test files,
# so that a mutant pays neither the interpreter's start nor those imports. The controller and the
# tests are imported only in the children, after the mutant is on disk. The first group is the
# test files that import the mutated module, the second every other file: most mutants are killed
# by the first, without the second's collection; a survivor runs both, so the outcome is the one
# of a single run over every file (the order changes, not the tests).
_SERVER = r"""
import os, signal, sys
import numpy, scipy, pydantic, transitions, pytest
for line in sys.stdin:
    timeout_s, out, *files = line.split()
    groups = " ".join(files).split("|")
    rc = 0
    for group in groups:
        if not group.split():
            continue
        pid = os.fork()
        if pid == 0:
            fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            signal.alarm(int(float(timeout_s)) + 1)
            os._exit(int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *group.split()])))
        rc = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        if rc not in (0, 5):  # 5: nothing collected in that group
            break
    print(0 if rc == 5 else rc, flush=True)
"""


class TestServer:
    """The forking test runner of one scratch copy (see _SERVER)."""

    def __init__(self, work: Path) -> None:
        self.work = work
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            cwd=work,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, **TEST_ENV},
        )

    def run(self, groups: list[list[str]], timeout_s: float) -> tuple[int, str]:
        """(pytest's exit code, or -14 on the timeout; the failing group's output)."""
        out = self.work / ".mutation-test-output.txt"
        assert self.proc.stdin is not None and self.proc.stdout is not None
        files = " | ".join(" ".join(g) for g in groups)
        self.proc.stdin.write(f"{timeout_s} {out} {files}\n")
        self.proc.stdin.flush()
        rc = int(self.proc.stdout.readline())
        return rc, out.read_text(encoding="utf-8", errors="replace") if out.exists() else ""


_SERVERS: dict[Path, TestServer] = {}


def _test_files(work: Path) -> list[str]:
    return [t for t in TEST_COMMAND.split() if t.startswith("tests/") and (work / t).exists()]


def _importers(work: Path, module: str | None) -> set[str]:
    """The test files that import ``module`` (``controller/x.py``) by name."""
    if module is None:
        return set()
    name = module.removesuffix(".py").replace("/", ".")
    pattern = re.compile(rf"\b(from {re.escape(name)} import|import {re.escape(name)}\b)")
    parent, leaf = name.rsplit(".", 1)
    from_parent = re.compile(rf"\bfrom {re.escape(parent)} import [^\n]*\b{leaf}\b")
    return {
        t
        for t in _test_files(work)
        if pattern.search(text := (work / t).read_text(encoding="utf-8"))
        or from_parent.search(text)
    }


def _run_tests(work: Path, timeout_s: float, module: str | None = None) -> str:
    server = _SERVERS.get(work)
    if server is None:
        server = _SERVERS[work] = TestServer(work)
    files = _test_files(work)
    first = _importers(work, module)
    groups = [[t for t in files if t in first], [t for t in files if t not in first]]
    rc, output = server.run(groups, timeout_s)
    if rc == 0:
        return "survived"
    if rc < 0:  # the alarm: the run timed out (a mutant that loops)
        return "incompetent"
    # 2: the tests could not be collected; a mutant that does not even import is incompetent
    if rc != 1 and ("SyntaxError" in output or "ImportError" in output):
        return "incompetent"
    return "killed"


_APPLY = threading.Lock()


def _drop_bytecode(source: Path) -> None:
    """Delete the cached bytecode of a source file: a .pyc is keyed by the source's mtime in
    whole seconds and its size, so a mutant of the same size written within a second of the
    last one could otherwise run the last one's code (every other file's cache is kept: it
    never changes, and compiling and assertion-rewriting every file anew per mutant is slow)."""
    Path(importlib.util.cache_from_source(str(source))).unlink(missing_ok=True)


def run_cosmic_ray_mutant(work: Path, m: Mutant, timeout_s: float) -> str:
    """Apply one cosmic-ray mutation on disk in the scratch copy, run the tests, restore."""
    import cosmic_ray.plugins
    from cosmic_ray.mutating import apply_mutation

    path = work / m.module
    original = path.read_bytes()
    try:
        with _APPLY:  # cosmic-ray's parser is not known to be thread-safe; applying is quick
            _, mutated = apply_mutation(
                path, cosmic_ray.plugins.get_operator(m.operator)(), m.occurrence
            )
        if mutated is None:
            return "incompetent"
        _drop_bytecode(path)
        return _run_tests(work, timeout_s, m.module)
    finally:
        path.write_bytes(original)
        _drop_bytecode(path)


def run_table_mutant(work: Path, source: str, timeout_s: float) -> str:
    path = work / TABLE
    original = path.read_bytes()
    try:
        path.write_text(source, encoding="utf-8")
        _drop_bytecode(path)
        return _run_tests(work, timeout_s, TABLE)
    finally:
        path.write_bytes(original)
        _drop_bytecode(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--modules", nargs="+", default=MODULES, help="modules for cosmic-ray")
    ap.add_argument("--no-table", action="store_true", help="skip the transition-table mutants")
    ap.add_argument("--sample", type=int, default=0, help="N mutants per module (0: all)")
    ap.add_argument(
        "--sample-total",
        type=int,
        default=0,
        help="N mutants drawn from all modules and the table together (0: use --sample)",
    )
    ap.add_argument("--seed", type=int, default=1, help="seed of the sample")
    ap.add_argument("--timeout", type=float, default=240.0, help="s per mutant's test run")
    ap.add_argument(
        "--full",
        nargs="*",
        default=None,
        metavar="MODULE",
        help="with --sample-total: these modules (and the table, unless --no-table) run in full,"
        " the sample is drawn from the rest",
    )
    ap.add_argument(
        "--workers", type=int, default=1, help="mutants run at once, each in its own scratch copy"
    )
    ap.add_argument("--json", type=Path, help="write every mutant and its outcome here")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy")
    ap.add_argument(
        "--rescore",
        type=Path,
        metavar="FILE",
        help="re-read a --json report and re-apply EQUIVALENT (after listing more); no run",
    )
    ap.add_argument(
        "--resume",
        type=Path,
        metavar="LOG",
        help="take the outcomes already printed in the progress log of an interrupted run with"
        " the same arguments, and run only the rest",
    )
    ap.add_argument(
        "--killed-from",
        type=Path,
        metavar="FILE",
        help="take the killed mutants of a --json report (even a partial one) at the same"
        " controller sources as killed, and run every other mutant: a mutant the tests killed"
        " stays killed when tests are only added, so survivors and the mutants not yet run meet"
        " the new tests",
    )
    ap.add_argument(
        "--rerun",
        type=Path,
        metavar="FILE",
        help="run again only the survivors of a --json report (same module, operator,"
        " occurrence; the controller sources must not have moved since)",
    )
    ap.add_argument(
        "--rev",
        default="HEAD",
        help="the commit to mutate a copy of (with --rerun: the one the report was made at,"
        " when the controller has moved since)",
    )
    ap.add_argument(
        "--tests",
        nargs="+",
        metavar="FILE",
        help="run these test files instead of the list in TESTS (with --rerun: the tests added "
        "since, which alone can change a survivor's outcome)",
    )
    args = ap.parse_args(argv)
    if args.tests:
        global TEST_COMMAND
        TEST_COMMAND = f"{sys.executable} -m pytest -x -q -p no:cacheprovider " + " ".join(
            args.tests
        )
    if args.rescore is not None:
        old = json.loads(args.rescore.read_text(encoding="utf-8"))
        mutants = [Mutant(**m) for m in old["mutants"]]
        for m in mutants:
            if m.outcome in ("survived", "equivalent"):
                m.equivalent = EQUIVALENT.get((m.module, m.operator, m.where, m.text), "")
                m.outcome = "equivalent" if m.equivalent else "survived"
        report = summarise(mutants)
        report["generated"], report["seed"] = old.get("generated"), old.get("seed")
        print(json.dumps({k: v for k, v in report.items() if k != "mutants"}, indent=1))
        if args.json:
            args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
        return 0

    work = _scratch(args.rev)
    rng = random.Random(args.seed)
    print(f"scratch copy of {args.rev}: {work}")
    baseline = _run_tests(work, args.timeout)
    if baseline != "survived":
        print("the unmutated tests do not pass in the scratch copy; nothing to measure")
        return 2
    jobs: list[tuple[Mutant, str | None]] = []
    if args.rerun is not None:
        old = json.loads(args.rerun.read_text(encoding="utf-8"))
        wanted = {(m["module"], m["operator"], m["occurrence"]) for m in old["survivors"]}
        args.modules = sorted({w[0] for w in wanted if w[0] != TABLE})
        args.no_table = TABLE not in {w[0] for w in wanted}
        args.sample = args.sample_total = 0
    for module in args.modules:
        if not (work / module).is_file():
            print(f"{module}: not in the tree, skipped")
            continue
        ms = cosmic_ray_mutants(work, module)
        picked = (
            sorted(rng.sample(ms, args.sample), key=lambda m: m.line)
            if 0 < args.sample < len(ms)
            else ms
        )
        print(f"{module}: {len(ms)} mutants of the kept operators, running {len(picked)}")
        jobs.extend((m, None) for m in picked)
    if not args.no_table:
        tm = table_mutants((work / TABLE).read_text(encoding="utf-8"))
        picked_t = rng.sample(tm, args.sample) if 0 < args.sample < len(tm) else tm
        print(f"{TABLE}: {len(tm)} table mutants, running {len(picked_t)}")
        jobs.extend(picked_t)
    if args.rerun is not None:
        jobs = [j for j in jobs if (j[0].module, j[0].operator, j[0].occurrence) in wanted]
        for m, _ in jobs:  # the same mutant: its text must not have moved
            assert any(m.text == o["text"] for o in old["survivors"]), m
    generated = len(jobs)
    if 0 < args.sample_total < len(jobs):
        full = set(args.full or ())
        fixed = [j for j in jobs if j[0].module in full or (j[0].module == TABLE and full)]
        rest = [j for j in jobs if j not in fixed]
        jobs = fixed + rng.sample(rest, min(args.sample_total, len(rest)))
        jobs.sort(key=lambda j: (j[0].module, j[0].line))
        print(f"in full: {len(fixed)}; sampled: {min(args.sample_total, len(rest))} of {len(rest)}")
    # run in a seeded random order, so that a run stopped early is still a random sample
    # of the mutants drawn (the report is rewritten after each mutant)
    rng.shuffle(jobs)
    done: dict[tuple[str, int, str, str], tuple[str, float]] = {}
    ambiguous: set[tuple[str, int, str, str]] = set()
    killed_before: dict[tuple[str, str, int, str], float] = {}
    if args.killed_from is not None:
        for o in json.loads(args.killed_from.read_text(encoding="utf-8"))["mutants"]:
            if o["outcome"] == "killed":
                killed_before[(o["module"], o["operator"], o["occurrence"], o["text"])] = o[
                    "seconds"
                ]
        print(f"{len(killed_before)} mutants killed before, in {args.killed_from}")
    if args.resume is not None:
        pat = re.compile(r"^\[\d+/\d+\] (\w+) +([\d.]+) s (\S+?):(\d+) (\S+) (.*)$")
        for row in args.resume.read_text(encoding="utf-8").splitlines():
            hit = pat.match(row)
            if hit:
                outcome, secs, module, line, op, text = hit.groups()
                key = (module, int(line), op, text)
                # two occurrences on one line with different outcomes cannot be told apart
                # in the log: run them again
                if key in done and done[key][0] != outcome:
                    ambiguous.add(key)
                done[key] = (outcome, float(secs))
        for key in ambiguous:
            del done[key]
    print(f"running {len(jobs)} of {generated} mutants ({len(done)} from {args.resume})")
    ran: list[Mutant] = []
    # one scratch copy per worker: a mutant is applied to its own copy's file and undone there
    copies: queue.Queue[Path] = queue.Queue()
    copies.put(work)
    for i in range(1, max(1, args.workers)):
        clone = work.with_name(f"{work.name}-w{i}")
        shutil.copytree(work, clone)
        copies.put(clone)
    lock = threading.Lock()

    def run(job: tuple[Mutant, str | None]) -> None:
        m, source = job
        t0 = time.perf_counter()
        key = (m.module, m.line, m.operator, m.text)
        exact = (m.module, m.operator, m.occurrence, m.text)
        if exact in killed_before:
            m.outcome, m.seconds = "killed", killed_before[exact]
        elif key in done:
            m.outcome, m.seconds = done[key]
            m.outcome = "survived" if m.outcome == "equivalent" else m.outcome
        else:
            where = copies.get()
            try:
                if source is None:
                    m.outcome = run_cosmic_ray_mutant(where, m, args.timeout)
                else:
                    m.outcome = run_table_mutant(where, source, args.timeout)
            finally:
                copies.put(where)
            m.seconds = time.perf_counter() - t0
        if m.outcome == "survived":
            m.equivalent = EQUIVALENT.get((m.module, m.operator, m.where, m.text), "")
            m.outcome = "equivalent" if m.equivalent else m.outcome
        with lock:
            ran.append(m)
            print(
                f"[{len(ran)}/{len(jobs)}] {m.outcome:11s} {m.seconds:5.0f} s {m.module}:{m.line} "
                f"{m.operator} {m.text}",
                flush=True,
            )
            if args.json:
                _write(args.json, ran, generated, args.seed, len(jobs))

    # threads only wait on the test subprocesses; the order of the report is the jobs' order
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        list(pool.map(run, jobs))
    ran.sort(key=jobs_order(jobs))
    finished = [m for m, _ in jobs]
    if args.rerun is not None:
        # the report's other mutants (killed, incompetent) stand; the survivors as re-run
        again = {(m.module, m.operator, m.occurrence) for m in finished}
        finished += [
            Mutant(**o)
            for o in old["mutants"]
            if (o["module"], o["operator"], o["occurrence"]) not in again
        ]
        generated = old.get("generated", generated)
        args.seed = old.get("seed", args.seed)
    report = summarise(finished)
    if args.full is not None and args.sample_total:
        # the modules run in full and the random sample of the rest, each with its own figure
        whole = set(args.full)
        for label, part in (
            ("in_full", [m for m, _ in jobs if m.module in whole or m.module == TABLE]),
            ("sample", [m for m, _ in jobs if not (m.module in whole or m.module == TABLE)]),
        ):
            report[label] = {k: v for k, v in summarise(part).items() if k != "mutants"}
    report["generated"] = generated
    report["seed"] = args.seed
    print(json.dumps({k: v for k, v in report.items() if k != "mutants"}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    if not args.keep:
        for i in range(max(1, args.workers)):
            shutil.rmtree(
                work if i == 0 else work.with_name(f"{work.name}-w{i}"), ignore_errors=True
            )
    return 0


def jobs_order(jobs: list[tuple[Mutant, str | None]]) -> Any:
    """Sort key: a mutant's place in the job list (workers finish out of order)."""
    place = {id(m): i for i, (m, _) in enumerate(jobs)}
    return lambda m: place[id(m)]


def _write(path: Path, ran: list[Mutant], generated: int, seed: int, planned: int) -> None:
    """The report so far (a run stopped early leaves the mutants it finished)."""
    report = summarise(ran)
    report.update(generated=generated, seed=seed, planned=planned, finished=len(ran))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")


def wilson95(k: int, n: int) -> list[float] | None:
    """95 % Wilson score interval of a proportion k/n, in percent (for a sampled figure)."""
    if n == 0:
        return None
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(100 * (centre - half), 1), round(100 * (centre + half), 1)]


def summarise(mutants: list[Mutant]) -> dict[str, Any]:
    by: dict[str, dict[str, int]] = {}
    for m in mutants:
        row = by.setdefault(
            m.module, {"killed": 0, "survived": 0, "equivalent": 0, "incompetent": 0}
        )
        row[m.outcome] += 1
    killed = sum(r["killed"] for r in by.values())
    survived = sum(r["survived"] for r in by.values())
    return {
        "by_module": by,
        "killed": killed,
        "survived_not_equivalent": survived,
        "equivalent": sum(r["equivalent"] for r in by.values()),
        "incompetent": sum(r["incompetent"] for r in by.values()),
        "killed_pct_of_non_equivalent": 100.0 * killed / (killed + survived)
        if killed + survived
        else None,
        "killed_pct_wilson95": wilson95(killed, killed + survived),
        "survivors": [asdict(m) for m in mutants if m.outcome == "survived"],
        "equivalent_mutants": [asdict(m) for m in mutants if m.outcome == "equivalent"],
        "mutants": [asdict(m) for m in mutants],
    }


if __name__ == "__main__":
    sys.exit(main())
