"""Wall time and real-time factor of the full closed loop on Manhattan at 10 ms.

Everything a run needs is timed: resampling the cycle, building plant, controller and driver,
the loop itself (driver, sensor frame, controller, command mapping, plant step, logging) and the
assembly of the RunLog. Only the hybrid run (no baseline), no file output. Target
(issue 4, acceptance 6): real-time factor >= 250, i.e. <= 40 us per 10 ms tick.

    ./run python benchmarks/closed_loop.py [--cycle FILE|NAME] [--dt-ms 10] [--repeat 1]

``--breakdown`` also times plant.step and controller.step separately (the extra timer calls add
about a microsecond per tick, so the total is then slightly pessimistic).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MANHATTAN = ROOT.parent / "shared" / "cycles" / "manhattan.csv"


def main(argv: list[str] | None = None) -> int:
    from bench import cycles

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default=str(MANHATTAN), help="cycle file or built-in name")
    ap.add_argument("--dt-ms", type=float, default=10.0)
    ap.add_argument("--calibration", default="baseline")
    ap.add_argument("--repeat", type=int, default=1, help="runs; the median is reported")
    ap.add_argument("--breakdown", action="store_true", help="time plant and controller steps")
    args = ap.parse_args(argv)
    if args.cycle == str(MANHATTAN) and not MANHATTAN.is_file():
        print(
            f"closed_loop: {MANHATTAN} absent (../shared not beside the repository); give --cycle",
            file=sys.stderr,
        )
        return 2
    cycle = cycles.resolve_cycle(args.cycle, warn=False)
    wall, cpu, outcome, shares, walls = measure(
        cycle, args.dt_ms / 1000.0, args.calibration, args.repeat, breakdown=args.breakdown
    )
    ticks = outcome.loop.n_ticks
    sim_s = outcome.loop.simulated_s
    print(f"cycle            {cycle.name} ({sim_s:.0f} s simulated, dt {args.dt_ms:g} ms)")
    print(
        f"wall time        {wall:.3f} s (median of {len(walls)}: "
        f"{', '.join(f'{w:.2f}' for w in walls)})"
    )
    print(f"ticks            {ticks}")
    print(f"per tick         {wall / ticks * 1e6:.1f} us")
    print(f"real-time factor {sim_s / wall:.0f}  (target >= 250)")
    # On a shared machine the process's CPU time is the fairer "one core" figure (it includes
    # the metrics, which the wall time above does not).
    print(f"CPU time         {cpu:.3f} s -> real-time factor {sim_s / cpu:.0f} on CPU time")
    print(f"machine load     {os.getloadavg()[0]:.2f} (1-min average, {os.cpu_count()} cores)")
    loop = outcome.loop
    print(f"  tick loop        {loop.loop_s / ticks * 1e6:6.1f} us/tick")
    print(f"  log assembly     {loop.assemble_s / ticks * 1e6:6.1f} us/tick")
    print(
        f"  setup, teardown  {(wall - loop.wall_time_s) / ticks * 1e6:6.1f} us/tick "
        "(building plant, controller, driver; freeing the row lists)"
    )
    for name, total in shares.items():
        print(f"    {name:<16} {total / ticks * 1e6:6.1f} us/tick (inside the loop)")
    m = outcome.metrics
    print(
        f"(trace RMS {m.trace.rms_kmh:.2f} km/h, fuel {m.fuel_l_per_100km:.1f} l/100 km, "
        f"violations {m.invariant_violations})"
    )
    return 0


def measure(
    cycle: Any, dt_s: float, calibration: str, repeat: int, *, breakdown: bool = False
) -> tuple[float, float, Any, dict[str, float], list[float]]:
    """The median of ``repeat`` hybrid runs of ``cycle`` (no baseline, no file output):
    (wall s, CPU s, outcome, per-part totals if ``breakdown``, every run's wall s)."""
    from bench import simulate as sim

    setup = sim.prepare(cycle, calibration=calibration, dt_s=dt_s, baseline=False)
    runs: list[tuple[float, float, Any, dict[str, float]]] = []
    for _ in range(max(1, repeat)):
        c0 = time.process_time()
        shares: dict[str, float] = {}
        if breakdown:
            outcome, shares = _timed_run(setup)
        else:
            outcome = sim.run_one(setup, setup.calibration, "hybrid", setup.calibration_name)
        runs.append((outcome.wall_time_s, time.process_time() - c0, outcome, shares))
    runs.sort(key=lambda r: r[0])
    wall, cpu, outcome, shares = runs[len(runs) // 2]  # the median run, all figures from it
    return wall, cpu, outcome, shares, [r[0] for r in runs]


def _timed_run(setup: object) -> tuple[object, dict[str, float]]:
    """run_one with the plant's step (with its truth record) and controller.step timed."""
    import controller as controller_pkg
    from bench import simulate as sim
    from plant import fast as plant_fast

    acc = {"plant.step + truth": 0.0, "controller.step": 0.0}
    orig_plant, orig_ctl = plant_fast.FastPlant, controller_pkg.SupervisoryController
    pc = time.perf_counter

    class TimedPlant(orig_plant):  # type: ignore[misc, valid-type]
        def row_stepper(self, out):  # type: ignore[no-untyped-def]
            kernel, refused = super().row_stepper(out)

            def timed(*args):  # type: ignore[no-untyped-def]
                t = pc()
                r = kernel(*args)
                acc["plant.step + truth"] += pc() - t
                return r

            return timed, refused

    class TimedController:
        """The controller with its step timed; a wrapper, not a subclass (the compiled build
        of controller._native allows no interpreted subclasses)."""

        def __init__(self, *args):  # type: ignore[no-untyped-def]
            self._ctl = orig_ctl(*args)

        def __getattr__(self, name):  # type: ignore[no-untyped-def]
            return getattr(self._ctl, name)

        def step(self, frame):  # type: ignore[no-untyped-def]
            t = pc()
            r = self._ctl.step(frame)
            acc["controller.step"] += pc() - t
            return r

    plant_fast.FastPlant = TimedPlant  # type: ignore[misc]
    controller_pkg.SupervisoryController = TimedController
    try:
        out = sim.run_one(setup, setup.calibration, "hybrid", setup.calibration_name)  # type: ignore[attr-defined]
    finally:
        plant_fast.FastPlant, controller_pkg.SupervisoryController = orig_plant, orig_ctl  # type: ignore[misc]
    return out, acc


if __name__ == "__main__":
    sys.exit(main())
