"""Run time of the DP optimum, and its verification on the full reference cycles.

    ./run python benchmarks/optimum.py [--cycle ../shared/cycles/manhattan.csv] [--grid N]
        [--dt-s 0.5] [--verify]

Times ``bench.optimum`` (backward recursion and forward pass, one core: numpy is single-threaded
here) on the cycle at the default grid; the target is <= 60 s for Manhattan at 0.5 s.
``--verify`` adds, on every cycle in ``../shared/cycles`` plus the built-in CBD: the change of
the DP's fuel when the grid is halved (target < 0.5 %), and the fuel at gas volumes of 70, 100
and 130 L (a larger accumulator must never cost fuel, within the grid's 0.5 %).
"""

from __future__ import annotations

import argparse
import itertools
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_CYCLES = ROOT.parent / "shared" / "cycles"


def _commit() -> str:
    out = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    )
    return out.stdout.strip() or "unknown"


def main(argv: list[str] | None = None) -> int:
    from bench import cycles
    from bench.optimum.dp import DEFAULT_GRID, DpOptions
    from bench.optimum.run import DEFAULT_DT_S, litres_per_100km, optimise
    from plant.params import load_vehicle

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default=str(SHARED_CYCLES / "manhattan.csv"))
    ap.add_argument("--grid", type=int, default=DEFAULT_GRID)
    ap.add_argument("--dt-s", type=float, default=DEFAULT_DT_S)
    ap.add_argument("--verify", action="store_true")
    ap.add_argument("--cycles", nargs="*", help="with --verify: labels to run (default: all)")
    args = ap.parse_args(argv)
    try:
        cycle = cycles.resolve_cycle(args.cycle, warn=False)
    except cycles.CycleError as exc:
        print(f"skipped: {exc}")
        return 0
    params = load_vehicle()
    rho = params.engine.fuel_density_g_per_l
    dp, _ = optimise(cycle, dt_s=args.dt_s, grid=args.grid, params=params)
    n = dp.trajectory.gear.size
    print(
        f"{cycle.name}: {n} steps of {args.dt_s:g} s, grid {dp.options.grid} ({dp.grid} nodes): "
        f"run time "
        f"{dp.run_time_s:.1f} s ({1e3 * dp.run_time_s / n:.2f} ms per step; target <= 60 s), "
        f"DP {litres_per_100km(dp.fuel_g_corrected, rho, dp.distance_km):.2f} l/100 km corrected "
        f"(commit {_commit()})"
    )
    if not args.verify:
        return 0
    print()
    print(
        "| cycle | DP, grid "
        f"{args.grid} [l/100 km] | grid {(args.grid + 1) // 2} [l/100 km] | change [%] "
        "| 70 L | 100 L | 130 L | monotone |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, c in cycles.reference_cycles(SHARED_CYCLES):
        if args.cycles and label not in args.cycles:
            continue
        full, _ = optimise(c, dt_s=args.dt_s, grid=args.grid, params=params)
        half, _ = optimise(
            c, dt_s=args.dt_s, options=DpOptions(grid=(args.grid + 1) // 2), params=params
        )
        by_volume = []
        for v in (0.07, 0.10, 0.13):
            acc = params.accumulator.model_copy(update={"gas_volume_m3": v})
            r, _ = optimise(
                c,
                dt_s=args.dt_s,
                grid=args.grid,
                params=params.model_copy(update={"accumulator": acc}),
            )
            by_volume.append(litres_per_100km(r.fuel_g_corrected, rho, r.distance_km))
        f_full = litres_per_100km(full.fuel_g_corrected, rho, full.distance_km)
        f_half = litres_per_100km(half.fuel_g_corrected, rho, half.distance_km)
        mono = all(b <= a * 1.005 for a, b in itertools.pairwise(by_volume))
        print(
            f"| {label} | {f_full:.2f} | {f_half:.2f} | {100 * (f_half / f_full - 1):+.2f} | "
            + " | ".join(f"{x:.2f}" for x in by_volume)
            + f" | {'yes' if mono else 'NO'} |"
        )
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
