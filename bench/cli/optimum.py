"""``hhb optimum``: the DP optimum of a drive cycle beside the rule-based run.

``hhb optimum [--cycle NAME|FILE] [--calibration FILE] [--vehicle NAME|FILE] [--dt-s 0.5]
[--grid N] [--out DIR] [--no-rule-based]``. Writes ``optimum.json`` and the figures
(:mod:`bench.optimum.run`) into ``DIR`` (default ``runs/optimum-<cycle>-<timestamp>/``).
Bad input (cycle, vehicle, calibration, a grid too coarse, a step off the cycle's samples, a
cycle the engine cannot follow) is refused with one line on stderr and exit code 2, leaving
nothing behind. Progress with an ETA goes to stderr. Exit codes: 0 success, 2 bad input,
130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench import cycles as cyc


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from bench.optimum.dp import DEFAULT_GRID, MIN_GRID
    from bench.optimum.run import DEFAULT_DT_S

    p = sub.add_parser(
        "optimum",
        help="deterministic dynamic programming: the least fuel this plant can run a cycle on",
        description=(
            "Backward Bellman recursion over the cycle on the plant's own component laws "
            "(quasi-static: the bus follows the trace exactly). State: accumulator gas volume "
            "on a grid and engine on/off; controls: configuration, gear, torque split. Writes "
            "optimum.json and figures against the rule-based closed-loop run."
        ),
    )
    p.add_argument(
        "--cycle",
        default=cyc.DEFAULT_CYCLE,
        metavar="NAME|FILE",
        help=f"built-in cycle ({', '.join(sorted(cyc.BUILTIN_CYCLES))}) or a CSV file; "
        f"default {cyc.DEFAULT_CYCLE}",
    )
    p.add_argument(
        "--calibration",
        default="baseline",
        metavar="FILE",
        help="calibration of the rule-based run beside the DP (default: baseline)",
    )
    p.add_argument(
        "--vehicle",
        default="zk6126hg",
        metavar="NAME|FILE",
        help="vehicle parameter set, shipped name or TOML file (default: zk6126hg)",
    )
    p.add_argument(
        "--dt-s",
        type=float,
        default=DEFAULT_DT_S,
        metavar="S",
        help=f"DP step in s, a whole multiple or fraction of the cycle's sample step "
        f"(default {DEFAULT_DT_S:g})",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=DEFAULT_GRID,
        metavar="N",
        help=f"accumulator states on the grid p_max..p_min, >= {MIN_GRID} (default {DEFAULT_GRID})",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="output directory")
    p.add_argument(
        "--no-rule-based",
        action="store_true",
        help="skip the rule-based closed-loop run (no comparison, DP-only figures)",
    )
    p.set_defaults(handler=optimum_main)


def _err(msg: str) -> None:
    print(f"hhb: error: {msg}", file=sys.stderr)


def optimum_main(args: argparse.Namespace) -> int:
    from bench.optimum import run as opt_run
    from bench.simulate import SimulationError, check_out_dir, default_out_dir

    try:
        cycle = cyc.resolve_cycle(args.cycle, warn=False)
    except cyc.CycleError as exc:
        _err(str(exc))
        return 2
    out: Path = args.out if args.out is not None else default_out_dir(f"optimum-{cycle.name}")
    try:
        check_out_dir(out)
        result = opt_run.run(
            cycle,
            calibration=args.calibration,
            vehicle=args.vehicle,
            dt_s=args.dt_s,
            grid=args.grid,
            rule_based=not args.no_rule_based,
            progress=opt_run.Progress(sys.stderr, "optimum: DP"),
        )
    except (ValueError, OSError, SimulationError) as exc:
        _err(str(exc))
        return 2
    except KeyboardInterrupt:
        _err("interrupted; nothing written")
        return 130
    try:
        notes = opt_run.write(result, out)
    except KeyboardInterrupt:
        _err("interrupted; nothing written")
        return 130
    for note in notes:
        print(f"hhb: note: {note}", file=sys.stderr)
    s = opt_run.summary(result)
    print(
        f"{s['cycle']}: DP {s['fuel_l_per_100km']:.2f} l/100 km corrected "
        f"({s['fuel_g']:.0f} g engine fuel, store {s['aux_store_correction_g']:+.0f} g, "
        f"accumulator {s['accumulator_correction_g']:+.1f} g), "
        f"{s['engine_starts']} engine starts, hybrid drive {s['hybrid_drive_time_s']:.1f} s, "
        f"run time {s['run_time_s']:.1f} s"
    )
    if "rule_based" in s:
        rb = s["rule_based"]
        print(
            f"rule-based ({rb['calibration']}): {rb['fuel_l_per_100km_corrected']:.2f} l/100 km "
            f"corrected, gap {s['gap_pct']:+.1f} % over the DP"
        )
    print(f"written: {out}")
    return 0
