"""Speed-up of ``hhb sweep`` with 2 local workers against 1 (issue 6, acceptance 3: >= 1.7x).

Runs the same 40-point Latin-hypercube sweep twice through the command line's own entry point,
``--workers 1`` then ``--workers 2``, on the built-in CBD cycle (560 s, about 3 s a run here),
and reports both wall times, the tuning throughput (candidate evaluations per hour; issue 14
item 4), the speed-up and whether the two sweep.csv files are identical.
Each sweep is 40 candidate runs plus the 2 reference runs (conventional and starting
calibration), 42 closed-loop runs in all. Wall time includes starting the worker processes.
With the example spec every point burns the same on CBD (its shift lines lie above CBD's
32 km/h, and its hydraulic-drive and dwell knobs do not bind there): this measures speed only.

    ./run python benchmarks/sweep_speedup.py [--cycle cbd] [--points 40] [--target 1.7]
    ./run python benchmarks/sweep_speedup.py --workers 2   # throughput with 2 workers only

The machine is shared: the load average before each sweep is printed, since another job on the
second core makes the 2-worker figure meaningless.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SPEC = ROOT / "examples" / "tune_manhattan_ocbc.toml"


def sweep(spec: Path, cycle: str, points: int, workers: int, out: Path) -> float:
    from bench.cli.tuning import main

    argv = ["sweep", "--spec", str(spec), "--cycle", cycle, "--lhs", str(points), "--seed", "1",
            "--workers", str(workers), "--out", str(out), "--quiet"]  # fmt: skip
    start = time.perf_counter()
    code = main(argv)
    wall = time.perf_counter() - start
    if code != 0:
        raise SystemExit(f"hhb {' '.join(argv)} failed with exit code {code}")
    return wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=DEFAULT_SPEC)
    ap.add_argument("--cycle", default="cbd")
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--target", type=float, default=1.7)
    ap.add_argument(
        "--workers", type=int, choices=(1, 2), help="run only this sweep (no speed-up figure)"
    )
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, sweep: {args.points} points (+2 reference runs) on "
          f"{args.cycle}, spec {args.spec.name}")  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        walls = {}
        for workers in (args.workers,) if args.workers else (1, 2):
            load = os.getloadavg()[0]
            walls[workers] = sweep(args.spec, args.cycle, args.points, workers,
                                   Path(d) / f"w{workers}")  # fmt: skip
            runs = args.points + 2
            print(
                f"--workers {workers}: {walls[workers]:.1f} s ({runs} runs, "
                f"{walls[workers] / runs:.2f} s/run; load average before {load:.2f}); "
                f"{args.points / walls[workers] * 3600:.0f} evaluations/hour"
            )
        if args.workers:
            return 0
        same = (Path(d) / "w1" / "sweep.csv").read_bytes() == (
            Path(d) / "w2" / "sweep.csv").read_bytes()  # fmt: skip
    speedup = walls[1] / walls[2]
    ok = speedup >= args.target
    print(
        f"speed-up with 2 workers: {speedup:.2f}x (target >= {args.target}x): "
        f"{'met' if ok else 'NOT met'}; sweep.csv identical: {'yes' if same else 'NO'}"
    )
    return 0 if ok and same else 1


if __name__ == "__main__":
    sys.exit(main())
