"""Wall time of one 10 ms plant step on a realistic mix of modes (acceptance 10 of issue 2).

The mix is the scripted 300 s manoeuvre of :mod:`plant.scenarios`: hydraulic launch with the
engine held, engine start through C1, parallel hybrid with shifts, cruise charging, regeneration
with C1 open, friction braking, standstill and an electric start. Inputs are built before timing.

    ./run python benchmarks/plant_step.py [--repeat N]

Prints the median and 99th percentile of the compiled plant's (``plant.fast.FastPlant``, what
the bench runs) ``step`` alone and of ``step_logged`` (the step with the truth record written
into a log row) and of ``row_stepper``'s step (the step with its inputs, truth record and
measurements written into the bench's log rows, called through the kernel's entry point: what
the bench calls every tick), then of the pure-Python reference
``plant.Plant``: ``step`` and ``step`` followed by ``truth_row``.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from plant import Plant, PlantInputs, load_vehicle
from plant import kernel as kn
from plant.fast import FastPlant
from plant.scenarios import MANOEUVRE_DURATION_S, manoeuvre_inputs

DT_S = 0.01


def _percentile(sorted_ns: list[int], q: float) -> float:
    k = min(len(sorted_ns) - 1, max(0, round(q * (len(sorted_ns) - 1))))
    return sorted_ns[k] / 1000.0


def measure(
    repeat: int = 1, with_truth: bool = False, compiled: bool = False, row: bool = False
) -> list[int]:
    plant = (FastPlant if compiled else Plant)(load_vehicle())
    n = round(MANOEUVRE_DURATION_S / DT_S)
    inputs = [manoeuvre_inputs(k * DT_S) for k in range(n)]
    values = [tuple(getattr(i, f.name) for f in dataclasses.fields(PlantInputs)) for i in inputs]
    times: list[int] = []
    clock = time.perf_counter_ns
    out = np.empty((1, len(plant.truth_row())))
    for _ in range(repeat):
        plant.reset()
        step = plant.step
        truth_row = plant.truth_row
        if compiled and row:
            log = np.zeros((2, kn.N_LOG))
            kstep, _refused = plant.row_stepper(log)  # type: ignore[attr-defined]
            for v in values:
                t0 = clock()
                kstep(0, *v, DT_S)
                times.append(clock() - t0)
            continue
        if compiled and with_truth:
            logged = plant.step_logged  # type: ignore[attr-defined]
            for v in values:
                t0 = clock()
                logged(out, 0, *v, DT_S)
                times.append(clock() - t0)
            continue
        for inp in inputs:
            t0 = clock()
            step(inp, DT_S)
            if with_truth:
                truth_row()
            times.append(clock() - t0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="manoeuvre repetitions (default 2)")
    args = parser.parse_args()
    measure(1, True, compiled=True)  # compiles the kernels or loads them from the cache
    measure(1, True, compiled=True, row=True)
    cases = (
        ("FastPlant.step", False, True, False),
        ("FastPlant.step_logged", True, True, False),
        ("FastPlant.row_stepper", True, True, True),
        ("Plant.step (reference)", False, False, False),
        ("Plant.step + truth_row", True, False, False),
    )
    for label, with_truth, compiled, row in cases:
        times = sorted(measure(args.repeat, with_truth, compiled, row))
        print(
            f"{label:23s} n={len(times)}  median {statistics.median(times) / 1000.0:6.2f} us"
            f"  p99 {_percentile(times, 0.99):6.2f} us"
        )


if __name__ == "__main__":
    main()
