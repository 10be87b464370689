"""The compiled build (mypyc, ``controller._native``: the controller's per-tick modules and the
bench's tick loop) decides and logs what the pure Python does, and is used only for the sources
it was built from.

Issue 14, item 3: the speed work must not change a log. The same 120 s runs (the built-in CBD
and, with ../shared, Manhattan; the hybrid, the conventional and the start-stop calibrations) are
made in two fresh interpreters, one loading the compiled build and one with ``HHB_NATIVE=0``:
every CSV log and every run's metrics (wall time aside) must be identical to the byte. In CI
the build must be in use (``./run`` makes it); elsewhere a missing or stale build skips, with
the reason ``python -m bench.native --status`` gives.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from bench_helpers import SHARED_CYCLES

from controller import _native

ROOT = Path(__file__).resolve().parents[2]
SECONDS = 120.0
MANHATTAN = SHARED_CYCLES / "manhattan.csv"
CALIBRATIONS = ("baseline", "conventional", "conventional_start_stop")

RUNS = """
import dataclasses, json, sys
from pathlib import Path
import controller._native as native
from bench import cycles as cyc, logio, simulate as sim
out = Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)
seconds = float(sys.argv[2]); cycles = {"cbd": cyc.cbd_cycle()}
if sys.argv[3]:
    cycles["manhattan"] = cyc.resolve_cycle(sys.argv[3], warn=False)
metrics = {"status": native.status}
for cname, cycle in cycles.items():
    for cal in sys.argv[4:]:
        setup = sim.prepare(cyc.cycle_head(cycle, seconds), calibration=cal, baseline=False)
        run = sim.run_one(setup, setup.calibration, "hybrid", cal)
        logio.write_log(run.loop.log, out / f"{cname}-{cal}.csv", "csv")
        m = dataclasses.asdict(run.metrics)
        for key in ("wall_time_s", "realtime_factor"):
            m.pop(key, None)
        metrics[f"{cname}-{cal}"] = {"metrics": m, "fired": dict(run.transitions_fired)}
(out / "metrics.json").write_text(json.dumps(metrics, sort_keys=True, default=str))
"""


def _runs(out: Path, *, native: bool) -> dict[str, object]:
    env = {**os.environ, "HHB_NATIVE": "1" if native else "0"}
    manhattan = str(MANHATTAN) if MANHATTAN.is_file() else ""
    cmd = [sys.executable, "-c", RUNS, str(out), str(SECONDS), manhattan, *CALIBRATIONS]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result: dict[str, object] = json.loads((out / "metrics.json").read_text())
    return result


@pytest.mark.slow
def test_the_compiled_controller_logs_what_the_pure_python_one_logs(tmp_path: Path) -> None:
    ok, reason = _native.check()
    if not ok:
        if os.environ.get("CI"):
            pytest.fail(f"CI runs without the compiled controller: {reason}")
        pytest.skip(f"no current compiled build: {reason} (python -m bench.native builds it)")
    compiled = _runs(tmp_path / "compiled", native=True)
    pure = _runs(tmp_path / "pure", native=False)
    assert str(compiled.pop("status")).startswith("compiled")
    assert pure.pop("status") == "pure Python (HHB_NATIVE=0)"
    assert compiled == pure
    logs = sorted(p.name for p in (tmp_path / "pure").glob("*.csv"))
    assert len(logs) == len(compiled) and len(logs) >= len(CALIBRATIONS)
    for name in logs:
        a = (tmp_path / "compiled" / name).read_bytes()
        b = (tmp_path / "pure" / name).read_bytes()
        assert a == b, f"{name}: the compiled controller's log differs"


def _fake_build(directory: Path, sources: dict[str, str]) -> None:
    directory.mkdir(parents=True)
    stamp = {
        "interpreter": _native.interpreter_tag(),
        "compiler": "test",
        "modules": ["supervisor"],
        "sources": sources,
    }
    (directory / _native.STAMP_NAME).write_text(json.dumps(stamp))


def test_a_build_of_these_sources_is_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HHB_NATIVE", raising=False)
    _fake_build(tmp_path / "n", _native.source_digests())
    assert _native.check(tmp_path / "n") == (True, "compiled (mypyc test, 1 modules)")
    assert set(_native.source_digests()) >= {"controller/supervisor.py", "bench/closed_loop.py"}


def test_a_build_of_other_sources_is_not_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("HHB_NATIVE", raising=False)
    src = tmp_path / "src"
    for package in _native.PACKAGES:
        shutil.copytree(
            _native.REPO_ROOT / package,
            src / package,
            ignore=shutil.ignore_patterns("__pycache__", "*.so"),
        )
    _fake_build(tmp_path / "n", _native.source_digests(src))
    assert _native.check(tmp_path / "n", src)[0]
    # one byte of one source edited after the build: the build is stale
    guards = src / "controller" / "guards.py"
    guards.write_text(guards.read_text() + "\n")
    ok, reason = _native.check(tmp_path / "n", src)
    assert not ok and "sources differ" in reason
    # a source added after the build: stale too
    guards.write_text(guards.read_text()[:-1])
    assert _native.check(tmp_path / "n", src)[0]
    (src / "controller" / "new_part.py").write_text("")
    assert not _native.check(tmp_path / "n", src)[0]
    # the bench's modules count too (its tick loop is compiled in the same group)
    (src / "controller" / "new_part.py").unlink()
    assert _native.check(tmp_path / "n", src)[0]
    driver = src / "bench" / "driver.py"
    driver.write_text(driver.read_text().replace("def ", "def  ", 1))
    assert not _native.check(tmp_path / "n", src)[0]


def test_another_interpreter_or_no_build_or_opting_out_means_pure_python(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("HHB_NATIVE", raising=False)
    ok, reason = _native.check(tmp_path / "absent")
    assert not ok and "no compiled build" in reason
    _fake_build(tmp_path / "n", _native.source_digests())
    stamp_path = tmp_path / "n" / _native.STAMP_NAME
    stamp = json.loads(stamp_path.read_text())
    stamp["interpreter"] = "cpython-39-linux-64bit"
    stamp_path.write_text(json.dumps(stamp))
    ok, reason = _native.check(tmp_path / "n")
    assert not ok and "cpython-39" in reason
    stamp_path.write_text("{not json")
    ok, reason = _native.check(tmp_path / "n")
    assert not ok and "unreadable" in reason
    _fake_build(tmp_path / "m", _native.source_digests())
    monkeypatch.setenv("HHB_NATIVE", "0")
    assert _native.check(tmp_path / "m") == (False, "pure Python (HHB_NATIVE=0)")
