"""The rule-based controller against the DP optimum on every reference cycle, and the DP's
schedule replayed through the closed loop (``DpFollower``).

    ./run python benchmarks/optimum_gap.py [--calibration FILE] [--grid N] [--dt-s 0.5]
        [--json FILE] [--cycles NAME ...]

For every cycle in ``../shared/cycles`` plus the built-in CBD: the DP (bench.optimum, default
grid, 0.5 s), the rule-based closed-loop run (10 ms) and the follower's closed-loop run, all
with the same plant and the same accounting (corrected fuel: engine fuel + auxiliary store
deficit + accumulator exergy change). Tables (Markdown):

1. corrected fuel of the three, the gaps, the DP's hybrid-drive time, the follower's trace;
2. where the rules lose, by phase of the cycle (standstill, traction, braking) in grams of
   corrected fuel (bench.optimum.gap: the split partitions each run's total);
3. the three stop-to-stop segments where the rules lose most;
4. time per configuration (DP) and per mode (rule-based);
5. the follower's and the rule-based run's losses from the plant's energy audit (MJ).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SHARED_CYCLES = ROOT.parent / "shared" / "cycles"
LOSSES = (
    ("accumulator_heat_loss_j", "accumulator heat"),
    ("clutch_loss_j", "clutch slip"),
    ("friction_brake_loss_j", "friction brakes"),
    ("pm_loss_j", "P/M"),
    ("relief_loss_j", "relief valve"),
)


def _commit() -> str:
    out = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    )
    return out.stdout.strip() or "unknown"


def _end(log: Any, name: str) -> float:
    v = log[f"truth.{name}"]
    return float(v[-1] - v[0])


def main(argv: list[str] | None = None) -> int:
    from bench import cycles
    from bench.optimum import gap as gp
    from bench.optimum.dp import DEFAULT_GRID
    from bench.optimum.follower import replay
    from bench.optimum.run import DEFAULT_DT_S, litres_per_100km, optimise, rule_based_run
    from plant.params import load_vehicle

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibration", default="baseline")
    ap.add_argument("--grid", type=int, default=DEFAULT_GRID)
    ap.add_argument("--dt-s", type=float, default=DEFAULT_DT_S)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--cycles", nargs="*", help="labels to run (default: all)")
    args = ap.parse_args(argv)
    params = load_vehicle()
    rho = params.engine.fuel_density_g_per_l
    items = cycles.reference_cycles(SHARED_CYCLES)
    if not SHARED_CYCLES.is_dir():
        print(f"note: {SHARED_CYCLES} absent: the built-in CBD only")
    if args.cycles:
        items = [(label, c) for label, c in items if label in args.cycles]
    rows, phase_rows, seg_rows, mode_rows, loss_rows = [], [], [], [], []
    out: dict[str, Any] = {"commit": _commit(), "calibration": args.calibration, "cycles": {}}
    for label, cycle in items:
        dp, _ = optimise(cycle, dt_s=args.dt_s, grid=args.grid, params=params)
        dp_l = litres_per_100km(dp.fuel_g_corrected, rho, dp.distance_km)
        rb, rb_log = rule_based_run(cycle, args.calibration, "zk6126hg")
        fo, fo_log = replay(dp, cycle, args.calibration)
        n = dp.trajectory.gear.size
        dp_book = gp.book_dp(dp, params)
        rb_gap = gp.gap(dp, gp.book_log(rb_log, params, dp.dt_s, n), dp_book)
        fo_gap = gp.gap(dp, gp.book_log(fo_log, params, dp.dt_s, n), dp_book)
        rb_l, fo_l = rb["fuel_l_per_100km_corrected"], fo["fuel_l_per_100km_corrected"]
        hyb = dp.trajectory.config.count("hybrid") * dp.dt_s
        rows.append(
            f"| {label} | {rb_l:.2f} | {dp_l:.2f} | {fo_l:.2f} | {100 * (rb_l / dp_l - 1):+.1f} "
            f"| {100 * (fo_l / dp_l - 1):+.1f} | {hyb:.1f} | {fo['trace_rms_kmh']:.2f} "
            f"| {dp.run_time_s:.1f} |"
        )
        for name in gp.PHASES:
            r_g, d_g = rb_gap.by_phase[name]
            f_g, _ = fo_gap.by_phase[name]
            phase_rows.append(
                f"| {label} | {name} | {r_g:.0f} | {d_g:.0f} | {f_g:.0f} | {r_g - d_g:+.0f} |"
            )
        for s, t0, t1, r_g, d_g in rb_gap.worst_segments(3):
            seg_rows.append(
                f"| {label} | {s} ({t0:.0f}-{t1:.0f} s) | {r_g:.0f} | {d_g:.0f} "
                f"| {r_g - d_g:+.0f} |"
            )
        dp_modes = ", ".join(f"{k} {v:.0f}" for k, v in rb_gap.dp_config_time_s.items())
        rb_modes = ", ".join(f"{k} {v:.0f}" for k, v in rb["mode_time_s"].items() if v > 0)
        mode_rows.append(f"| {label} | {dp_modes} | {rb_modes} |")
        loss_rows.append(
            f"| {label} | "
            + " | ".join(
                f"{_end(rb_log, k) / 1e6:.2f} / {_end(fo_log, k) / 1e6:.2f}" for k, _ in LOSSES
            )
            + " |"
        )
        out["cycles"][label] = {
            "rule_based_l_per_100km": rb_l,
            "dp_l_per_100km": dp_l,
            "dp_follower_l_per_100km": fo_l,
            "dp_fuel_g": dp.fuel_g,
            "dp_run_time_s": dp.run_time_s,
            "dp_hybrid_drive_s": hyb,
            "dp_config_time_s": rb_gap.dp_config_time_s,
            "rule_based_by_phase_g": rb_gap.by_phase,
            "follower_by_phase_g": fo_gap.by_phase,
            "follower_trace_rms_kmh": fo["trace_rms_kmh"],
            "follower_invariant_violations": fo["invariant_violations"],
            "rule_based_mode_time_s": rb["mode_time_s"],
        }
        print(f"done: {label}", file=sys.stderr)
    print(
        f"Measured at commit {_commit()} (calibration {args.calibration}, grid {args.grid}, "
        f"{args.dt_s:g} s)\n"
    )
    print(
        "| cycle | rule-based [l/100 km] | DP [l/100 km] | DP follower [l/100 km] "
        "| rules over DP [%] | follower over DP [%] | DP hybrid drive [s] "
        "| follower trace RMS [km/h] | DP run time [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print("\n| cycle | phase | rule-based [g] | DP [g] | DP follower [g] | rules lose [g] |")
    print("|---|---|---|---|---|---|")
    print("\n".join(phase_rows))
    print("\n| cycle | segment | rule-based [g] | DP [g] | rules lose [g] |")
    print("|---|---|---|---|---|")
    print("\n".join(seg_rows))
    print("\n| cycle | DP configuration time [s] | rule-based mode time [s] |")
    print("|---|---|---|")
    print("\n".join(mode_rows))
    print("\n| cycle | " + " | ".join(f"{t} rule-based / follower [MJ]" for _, t in LOSSES) + " |")
    print("|---|" + "---|" * len(LOSSES))
    print("\n".join(loss_rows))
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
