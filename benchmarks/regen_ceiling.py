"""Regen recovery against what the plant allows: every cycle in ../shared/cycles plus the built-in
default, the hybrid run's recovery beside the ceilings of bench.regen_ceiling.

    ./run python benchmarks/regen_ceiling.py [--calibration FILE] [--dt-ms 10] [--json FILE]

Prints a Markdown table per cycle: wheel braking energy; the simulated recovery; C1 locked in the
run's own gear with no actuator lag; the best per-event plan (hindsight: one gear, C1 locked or
opened once, or one gear change); the per-tick ceiling (best gear and configuration every tick,
changes free). Each ceiling uses the run's own braking, so it moves a little with the
calibration. Cycles whose folder is absent are skipped with a note.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_CYCLES = ROOT.parent / "shared" / "cycles"
HEADER = (
    "| cycle | braking at the wheels [MJ] | simulated [%] | C1 locked, run's gear, no lag [%] "
    "| best plan per braking event [%] | best gear and configuration per tick [%] |"
)


def main(argv: list[str] | None = None) -> int:
    from bench import cycles
    from bench import simulate as sim
    from bench.regen_ceiling import regen_ceilings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibration", default="baseline")
    ap.add_argument("--dt-ms", type=float, default=10.0)
    ap.add_argument("--json", type=Path, help="write the figures of every cycle to this file")
    args = ap.parse_args(argv)

    items = cycles.reference_cycles(SHARED_CYCLES)
    if not SHARED_CYCLES.is_dir():
        print(f"note: {SHARED_CYCLES} absent; only the built-in cycle", file=sys.stderr)

    rows = [HEADER, "|---|---|---|---|---|---|"]
    out = {}
    for label, cycle in items:
        print(f"running {label} ...", file=sys.stderr, flush=True)
        setup = sim.prepare(
            cycle, calibration=args.calibration, baseline=False, dt_s=args.dt_ms / 1000.0
        )
        run = sim.run_one(setup, setup.calibration, "hybrid", setup.calibration_name)
        m = run.metrics
        r = regen_ceilings(
            run.loop.log, setup.params, m.braking_energy_wheel_mj, m.regen_recovery_pct
        )
        out[label] = r.as_dict()
        rows.append(
            f"| {label} | {r.braking_energy_wheel_mj:.2f} | {r.simulated_pct:.1f} "
            f"| {r.run_gear_pct:.1f} | {r.per_event_pct:.1f} | {r.per_tick_pct:.1f} |"
        )
    print("\n".join(rows))
    print(
        f"\nMeasured by `./run python benchmarks/regen_ceiling.py` (calibration "
        f"{args.calibration}, step {args.dt_ms:g} ms, vehicle zk6126hg)."
    )
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
