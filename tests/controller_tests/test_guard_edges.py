"""Guards (controller/guards.py) at their thresholds, to the bit, from both sides.

Each case gives a guard, a frame in which every other condition of it holds, the signal that
crosses the threshold, the threshold, and whether the guard holds at it ("at": the threshold
belongs to the true side, ``>=``; "below": it does not, ``<``). The signal is set exactly at
the threshold and one floating-point step either side, so that a comparison whose boundary
moves (``>=`` to ``>``) or flips fails here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.guards import Timers
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
P_HIGH = C.p_max_pa - 1e5
# a frame in the hybrid window: pressure above the entry level, 16 km/h in 2nd at half pedal
# (the engine's share inside its torque window, inside the gear's shift lines), engine coupled
HYBRID = replace(
    FRAME,
    accel_pedal=0.5,
    accumulator_pressure_pa=max(C.p_hybrid_enter_pa, 0.5 * (C.p_hybrid_enter_pa + C.p_max_pa)),
    vehicle_speed_mps=16.0 / 3.6,
    gear=2,
    c0_locked=True,
    c1_locked=True,
)
# at the window's speed limits: 1st at 60 % pedal near the lowest speed (with hybrid drive
# allowed in 1st: test_hybrid_window_low_speed_edge), 3rd at half pedal near the highest (the
# engine's share and the P/M's speed inside their limits there)
HYBRID_SLOW = replace(HYBRID, gear=1, accel_pedal=0.6, vehicle_speed_mps=C.hybrid_min_mps)
HYBRID_FAST = replace(HYBRID, gear=3, vehicle_speed_mps=C.hybrid_max_mps)

# (name, guard, base frame, field, threshold, True when the signal is at or above it)
CASES: list[
    tuple[
        str,
        Callable[[SensorFrame, CompiledCalibration, Timers], bool],
        SensorFrame,
        str,
        float,
        bool,
    ]
] = [
    ("accel_pressed", g.accel_pressed, FRAME, "accel_pedal", C.accel_on, True),
    ("brake_pressed", g.brake_pressed, FRAME, "brake_pedal", C.brake_on, True),
    ("brake_released", g.brake_released, FRAME, "brake_pedal", C.brake_off, False),
    (
        "vehicle_stopped",
        g.vehicle_stopped,
        replace(FRAME, accel_pedal=0.0),
        "vehicle_speed_mps",
        C.stop_mps,
        False,
    ),
    (
        "vehicle_stopped (pedal)",
        g.vehicle_stopped,
        replace(FRAME, vehicle_speed_mps=0.0),
        "accel_pedal",
        C.accel_on,
        False,
    ),
    (
        "engine_up_to_idle",
        g.engine_up_to_idle,
        replace(FRAME, engine_running=True),
        "engine_speed_radps",
        C.idle_radps - C.slip_tol_radps,
        True,
    ),
    (
        "engine_can_fire (engine)",
        g.engine_can_fire,
        replace(FRAME, carrier_speed_radps=0.0),
        "engine_speed_radps",
        C.firing_radps,
        True,
    ),
    (
        "engine_can_fire (carrier)",
        g.engine_can_fire,
        replace(FRAME, engine_speed_radps=0.0),
        "carrier_speed_radps",
        C.firing_radps,
        True,
    ),
    (
        "hydraulic_launch_ready (pressure)",
        g.hydraulic_launch_ready,
        replace(FRAME, vehicle_speed_mps=0.0),
        "accumulator_pressure_pa",
        C.p_launch_pa,
        True,
    ),
    (
        "hydraulic_launch_ready (speed)",
        g.hydraulic_launch_ready,
        replace(FRAME, accumulator_pressure_pa=P_HIGH),
        "vehicle_speed_mps",
        C.hd_enter_max_mps,
        False,
    ),
    (
        "stopped_engine_off",
        g.stopped_engine_off,
        replace(FRAME, engine_running=False),
        "vehicle_speed_mps",
        C.stop_mps,
        False,
    ),
    (
        "crank_pressure_lost",
        g.crank_pressure_lost,
        FRAME,
        "accumulator_pressure_pa",
        C.p_motoring_off_pa,
        False,
    ),
    (
        "hydraulic_restart_wanted (crank pressure)",
        g.hydraulic_restart_wanted,
        replace(FRAME, engine_running=False, accel_pedal=1.0),
        "accumulator_pressure_pa",
        C.p_crank_pa,
        True,
    ),
    (
        "hydraulic_restart_wanted (reserve)",
        g.hydraulic_restart_wanted,
        replace(FRAME, engine_running=False, accel_pedal=0.0),
        "accumulator_pressure_pa",
        C.p_restart_pa,
        False,
    ),
    (
        "dynamic_start_possible (crank pressure)",
        g.dynamic_start_possible,
        replace(FRAME, engine_running=False, c1_locked=True),
        "accumulator_pressure_pa",
        C.p_crank_pa,
        True,
    ),
    (
        "dynamic_start_possible (room to pump, C1 open)",
        g.dynamic_start_possible,
        replace(FRAME, engine_running=False, c1_locked=False),
        "accumulator_pressure_pa",
        2.0 * C.p_pumping_off_pa - C.p_max_pa,
        False,
    ),
    (
        "hydraulic_drive_should_end (pressure)",
        g.hydraulic_drive_should_end,
        replace(FRAME, vehicle_speed_mps=1.0, accel_pedal=0.0),
        "accumulator_pressure_pa",
        C.p_launch_exit_pa,
        False,
    ),
    (
        "hybrid_window_entered (pressure)",
        g.hybrid_window_entered,
        HYBRID,
        "accumulator_pressure_pa",
        C.p_hybrid_enter_pa,
        True,
    ),
    (
        "hybrid_window_entered (high speed)",
        g.hybrid_window_entered,
        HYBRID_FAST,
        "vehicle_speed_mps",
        C.hybrid_max_mps,
        False,
    ),
]


@pytest.mark.parametrize(
    ("guard", "base", "field", "edge", "at_is_true"),
    [case[1:] for case in CASES],
    ids=[case[0] for case in CASES],
)
def test_guard_edge(
    guard: Callable[[SensorFrame, CompiledCalibration, Timers], bool],
    base: SensorFrame,
    field: str,
    edge: float,
    at_is_true: bool,
) -> None:
    t = Timers()

    def holds(x: float) -> bool:
        return guard(replace(base, **{field: x}), C, t)  # type: ignore[arg-type]

    below, above = math.nextafter(edge, -math.inf), math.nextafter(edge, math.inf)
    if at_is_true:  # x >= edge
        assert (holds(below), holds(edge), holds(above)) == (False, True, True)
    elif field == "vehicle_speed_mps" and guard is g.hybrid_window_entered:  # x <= edge
        assert (holds(below), holds(edge), holds(above)) == (True, True, False)
    else:  # x < edge
        assert (holds(below), holds(edge), holds(above)) == (True, False, False)


@pytest.mark.parametrize(
    ("guard", "ticks"),
    [
        (g.dwell_elapsed, C.mode_dwell_ticks),
        (g.tier_dwell_elapsed, C.tier_dwell_ticks),
        (g.hybrid_dwell_elapsed, C.hybrid_dwell_ticks),
    ],
)
def test_dwell_to_the_tick(
    guard: Callable[[SensorFrame, CompiledCalibration, Timers], bool], ticks: int
) -> None:
    t = Timers()
    t.ticks_in_mode = ticks - 1
    assert not guard(FRAME, C, t)
    t.ticks_in_mode = ticks
    assert guard(FRAME, C, t)


def test_hybrid_window_low_speed_edge() -> None:
    """v >= hybrid_min_speed_kmh, to the float step (in 1st, with hybrid_min_gear 1; the
    baseline's hybrid_min_gear 2 keeps 1st out)."""
    c1 = replace(C, hybrid_min_gear=1)
    t = Timers()
    edge = C.hybrid_min_mps
    got = tuple(
        g.hybrid_window_entered(replace(HYBRID_SLOW, vehicle_speed_mps=v), c1, t)
        for v in (math.nextafter(edge, -math.inf), edge, math.nextafter(edge, math.inf))
    )
    assert got == (False, True, True)
    assert C.hybrid_min_gear == 2
    assert not g.hybrid_window_entered(HYBRID_SLOW, C, t)


def test_hybrid_window_entry_needs_each_of_its_conditions() -> None:
    t = Timers()
    assert g.hybrid_window_entered(HYBRID, C, t)
    assert not g.hybrid_window_entered(replace(HYBRID, engine_running=False), C, t)
    assert not g.hybrid_window_entered(replace(HYBRID, gear=0), C, t)
    assert not g.hybrid_window_entered(replace(HYBRID, accel_pedal=0.0), C, t)
    assert not g.hybrid_window_entered(replace(HYBRID, c0_locked=False), C, t)
    assert not g.hybrid_window_entered(replace(HYBRID, c1_locked=False), C, t)
    t.hydraulics_inhibited = True
    assert not g.hybrid_window_entered(HYBRID, C, t)
    conv = CompiledCalibration.from_calibration(load_calibration("conventional"))
    assert not conv.hybrid
    assert not g.hybrid_window_entered(HYBRID, conv, Timers())


def test_hydraulic_drive_end_speed_edge_and_neutral() -> None:
    t = Timers()
    base = replace(FRAME, accumulator_pressure_pa=P_HIGH, accel_pedal=0.0)
    at = replace(base, vehicle_speed_mps=C.hd_max_mps)
    assert not g.hydraulic_drive_should_end(at, C, t)
    above = replace(base, vehicle_speed_mps=math.nextafter(C.hd_max_mps, math.inf))
    assert g.hydraulic_drive_should_end(above, C, t)
    # in neutral the demand reaches no wheel: no reason to end, and not known for the entry
    # (a shift under way: engine drive keeps the engine, trip-12-0404)
    neutral = replace(base, gear=0, vehicle_speed_mps=1.0, accel_pedal=1.0)
    assert not g.hydraulic_drive_should_end(neutral, C, t)
    assert not g.hydraulic_demand_ok(neutral, C, t)
    assert not g.hydraulic_demand_ok(replace(neutral, accel_pedal=0.0), C, t)
    # full pedal in gear at low pressure: more than the P/M has
    low = replace(base, accumulator_pressure_pa=C.p_launch_exit_pa + 1e5, accel_pedal=1.0)
    assert g.hydraulic_drive_should_end(replace(low, vehicle_speed_mps=1.0), C, t)
