"""The braking guards (controller/guards.py, "braking") at each threshold, to the bit, both sides.

Each guard is evaluated on a frame in which its other conditions hold, with the threshold of
the condition under test set (``dataclasses.replace`` on the compiled calibration) so that the
compared quantity lies exactly on it, and one floating-point step either side: a comparison
whose boundary moves (``>=`` to ``>``) or flips, a dropped ``not``, or a constant changed in
the compared expression fails here. Which side the threshold belongs to is the docstrings' and
the calibration's ("regeneration may start at or above regen_enter_speed", "ends below
regen_min_speed", "ends at or above p_max - margin", hysteresis bands around z1 and z2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest
from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import G_MPS2, CompiledCalibration
from controller.guards import Timers
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
CONV = CompiledCalibration.from_calibration(load_calibration("conventional"))
Guard = Callable[[SensorFrame, CompiledCalibration, Timers], bool]

# regenerating at a steady speed well inside every window: room in the accumulator, C2 locked
BRAKING = replace(FRAME, brake_pedal=0.5)
P_ENTRY = 2.0 * C.p_pumping_off_pa - C.p_max_pa  # regeneration's entry pressure (hysteresis)
Z0 = C.decel_demand_mps2(BRAKING.brake_pedal) / G_MPS2  # braking intensity of BRAKING


def _cal(**fields: Any) -> CompiledCalibration:
    """The baseline with some compiled fields set."""
    return replace(C, **fields)


def _down(x: float) -> float:
    return math.nextafter(x, -math.inf)


def _up(x: float) -> float:
    return math.nextafter(x, math.inf)


def _solve(expr: Callable[[float], float], target: float, x0: float) -> tuple[float, ...]:
    """Threshold parameters (lo, at, hi) near x0 with expr(lo) < target == expr(at) <
    expr(hi), each the nearest float to ``at`` doing so (expr increasing)."""
    x = x0
    for _ in range(64):
        y = expr(x)
        if y == target:
            break
        x = _up(x) if y < target else _down(x)
    else:
        raise AssertionError(f"no exact threshold for {target!r} near {x0!r}")
    lo = hi = x
    while expr(lo) >= target:
        lo = _down(lo)
    while expr(hi) <= target:
        hi = _up(hi)
    return lo, x, hi


def _sweep(guard: Guard, frames: tuple[SensorFrame, ...], c: Any = C) -> tuple[bool, ...]:
    t = Timers()
    return tuple(guard(f, c, t) for f in frames)


def _at(guard: Guard, f: SensorFrame, cals: tuple[Any, ...]) -> tuple[bool, ...]:
    """The guard on one frame under three calibrations (threshold below, at, above it)."""
    t = Timers()
    return tuple(guard(f, c, t) for c in cals)


def _around(field: str, value: float) -> tuple[Any, ...]:
    """Three calibrations with ``field`` one step below, at and one step above ``value``."""
    return tuple(_cal(**{field: v}) for v in (_down(value), value, _up(value)))


def _frames(base: SensorFrame, field: str, edge: float) -> tuple[SensorFrame, ...]:
    return tuple(replace(base, **{field: v}) for v in (_down(edge), edge, _up(edge)))  # type: ignore[arg-type]


# --- regeneration's pressure and speed window, entry and exit -------------------------------


def test_regen_possible_pressure_window_both_ends() -> None:
    # room in the accumulator: below the entry pressure, not at it
    assert _sweep(g.regen_possible, _frames(BRAKING, "accumulator_pressure_pa", P_ENTRY)) == (
        True,
        False,
        False,
    )
    # C2 locked: above p_min, not at it
    locked = replace(BRAKING, c2_locked=True)
    assert _sweep(g.regen_possible, _frames(locked, "accumulator_pressure_pa", C.p_min_pa)) == (
        False,
        False,
        True,
    )
    # C2 open: the free shaft must be motored up first, so above the motoring cut-off
    free = replace(BRAKING, c2_locked=False)
    edge = C.p_motoring_off_pa
    assert _sweep(g.regen_possible, _frames(free, "accumulator_pressure_pa", edge)) == (
        False,
        False,
        True,
    )
    # between the two lower bounds the C2 state decides
    between = 0.5 * (C.p_min_pa + C.p_motoring_off_pa)
    assert g.regen_possible(replace(locked, accumulator_pressure_pa=between), C, Timers())
    assert not g.regen_possible(replace(free, accumulator_pressure_pa=between), C, Timers())


def test_regen_possible_speed_at_or_above_the_entry_speed() -> None:
    frames = _frames(BRAKING, "vehicle_speed_mps", C.regen_enter_mps)
    assert _sweep(g.regen_possible, frames) == (False, True, True)


def test_regen_possible_needs_the_hydraulics() -> None:
    assert g.regen_possible(BRAKING, C, Timers())
    t = Timers()
    t.hydraulics_inhibited = True
    assert not g.regen_possible(BRAKING, C, t)
    assert not CONV.hydraulics
    assert not g.regen_possible(BRAKING, CONV, Timers())


def test_regen_lost_at_the_pumping_cut_off_and_below_the_minimum_speed() -> None:
    frames = _frames(BRAKING, "accumulator_pressure_pa", C.p_pumping_off_pa)
    assert _sweep(g.regen_lost, frames) == (False, True, True)
    frames = _frames(BRAKING, "vehicle_speed_mps", C.regen_min_mps)
    assert _sweep(g.regen_lost, frames) == (True, False, False)
    # and in between entry and exit (the hysteresis bands) neither entry nor exit
    mid = replace(
        BRAKING,
        accumulator_pressure_pa=0.5 * (P_ENTRY + C.p_pumping_off_pa),
        vehicle_speed_mps=0.5 * (C.regen_min_mps + C.regen_enter_mps),
    )
    assert not g.regen_lost(mid, C, Timers()) and not g.regen_possible(mid, C, Timers())


def test_regen_lost_without_the_hydraulics() -> None:
    assert not g.regen_lost(BRAKING, C, Timers())
    t = Timers()
    t.hydraulics_inhibited = True
    assert g.regen_lost(BRAKING, C, t)
    assert g.regen_lost(BRAKING, CONV, Timers())


# --- the C1-open tiers' preconditions ---------------------------------------------------------


def test_sun_reaction_at_the_minimum_ring_torque() -> None:
    reaction = C.beta * C.reaction_margin * C.drag_nm_at(BRAKING.engine_speed_radps)
    cals = _around("min_regen_ring_nm", reaction)
    assert _at(g.sun_reaction_available, BRAKING, cals) == (True, True, False)
    assert _at(g.sun_reaction_lost, BRAKING, cals) == (False, False, True)
    # an engine at rest reacts with its breakaway torque
    rest = replace(BRAKING, engine_speed_radps=0.0, engine_running=False)
    breakaway = C.beta * C.reaction_margin * C.breakaway_nm
    assert _at(g.sun_reaction_available, rest, _around("min_regen_ring_nm", breakaway)) == (
        True,
        True,
        False,
    )


def _top_gear_ring_radps(v: float) -> float:
    carrier = v / C.wheel_radius_m * C.overall_ratio(C.n_gears)
    return carrier * (1.0 + C.beta) / C.beta


def test_ring_speed_allows_c1_open_in_top_gear_up_to_the_margin() -> None:
    top = replace(BRAKING, gear=C.n_gears, vehicle_speed_mps=15.0)
    ring = _top_gear_ring_radps(top.vehicle_speed_mps)
    # the P/M's speed limit (with the gear choice's margin) exactly at the C1-open ring speed
    limits = _solve(lambda x: C.pm_speed_margin * x, ring, ring / C.pm_speed_margin)
    cals = tuple(replace(C, pm_max_speed_radps=x) for x in limits)
    assert _at(g.ring_speed_allows_c1_open, top, cals) == (False, True, True)


@pytest.mark.parametrize("gear", range(1, C.n_gears + 1))
def test_ring_speed_limits_c1_open_in_every_gear(gear: int) -> None:
    # in the gear engaged, not only in top gear: below it the C1-open tier used to be entered
    # and the gear choice shifted up to make room for the P/M (Manhattan, 3 -> 4 at 38 km/h as
    # braking began), leaving the high tier short of P/M torque in 4th for the rest of the stop
    ratio = C.overall_ratio(gear)
    v_limit = C.pm_speed_margin * C.pm_max_speed_radps * C.beta / (1.0 + C.beta)
    v_limit *= C.wheel_radius_m / ratio
    for v, allowed in ((0.99 * v_limit, True), (1.01 * v_limit, False)):
        frame = replace(BRAKING, gear=gear, vehicle_speed_mps=v)
        assert g.ring_speed_allows_c1_open(frame, C, Timers()) is allowed


def test_c1_relockable_at_the_c1_open_minimum_speed() -> None:
    w = C.gearbox_input_radps(BRAKING.vehicle_speed_mps, BRAKING.gear)
    cals = _around("c1_open_min_radps", w)
    assert _at(g.c1_relockable, BRAKING, cals) == (True, True, False)
    assert _at(g.c1_not_relockable, BRAKING, cals) == (False, False, True)


def test_regen_spares_engine_at_the_relock_speed_or_with_the_engine_off() -> None:
    w = C.gearbox_input_radps(BRAKING.vehicle_speed_mps, BRAKING.gear)
    # a tap: no stop horizon (the braking to rest is the next test's)
    cals = tuple(replace(c, regen_stop_horizon_s=0.0) for c in _around("c1_relock_radps", w))
    assert BRAKING.engine_running
    assert _at(g.regen_spares_engine, BRAKING, cals) == (True, True, False)
    off = replace(BRAKING, engine_running=False, engine_speed_radps=0.0)
    assert _at(g.regen_spares_engine, off, cals) == (True, True, True)


def test_regen_spares_engine_below_the_relock_speed_for_a_braking_to_rest() -> None:
    """Below the relock speed with the engine running: regeneration when the bus, braked,
    decelerates (measured) to rest within regen_stop_horizon_s (campaign trip-12-0002); not
    while it holds its speed (a downhill creep's brake, trips 0410, 0342), not with the
    horizon at 0, not below the brake-on threshold, not below the restart pressure (trip 0153)."""
    w = C.gearbox_input_radps(BRAKING.vehicle_speed_mps, BRAKING.gear)
    crawl = replace(C, c1_relock_radps=_up(w))  # BRAKING is below the relock speed
    decel = 0.8
    t_rest = BRAKING.vehicle_speed_mps / decel
    t = Timers()
    t.vehicle_accel_mps2 = -decel
    assert C.regen_stop_horizon_s > 0.0 and BRAKING.accumulator_pressure_pa >= C.p_restart_pa
    for h, expected in ((0.999 * t_rest, False), (1.001 * t_rest, True)):
        c = replace(crawl, regen_stop_horizon_s=h)
        assert g.regen_spares_engine(BRAKING, c, t) is expected
        assert g.braking_stops_the_bus(BRAKING, c, t) is expected
    c = replace(crawl, regen_stop_horizon_s=1e9)
    assert g.braking_stops_the_bus(BRAKING, c, t)
    assert not g.braking_stops_the_bus(BRAKING, replace(c, regen_stop_horizon_s=0.0), t)
    assert not g.braking_stops_the_bus(replace(BRAKING, brake_pedal=_down(C.brake_on)), c, t)
    low = replace(BRAKING, accumulator_pressure_pa=_down(C.p_restart_pa))
    assert not g.braking_stops_the_bus(low, c, t)
    steady = Timers()  # holding its speed: no deceleration measured
    assert not g.braking_stops_the_bus(BRAKING, c, steady)


def test_c1_relock_due_below_the_relock_speed_moving_forwards_in_gear() -> None:
    w = C.gearbox_input_radps(BRAKING.vehicle_speed_mps, BRAKING.gear)
    cals = _around("c1_relock_radps", w)
    assert _at(g.c1_relock_due, BRAKING, cals) == (False, False, True)
    t = Timers()
    # in neutral (gearbox input 0) or rolling backwards there is nothing to relock to
    assert not g.c1_relock_due(replace(BRAKING, gear=0), C, t)
    assert not g.c1_relock_due(replace(BRAKING, vehicle_speed_mps=0.0), C, t)
    for w_gbin in (-0.5, -1.5):
        back = replace(BRAKING, vehicle_speed_mps=w_gbin / C.gearbox_input_radps(1.0, BRAKING.gear))
        assert not g.c1_relock_due(back, C, t)
    # barely moving forwards in gear (gearbox input within 1 rad/s of rest): due
    for w_gbin in (0.5, 1.0, 1.5):
        slow = replace(BRAKING, vehicle_speed_mps=w_gbin / C.gearbox_input_radps(1.0, BRAKING.gear))
        assert g.c1_relock_due(slow, C, t)


# --- braking intensity: thresholds and hysteresis bands --------------------------------------


def test_z_reaches_z1_at_z1() -> None:
    assert _at(g.z_reaches_z1, BRAKING, _around("z1", Z0)) == (True, True, False)


@pytest.mark.parametrize(
    ("guard", "field", "sign", "at_is_true"),
    [
        (g.z_above_z1_band, "z1", 1.0, True),
        (g.z_below_z1_band, "z1", -1.0, False),
        (g.z_above_z2_band, "z2", 1.0, True),
        (g.z_below_z2_band, "z2", -1.0, False),
    ],
)
def test_band_edges(guard: Guard, field: str, sign: float, at_is_true: bool) -> None:
    """z exactly on z +- z_half_hyst: the upper band edge belongs to "above", the lower edge
    to neither (below is strict)."""
    h = C.z_half_hyst
    assert h > 0.0
    edges = _solve(lambda x: x + sign * h, Z0, Z0 - sign * h)
    cals = tuple(_cal(**{field: x}) for x in edges)  # z above, on, below the band edge
    if at_is_true:
        assert _at(guard, BRAKING, cals) == (True, True, False)
    else:
        assert _at(guard, BRAKING, cals) == (False, False, True)


@pytest.mark.parametrize("field", ["z1", "z2"])
def test_inside_a_band_neither_up_nor_down(field: str) -> None:
    above = {"z1": g.z_above_z1_band, "z2": g.z_above_z2_band}[field]
    below = {"z1": g.z_below_z1_band, "z2": g.z_below_z2_band}[field]
    h = C.z_half_hyst
    t = Timers()
    for offset in (-0.9 * h, -0.5 * h, 0.0, 0.5 * h, 0.9 * h):
        c = _cal(**{field: Z0 - offset})  # z = threshold + offset
        assert not above(BRAKING, c, t) and not below(BRAKING, c, t), offset
    assert above(BRAKING, _cal(**{field: Z0 - 1.1 * h}), t)
    assert below(BRAKING, _cal(**{field: Z0 + 1.1 * h}), t)


def test_high_tier_wanted_at_z2() -> None:
    assert not C.high_tier_while_c1_locked
    locked = replace(BRAKING, c1_locked=True)
    for f in (BRAKING, locked):  # as calibrated, C1's state does not matter
        assert _at(g.high_tier_wanted, f, _around("z2", Z0)) == (True, True, False)


@pytest.mark.parametrize("gear", range(1, C.n_gears + 1))
def test_high_tier_wanted_below_z2_where_the_c1_open_ring_would_over_speed(gear: int) -> None:
    # z far below z2: the high tier only where no C1-open tier may be entered for the P/M's
    # speed (braking began with friction alone there: Manhattan 42 s, 0.77 MJ at 38-40 km/h)
    c = replace(C, z2=2.0 * Z0)
    v_limit = C.pm_speed_margin * C.pm_max_speed_radps * C.beta / (1.0 + C.beta)
    v_limit *= C.wheel_radius_m / C.overall_ratio(gear)
    for v, wanted in ((0.99 * v_limit, False), (1.01 * v_limit, True)):
        frame = replace(BRAKING, gear=gear, vehicle_speed_mps=v)
        assert g.high_tier_wanted(frame, c, Timers()) is wanted


def test_high_tier_while_c1_locked_from_its_speed_floor() -> None:
    v = BRAKING.vehicle_speed_mps
    c = replace(C, high_tier_while_c1_locked=True, z2=2.0 * Z0)  # z far below z2
    cals = tuple(replace(c, high_tier_while_c1_locked_min_mps=x) for x in (_down(v), v, _up(v)))
    locked = replace(BRAKING, c1_locked=True)
    assert _at(g.high_tier_wanted, locked, cals) == (True, True, False)
    assert _at(g.high_tier_wanted, BRAKING, cals) == (False, False, False)  # C1 open
    # z at z2 still wants it, whatever C1 and the speed
    fast_floor = replace(c, z2=Z0, high_tier_while_c1_locked_min_mps=2.0 * v)
    assert g.high_tier_wanted(BRAKING, fast_floor, Timers())
    assert g.high_tier_wanted(locked, fast_floor, Timers())


def test_c1_open_tiers_allowed_below_the_c1_locked_speed_floor() -> None:
    v = BRAKING.vehicle_speed_mps
    assert g.c1_open_tiers_allowed(BRAKING, C, Timers())  # not so calibrated: always
    for floor in (_down(v), v, _up(v)):
        assert g.c1_open_tiers_allowed(
            BRAKING, replace(C, high_tier_while_c1_locked_min_mps=floor), Timers()
        )
    c = replace(C, high_tier_while_c1_locked=True)
    cals = tuple(replace(c, high_tier_while_c1_locked_min_mps=x) for x in (_down(v), v, _up(v)))
    assert _at(g.c1_open_tiers_allowed, BRAKING, cals) == (False, False, True)
