"""FMPy as the master of the controller and plant FMUs against the bench's native closed loop.

Builds both FMUs (``hhb fmu build``), validates them with ``fmpy.validation.validate_fmu``, runs
them in a closed loop with the bench's driver (:mod:`bench.fmi.master`) over the first
``--duration`` seconds of the cycle (default: 120 s of Manhattan, the built-in CBD when
``../shared`` is absent), and compares with the native run: the command channels tick for tick,
the plant's outputs (measurements and truth) within 1e-9 relative. Exit 0 when they match.

    ./run python benchmarks/fmi_closed_loop.py [--cycle FILE|NAME] [--duration 120] [--json FILE]

The FMUs run in this process's Python (pythonfmu), which is not safe to use after they are freed:
the script ends with ``os._exit`` once its report is out.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MANHATTAN = ROOT.parent / "shared" / "cycles" / "manhattan.csv"


def main(argv: list[str] | None = None) -> int:
    from fmpy.validation import validate_fmu

    from bench import cycles
    from bench import simulate as sim
    from bench.fmi.build import build_fmu
    from bench.fmi.master import compare_with_native, run_fmu_loop

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = str(MANHATTAN) if MANHATTAN.is_file() else "cbd"
    p.add_argument("--cycle", default=default)
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    cycle = cycles.cycle_head(cycles.resolve_cycle(args.cycle, warn=False), args.duration)
    # The native run first: the freed FMUs leave this process's Python unsafe for anything as
    # heavy as loading the compiled plant (numba's import then crashed in the garbage collector).
    setup = sim.prepare(cycle, baseline=False)
    t0 = time.perf_counter()
    log = sim.run_one(setup, setup.calibration, "hybrid", "baseline").loop.log
    t_native = time.perf_counter() - t0
    with tempfile.TemporaryDirectory(prefix="hhb-fmi-bench-") as tmp:
        t0 = time.perf_counter()
        ctl = build_fmu("controller", Path(tmp))
        plt = build_fmu("plant", Path(tmp))
        t_build = time.perf_counter() - t0
        problems = {"controller": validate_fmu(str(ctl)), "plant": validate_fmu(str(plt))}
        t0 = time.perf_counter()
        result = run_fmu_loop(ctl, plt, cycle)
        t_fmu = time.perf_counter() - t0
    report = compare_with_native(result, log)
    report.update(
        cycle=cycle.name,
        validation_problems=problems,
        build_s=round(t_build, 2),
        fmu_loop_s=round(t_fmu, 2),
        native_s=round(t_native, 2),
    )
    print(json.dumps(report, indent=2))
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    ok = (
        report["identical_commands"]
        and report["plant_within_1e-9"]
        and not any(problems.values())
        and all(v == 0 for v in report["diag_ticks_differing"].values())
    )
    return 0 if ok else 1


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # the in-process FMUs are not freed (see the module docstring)
