"""The driving guards (controller/guards.py) at their torque and speed limits, to the bit.

Completes test_guard_edges.py: the hybrid window's exit (each of its conditions alone, its
speed and torque hysteresis bands, the P/M's ring torque and speed, the shift margin, the
dwell to the tick), the entry's torque limits, the hydraulic drive's demand limits against
the P/M's ring torque at full displacement (entry fraction and exit fraction), the dynamic
start's way out, and the guards that need the hydraulics or the engine. Where the compared
quantity is a product, the threshold's calibration field is set (``dataclasses.replace``) so
that it lies exactly on the quantity, then one floating-point step either side.

The demanded torques follow PHYSICS.md: the carrier torque is the wheel torque demand over the
overall ratio and the driveline efficiency, the engine's share in hybrid drive (C1 open, the
sun) is the carrier torque / (1 + beta), and the P/M's ring torque is beta x that.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest
from test_braking_guard_edges import _down, _solve, _up  # threshold helpers to the float step
from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.guards import Timers
from controller.modes import Fault
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
CONV = CompiledCalibration.from_calibration(load_calibration("conventional"))
Guard = Callable[[SensorFrame, CompiledCalibration, Timers], bool]
T = Timers()

# in the hybrid window, half pedal: pressure between entry and p_max, 16 km/h in 2nd (inside
# its shift lines), the engine coupled (C0 and C1 locked)
HYBRID = replace(
    FRAME,
    accel_pedal=0.5,
    accumulator_pressure_pa=0.5 * (C.p_hybrid_enter_pa + C.p_max_pa),
    vehicle_speed_mps=16.0 / 3.6,
    gear=2,
    c0_locked=True,
    c1_locked=True,
)
# hydraulic drive at half pedal, slow, accumulator half full, engine off
HYDRAULIC = replace(
    FRAME,
    accel_pedal=0.5,
    vehicle_speed_mps=2.0,
    engine_running=False,
    engine_speed_radps=0.0,
    c1_locked=True,
    c0_locked=True,
)


def _exact_engine_limit(
    f: SensorFrame, c: CompiledCalibration, factor: float
) -> tuple[CompiledCalibration, tuple[float, ...]]:
    """A calibration (the driveline efficiency nudged by a few ulps) whose engine share of the
    demand is exactly ``factor`` x a float limit, and the limits (lo, at, hi) about it."""
    eta = c.eta_driveline
    for k in range(200):
        for e in (eta, -eta):
            if k == 0 and e < 0:
                continue
            x = abs(e)
            for _ in range(k):
                x = _up(x) if e > 0 else _down(x)
            cx = replace(c, eta_driveline=x)
            te = _engine_nm(f, cx)
            limit = te / factor
            for cand in (_down(limit), limit, _up(limit)):
                if factor * cand == te:
                    lo, hi = cand, cand
                    while factor * lo >= te:
                        lo = _down(lo)
                    while factor * hi <= te:
                        hi = _up(hi)
                    return cx, (lo, cand, hi)
    raise AssertionError("no exact engine torque limit")


def _on(guard: Guard, f: SensorFrame, cals: tuple[Any, ...]) -> tuple[bool, ...]:
    return tuple(guard(f, c, T) for c in cals)


def _frames(base: SensorFrame, field: str, edge: float) -> tuple[SensorFrame, ...]:
    return tuple(replace(base, **{field: v}) for v in (_down(edge), edge, _up(edge)))  # type: ignore[arg-type]


def _over(
    guard: Guard, frames: tuple[SensorFrame, ...], c: CompiledCalibration = C
) -> tuple[bool, ...]:
    return tuple(guard(f, c, T) for f in frames)


def _carrier_nm(f: SensorFrame, c: CompiledCalibration = C) -> float:
    ratio = c.overall_ratio(f.gear)
    return c.wheel_torque_demand_nm(f.vehicle_speed_mps, f.accel_pedal) / (ratio * c.eta_driveline)


def _engine_nm(f: SensorFrame, c: CompiledCalibration = C) -> float:
    """The engine's (sun's) share of the carrier demand with C1 open."""
    return _carrier_nm(f, c) / (1.0 + c.beta)


# --- hybrid drive: the exit --------------------------------------------------------------------

# the exit's conditions one at a time: the other exit lines (shift margin, torque band, P/M
# speed) moved out of the way
ISO = replace(C, hybrid_shift_margin_mps=-1e9, hybrid_torque_hyst_nm=1e9, pm_speed_margin=1e3)


def test_inside_the_window_hybrid_drive_stays() -> None:
    assert g.hybrid_window_entered(HYBRID, C, T)
    assert not g.hybrid_window_left(HYBRID, C, T)
    assert not g.hybrid_relock_out_of_reach(HYBRID, C, T)


def test_hybrid_exit_each_condition_alone() -> None:
    t = Timers()
    t.hydraulics_inhibited = True
    assert g.hybrid_window_left(HYBRID, C, t)
    assert g.hybrid_relock_out_of_reach(HYBRID, C, t)
    edge = C.p_hybrid_exit_pa
    frames = _frames(HYBRID, "accumulator_pressure_pa", edge)
    assert _over(g.hybrid_window_left, frames) == (True, False, False)
    frames = _frames(HYBRID, "accel_pedal", C.accel_off)
    assert _over(g.hybrid_window_left, frames, ISO) == (True, False, False)
    # the engine stopped, or neutral (a gear change): left, and out of the P/M's reach
    for f in (replace(HYBRID, engine_running=False), replace(HYBRID, gear=0)):
        assert g.hybrid_window_left(f, C, T) and g.hybrid_relock_out_of_reach(f, C, T)


def test_hybrid_relock_out_of_reach_below_the_motoring_cutoff() -> None:
    frames = _frames(HYBRID, "accumulator_pressure_pa", C.p_motoring_off_pa)
    assert _over(g.hybrid_relock_out_of_reach, frames) == (True, False, False)
    assert C.p_motoring_off_pa < C.p_hybrid_exit_pa  # the window has ended long before


def test_hybrid_exit_speed_band() -> None:
    hyst = C.hybrid_speed_hyst_mps
    assert hyst > 0.0
    lo, hi = C.hybrid_min_mps - hyst, C.hybrid_max_mps + hyst
    frames = _frames(HYBRID, "vehicle_speed_mps", lo)
    assert _over(g.hybrid_window_left, frames, ISO) == (True, False, False)
    frames = _frames(HYBRID, "vehicle_speed_mps", hi)
    assert _over(g.hybrid_window_left, frames, ISO) == (False, False, True)
    # inside the band but outside the entry window: neither enters nor leaves (hysteresis)
    for v in (C.hybrid_min_mps - 0.5 * hyst, C.hybrid_max_mps + 0.5 * hyst):
        f = replace(HYBRID, vehicle_speed_mps=v)
        assert not g.hybrid_window_left(f, ISO, T) and not g.hybrid_window_entered(f, ISO, T)


def test_hybrid_exit_torque_band() -> None:
    """The engine's share below hybrid_min_engine_torque_nm - hysteresis or above
    hybrid_max_engine_torque_nm + hysteresis ends hybrid drive; inside the band it stays."""
    te = _engine_nm(HYBRID)
    band = C.hybrid_torque_hyst_nm
    assert band > 0.0
    c0 = replace(C, hybrid_shift_margin_mps=-1e9, pm_speed_margin=1e3)
    xs = _solve(lambda x: x - band, te, te + band)
    cals = tuple(replace(c0, hybrid_min_engine_nm=x) for x in xs)
    assert _on(g.hybrid_window_left, HYBRID, cals) == (False, False, True)
    xs = _solve(lambda x: x + band, te, te - band)
    cals = tuple(replace(c0, hybrid_max_engine_nm=x) for x in xs)
    assert _on(g.hybrid_window_left, HYBRID, cals) == (True, False, False)


def test_hybrid_exit_when_the_pm_cannot_balance_the_engine() -> None:
    te = _engine_nm(HYBRID)
    dp = HYBRID.accumulator_pressure_pa - C.reservoir_pa
    ring_nm = C.beta * te
    ks = _solve(lambda k: k * dp, ring_nm, ring_nm / dp)
    cals = tuple(replace(C, k_pm_nm_per_pa=k) for k in ks)
    assert _on(g.hybrid_window_left, HYBRID, cals) == (True, False, False)


def _pm_radps(f: SensorFrame, c: CompiledCalibration = C) -> float:
    return c.gearbox_input_radps(f.vehicle_speed_mps, f.gear) * (1.0 + c.beta) / c.beta


def test_hybrid_pm_speed_limits() -> None:
    """Entry up to 0.9, exit above 0.95 of the shift gate's P/M speed limit (pm_speed_margin x
    the maximum speed, where the gate forces an upshift), judged with the engine at rest."""
    w = _pm_radps(HYBRID)
    for factor, guard, want in (
        (0.9, g.hybrid_window_entered, (False, True, True)),
        (0.95, g.hybrid_window_left, (True, False, False)),
    ):
        ms = _solve(
            lambda m, k=factor: k * m * C.pm_max_speed_radps,
            w,
            w / factor / C.pm_max_speed_radps,
        )
        cals = tuple(replace(C, pm_speed_margin=m) for m in ms)
        assert _on(guard, HYBRID, cals) == want, factor


def _up_line_mps(f: SensorFrame, c: CompiledCalibration = C) -> float:
    lo, hi = c.up_mps[f.gear - 1]
    return lo + (hi - lo) * f.accel_pedal


def test_hybrid_shift_margin() -> None:
    """Entry only twice hybrid_shift_margin_kmh inside the gear's shift speeds (at the pedal),
    exit within once that margin: a gear change is made in engine drive. At 16 km/h in 2nd
    the downshift line is the nearer; at 24 km/h the upshift line."""
    lo, hi = C.down_mps[HYBRID.gear - 2]
    below = HYBRID.vehicle_speed_mps - (lo + (hi - lo) * HYBRID.accel_pedal)
    assert 0.0 < below < _up_line_mps(HYBRID) - HYBRID.vehicle_speed_mps
    fast = replace(HYBRID, vehicle_speed_mps=24.0 / 3.6)
    room = _up_line_mps(fast) - fast.vehicle_speed_mps
    assert 0.0 < room < fast.vehicle_speed_mps - (lo + (hi - lo) * fast.accel_pedal)
    c0 = replace(C, pm_speed_margin=1e3)  # 24 km/h in 2nd: the P/M's speed out of the way
    for f, r in ((HYBRID, below), (fast, room)):
        ms = _solve(lambda m: 2.0 * m, r, 0.5 * r)
        cals = tuple(replace(c0, hybrid_shift_margin_mps=m) for m in ms)
        assert _on(g.hybrid_window_entered, f, cals) == (True, True, False)
        ms = _solve(lambda m: m, r, r)
        cals = tuple(replace(c0, hybrid_shift_margin_mps=m) for m in ms)
        assert _on(g.hybrid_window_left, f, cals) == (False, False, True)


# --- hybrid drive: the entry's torque limits -------------------------------------------------


def test_hybrid_entry_within_the_engine_torque_window() -> None:
    te = _engine_nm(HYBRID)
    cals = tuple(replace(C, hybrid_max_engine_nm=x) for x in (_down(te), te, _up(te)))
    assert _on(g.hybrid_window_entered, HYBRID, cals) == (False, True, True)
    cals = tuple(replace(C, hybrid_min_engine_nm=x) for x in (_down(te), te, _up(te)))
    assert _on(g.hybrid_window_entered, HYBRID, cals) == (True, True, False)


def test_hybrid_entry_up_to_0_9_of_the_pm_ring_torque() -> None:
    te = _engine_nm(HYBRID)
    dp = HYBRID.accumulator_pressure_pa - C.reservoir_pa
    ring_nm = C.beta * te
    ks = _solve(lambda k: 0.9 * (k * dp), ring_nm, ring_nm / (0.9 * dp))
    cals = tuple(replace(C, k_pm_nm_per_pa=k) for k in ks)
    assert _on(g.hybrid_window_entered, HYBRID, cals) == (False, True, True)


def test_hybrid_entry_needs_the_engine_coupled() -> None:
    """Entered from engine drive only with C0 and C1 locked (C2 is engaged before C1 opens)."""
    assert not g.hybrid_window_entered(replace(HYBRID, c0_locked=False), C, T)
    assert not g.hybrid_window_entered(replace(HYBRID, c1_locked=False), C, T)


def test_hybrid_dwell_to_the_tick() -> None:
    assert C.hybrid_dwell_ticks == 100
    t = Timers()
    t.ticks_in_mode = C.hybrid_dwell_ticks - 1
    assert not g.hybrid_dwell_elapsed(HYBRID, C, t)
    t.ticks_in_mode = C.hybrid_dwell_ticks
    assert g.hybrid_dwell_elapsed(HYBRID, C, t)


# an overdrive top gear with a 1:1 final drive: the overall ratio is below 1, still a gear
OVERDRIVE = replace(C, final_drive=1.0)


def test_overall_ratio_below_one_is_still_a_gear() -> None:
    top = replace(HYBRID, gear=C.n_gears, accel_pedal=0.04)
    assert 0.0 < OVERDRIVE.overall_ratio(top.gear) < 1.0
    te = _engine_nm(top, OVERDRIVE)
    assert te > 0.0
    # the hybrid window's engine torque limits in that gear (its other lines moved away)
    od = replace(
        OVERDRIVE,
        hybrid_min_engine_nm=0.0,
        hybrid_min_mps=0.0,
        hybrid_max_mps=100.0,
        hybrid_shift_margin_mps=-1e9,
        pm_speed_margin=1e3,
    )
    cals = tuple(replace(od, hybrid_max_engine_nm=x) for x in (_down(te), te))
    assert _on(g.hybrid_window_entered, top, cals) == (False, True)
    c, limits = _exact_engine_limit(top, od, 1.0)
    cals = tuple(replace(c, hybrid_max_engine_nm=x - c.hybrid_torque_hyst_nm) for x in limits)
    assert _on(g.hybrid_window_left, top, cals) == (True, False, False)
    # the hydraulic drive's demand limits in that gear
    slow = replace(HYDRAULIC, gear=C.n_gears)
    carrier = _carrier_nm(slow, OVERDRIVE)
    assert carrier > 0.0
    pm = OVERDRIVE.pm_max_ring_nm(slow.accumulator_pressure_pa)
    fr = _solve(lambda x: x * pm, carrier, carrier / pm)
    cals = tuple(replace(OVERDRIVE, hd_enter_torque_fraction=x) for x in fr)
    assert _on(g.hydraulic_demand_ok, slow, cals) == (False, True, True)
    # the exit line also counts what the P/M spends on the engine it turns
    end = carrier + _turned_engine_nm(slow, OVERDRIVE)
    fr = _solve(lambda x: x * pm, end, end / pm)
    cals = tuple(replace(OVERDRIVE, hd_max_torque_fraction=x) for x in fr)
    assert _on(g.hydraulic_drive_should_end, slow, cals) == (True, False, False)


# --- hydraulic drive: demand against the P/M ------------------------------------------------


def test_hydraulic_entry_demand_up_to_its_fraction_of_the_pm() -> None:
    carrier = _carrier_nm(HYDRAULIC)
    pm = C.pm_max_ring_nm(HYDRAULIC.accumulator_pressure_pa)
    assert 0.0 < carrier < pm
    fr = _solve(lambda x: x * pm, carrier, carrier / pm)
    cals = tuple(replace(C, hd_enter_torque_fraction=x) for x in fr)
    assert _on(g.hydraulic_demand_ok, HYDRAULIC, cals) == (False, True, True)


def _turned_engine_nm(f: SensorFrame, c: CompiledCalibration) -> float:
    """What the P/M spends on the engine it turns: its drag and, at idle speed, accessories."""
    return c.drag_nm_at(f.engine_speed_radps) + c.accessory_nm_at(
        f.engine_speed_radps, f.engine_running
    )


def test_hydraulic_drive_ends_above_its_fraction_of_the_pm() -> None:
    """The demand plus the engine the P/M turns against the fraction of its torque (trips
    0182, 0489, 0028: at full pedal the P/M at 185-220 bar netted half the engine's torque)."""
    carrier = _carrier_nm(HYDRAULIC) + _turned_engine_nm(HYDRAULIC, C)
    assert _turned_engine_nm(HYDRAULIC, C) > 0.0
    pm = C.pm_max_ring_nm(HYDRAULIC.accumulator_pressure_pa)
    fr = _solve(lambda x: x * pm, carrier, carrier / pm)
    cals = tuple(replace(C, hd_max_torque_fraction=x) for x in fr)
    assert _on(g.hydraulic_drive_should_end, HYDRAULIC, cals) == (True, False, False)


def test_hydraulic_drive_end_conditions_each_alone() -> None:
    light = replace(HYDRAULIC, accel_pedal=0.1)  # a demand the P/M has even at the exit pressure
    assert not g.hydraulic_drive_should_end(light, C, T)
    frames = _frames(light, "accumulator_pressure_pa", C.p_launch_exit_pa)
    assert _over(g.hydraulic_drive_should_end, frames) == (True, False, False)
    frames = _frames(light, "vehicle_speed_mps", C.hd_max_mps)
    assert _over(g.hydraulic_drive_should_end, frames) == (False, False, True)


# --- dynamic start and restart ---------------------------------------------------------------


def test_dynamic_start_out_of_reach() -> None:
    # moving in gear above idle speed at the gearbox input: may run coupled, can fire
    v_idle = C.idle_radps * C.wheel_radius_m / C.overall_ratio(FRAME.gear)
    moving = replace(HYDRAULIC, vehicle_speed_mps=1.5 * v_idle, accel_pedal=0.0)
    moving = replace(moving, carrier_speed_radps=C.gearbox_input_radps(moving.vehicle_speed_mps, 2))
    assert g.engine_can_run_coupled(moving, C, T) and g.engine_can_fire(moving, C, T)
    assert not g.dynamic_start_out_of_reach(moving, C, T)
    # too slow to run coupled, no demand: out of reach however fast the engine turns
    crawl = replace(moving, vehicle_speed_mps=0.3 * v_idle, engine_speed_radps=C.firing_radps)
    assert not g.engine_can_run_coupled(crawl, C, T)
    assert g.engine_cannot_run_coupled(crawl, C, T)
    assert g.dynamic_start_out_of_reach(crawl, C, T)
    # standing (below the stop speed) but lugging is allowed (demand above the coupled minimum):
    # out of reach only while nothing turns the engine to firing speed
    # (without the coupled firing floor: in gear just above the stop speed the gearbox input is
    # below it, and below it a moving bus is out of reach too: engine drive takes over)
    c = replace(C, coupled_min_nm=0.0, coupled_fire_radps=0.0)
    rest = replace(HYDRAULIC, carrier_speed_radps=0.0, engine_speed_radps=0.0)
    frames = _frames(rest, "vehicle_speed_mps", C.stop_mps)
    assert _over(g.dynamic_start_out_of_reach, frames, c) == (True, False, False)
    floor = replace(C, coupled_min_nm=0.0)
    assert _over(g.dynamic_start_out_of_reach, frames, floor) == (True, True, True)
    turned = replace(rest, vehicle_speed_mps=0.0, carrier_speed_radps=C.firing_radps)
    assert not g.dynamic_start_out_of_reach(turned, c, T)
    turned = replace(rest, vehicle_speed_mps=0.0, engine_speed_radps=C.firing_radps)
    assert not g.dynamic_start_out_of_reach(turned, c, T)


def _inhibited() -> Timers:
    t = Timers()
    t.hydraulics_inhibited = True
    return t


@pytest.mark.parametrize(
    ("guard", "frame"),
    [
        (g.hydraulic_launch_ready, replace(HYDRAULIC, vehicle_speed_mps=0.0)),
        (
            g.hydraulic_restart_wanted,
            replace(HYDRAULIC, vehicle_speed_mps=0.0, accel_pedal=1.0),
        ),
        (g.dynamic_start_possible, HYDRAULIC),
    ],
    ids=["hydraulic_launch_ready", "hydraulic_restart_wanted", "dynamic_start_possible"],
)
def test_needs_the_hydraulics(guard: Guard, frame: SensorFrame) -> None:
    assert guard(frame, C, Timers())
    assert not guard(frame, C, _inhibited())
    assert not guard(frame, CONV, Timers())


@pytest.mark.parametrize(
    ("guard", "frame"),
    [
        (
            g.hydraulic_restart_wanted,
            replace(HYDRAULIC, vehicle_speed_mps=0.0, accel_pedal=1.0),
        ),
        (g.dynamic_start_possible, HYDRAULIC),
    ],
    ids=["hydraulic_restart_wanted", "dynamic_start_possible"],
)
def test_only_with_the_engine_stopped(guard: Guard, frame: SensorFrame) -> None:
    assert guard(frame, C, T)
    running = replace(frame, engine_running=True, engine_speed_radps=C.idle_radps)
    assert not guard(running, C, T)


def test_engine_up_to_idle_needs_it_running() -> None:
    f = replace(FRAME, engine_speed_radps=C.idle_radps, engine_running=True)
    assert g.engine_up_to_idle(f, C, T)
    assert not g.engine_up_to_idle(replace(f, engine_running=False), C, T)


# --- faults and the Timers record --------------------------------------------------------------


def test_fault_active_and_healed_for_every_fault_bit() -> None:
    t = Timers()
    assert not g.fault_active(FRAME, C, t) and g.faults_healed(FRAME, C, t)
    for fault in Fault:
        if not fault:
            continue
        t.active_faults = int(fault)
        assert g.fault_active(FRAME, C, t) and not g.faults_healed(FRAME, C, t), fault
    t.active_faults = int(Fault.SENSOR_MISSING | Fault.ENGINE_NO_FIRE)
    assert g.fault_active(FRAME, C, t) and not g.faults_healed(FRAME, C, t)


def test_a_fresh_timers_record_is_the_entry_tick_with_nothing_in_force() -> None:
    """Timers(): ticks_in_mode 0 (the entry tick), no fault's reaction in force, hydraulics
    not inhibited, as its table says."""
    t = Timers()
    assert not g.dwell_elapsed(FRAME, replace(C, mode_dwell_ticks=1), t)
    assert g.dwell_elapsed(FRAME, replace(C, mode_dwell_ticks=0), t)
    assert not g.tier_dwell_elapsed(FRAME, replace(C, tier_dwell_ticks=1), t)
    assert g.faults_healed(FRAME, C, t) and not g.fault_active(FRAME, C, t)
    assert not g.hydraulics_inhibited(FRAME, C, t)
    assert g.hydraulic_launch_ready(replace(HYDRAULIC, vehicle_speed_mps=0.0), C, t)


def test_key_guards() -> None:
    on, off = replace(FRAME, key_on=True), replace(FRAME, key_on=False)
    assert g.key_off(off, C, T) and not g.key_off(on, C, T)
    assert g.key_on(on, C, T) and not g.key_on(off, C, T)


def test_hydraulic_restart_wanted_from_the_accelerator_threshold() -> None:
    # reserve still above the restart pressure: only the driver's accelerator wants it
    base = replace(HYDRAULIC, vehicle_speed_mps=0.0, accumulator_pressure_pa=C.p_restart_pa)
    assert C.p_restart_pa >= C.p_crank_pa
    frames = _frames(base, "accel_pedal", C.accel_on)
    assert _over(g.hydraulic_restart_wanted, frames) == (False, True, True)


def test_in_neutral_nothing_is_demanded() -> None:
    """Gear 0 (neutral, or a shift in progress): no carrier demand reaches the wheels, so none
    is compared with the P/M's or the engine's limits, whatever the calibration allows."""
    neutral = replace(HYDRAULIC, gear=0, accel_pedal=1.0)
    # the P/M has no torque at all at the reservoir pressure, and still none is asked of it
    drained = replace(neutral, accumulator_pressure_pa=C.reservoir_pa)
    assert C.pm_max_ring_nm(drained.accumulator_pressure_pa) == 0.0
    # but the entry from engine drive is refused in neutral: the demand of the gear being
    # engaged is not known (a shift under way; campaign trip-12-0404)
    assert not g.hydraulic_demand_ok(drained, C, T)
    assert not g.hydraulic_demand_ok(replace(neutral, accel_pedal=0.0), C, T)
    # lugging allowed from no demand at all (its lower bound): "enough demand" holds with none
    any_demand = replace(C, coupled_min_nm=0.0)
    assert g.engine_can_run_coupled(replace(neutral, vehicle_speed_mps=0.0), any_demand, T)
    assert not g.engine_can_run_coupled(replace(neutral, vehicle_speed_mps=0.0), C, T)
    # hybrid drive in neutral (a gear change): the P/M cannot govern the engine, it ends at
    # once (hybrid_exit_unsynchronised) and engine drive synchronises C1 itself
    hybrid = replace(HYBRID, gear=0)
    assert g.hybrid_window_left(hybrid, C, T) and g.hybrid_relock_out_of_reach(hybrid, C, T)
