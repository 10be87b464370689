"""Peak memory and wall time of the main job, `hhb simulate`, with its baseline, on one cycle.

    ./run python benchmarks/simulate_memory.py [--cycle ../shared/cycles/manhattan.csv]
        [--format csv|mf4]

Runs `hhb simulate --cycle CYCLE --format FORMAT --out TMP` in a child process (the whole
command: load, hybrid and baseline runs, summary, figures, both logs) and reports the child's
peak resident memory (ru_maxrss), the wall time and the size of the log files it wrote. The
output directory is a temporary one, removed afterwards.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CYCLE = ROOT.parent / "shared" / "cycles" / "manhattan.csv"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default=str(DEFAULT_CYCLE), help="(default: Manhattan)")
    ap.add_argument("--format", choices=("csv", "mf4"), default="csv")
    args = ap.parse_args(argv)
    if args.cycle == str(DEFAULT_CYCLE) and not DEFAULT_CYCLE.is_file():
        ap.error(f"{DEFAULT_CYCLE} absent (../shared is not beside the repository); give --cycle")
    code = "import sys; from bench.cli import main; sys.exit(main(sys.argv[1:]))"
    with tempfile.TemporaryDirectory(prefix="hhb-mem-") as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-c", code, "simulate", "--cycle", args.cycle]
        cmd += ["--format", args.format, "--out", str(out)]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return done.returncode
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
        logs = sorted(p for p in out.iterdir() if p.suffix in (".csv", ".mf4"))
        sizes = ", ".join(f"{p.name} {p.stat().st_size / 1e6:.0f} MB" for p in logs)
    print(f"hhb simulate --cycle {args.cycle} --format {args.format} (with its baseline)")
    print(f"peak resident memory {peak_mb:.0f} MB, wall {wall:.1f} s; logs: {sizes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
