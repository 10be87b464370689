"""Closed-loop runs of short synthetic trips (creep, hops, hills, heavy buses) for the
no-false-fault tests: the real plant, the real controller and the bench's driver."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from bench.closed_loop import run_closed_loop
from bench.cycles import cycle_from_arrays, resample
from bench.driver import Driver, DriverParams
from bench.logio import RunLog
from bench.simulate import pedal_map, road_load

KMH = 1.0 / 3.6


def trip(points: list[tuple[float, float]], grade_pct: float = 0.0, name: str = "trip") -> Any:
    """A cycle from (time_s, speed_kmh) corners, piecewise linear, on a constant grade."""
    t = np.array([p[0] for p in points], dtype=float)
    v = np.array([p[1] * KMH for p in points], dtype=float)
    g = np.full_like(t, math.atan(grade_pct / 100.0))
    return cycle_from_arrays(name, t, v, g, source=name)


def run_trip(
    cycle: Any,
    calibration: str = "baseline",
    vehicle_overrides: dict[str, float] | None = None,
    accumulator_pressure_pa: float | None = None,
    controller_factory: Any = None,
) -> RunLog:
    """One closed-loop run of ``cycle``; returns its log."""
    import plant as plant_pkg
    from controller import SupervisoryController, load_calibration
    from controller.modes import Mode
    from controller.signals import Diagnostics
    from plant.params import load_vehicle

    params = load_vehicle("zk6126hg")
    if vehicle_overrides:
        veh = params.vehicle.model_copy(update=vehicle_overrides)
        params = params.model_copy(update={"vehicle": veh})
    cal = load_calibration(calibration)
    trace = resample(cycle, 0.01)
    plant = plant_pkg.Plant(params)
    m0 = plant.reset(accumulator_pressure_pa=accumulator_pressure_pa)
    ctl = (controller_factory or SupervisoryController)(cal)
    ctl.reset()
    driver = Driver(trace, road_load(params), pedal_map(cal), DriverParams())
    loop = run_closed_loop(
        trace,
        plant,
        m0,
        ctl,
        driver,
        truth_fields=tuple(plant_pkg.TRUTH_FIELDS),
        measurement_fields=tuple(f.name for f in dataclasses.fields(type(m0))),
        mode_enum=Mode,
        diag_fields=tuple(f.name for f in dataclasses.fields(Diagnostics)),
        units=dict(plant_pkg.TRUTH_UNITS),
    )
    return loop.log
