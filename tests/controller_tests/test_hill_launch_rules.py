"""Hill launches of a heavy bus (campaign trips 0413, 0418 of seed 12; docs/campaign.md,
Findings): the rules that let the hybrid launch as strongly as the conventional bus does, each
on its own, to the edge.

| rule | where | what it does |
|---|---|---|
| slip rather than lug | ``CompiledCalibration.lug_limited``, ``controller.launch.c0_launch`` | engine drive with C0 locked below the launch speed, where the engine at full throttle gives less than a slipping C0 at the launch speed would, lets C0 slip (and does not lock it there) |
| a hydraulic launch that holds the grade | ``guards.hydraulic_launch_holds_grade``, the standstill policy | no hydraulic launch, and no engine stop at standstill for one, with a P/M that cannot give the launch hold torque in 1st |
| no launch into its own exit | ``guards.hydraulic_drive_can_carry`` | no hydraulic launch for a demand hydraulic drive would end on at once |
| the engine outpowers the P/M | ``guards.engine_outpowers_pm``, ``guards.pm_not_outpowered`` | in a launch, hydraulic drive hands over (dynamic start) once the engine's C0 launch gives ``hydraulic_drive_handover_margin`` x the P/M's net torque and the driver asks for all of it; engine drive hands back only within the entry fraction of the P/M's net torque |
"""

from __future__ import annotations

import math
from dataclasses import replace

from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.launch import c0_launch
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
T = g.Timers()
BAR = 1e5
RPM = math.pi / 30.0


def _speed_for(w_gbin: float, gear: int = 1) -> float:
    return w_gbin * C.wheel_radius_m / C.overall_ratio(gear)


def _launch(f: SensorFrame, demand_nm: float, prev: float = 1.0) -> tuple[float, float | None]:
    d = Derived()
    d.update(f, C)
    d.carrier_demand_nm, d.accel_on = demand_nm, True
    return c0_launch(C, f, d, prev, True, False)


FULL = 1.0  # accelerator
CRAWL = 530.0 * RPM  # 1st gear at 5 km/h: above 1.05 x stall, below idle and launch speed
LOCKED = replace(
    FRAME,
    accel_pedal=FULL,
    gear=1,
    vehicle_speed_mps=_speed_for(CRAWL),
    engine_speed_radps=CRAWL,
    carrier_speed_radps=CRAWL,
    c0_locked=True,
    c1_locked=True,
    c2_locked=False,
    engine_running=True,
)


def test_lug_limited_edges() -> None:
    slip = 0.9 * C.wot_nm_at(C.launch_radps)
    # full demand: lugging at 530 rpm gives less than the slip launch
    assert C.lug_limited(CRAWL, 2000.0)
    # at and above the launch speed never
    assert not C.lug_limited(C.launch_radps, 2000.0)
    # a demand the lugging engine gives is no reason to slip
    assert not C.lug_limited(CRAWL, C.wot_nm_at(CRAWL) / C.launch_gain)
    assert C.lug_limited(CRAWL, math.nextafter(C.wot_nm_at(CRAWL), math.inf) / C.launch_gain)
    # where the locked engine's full torque reaches the slip ceiling, locked is as good
    w = C.launch_radps - 1e-3
    assert C.wot_nm_at(w) >= slip and not C.lug_limited(w, 2000.0)


def test_a_lugging_locked_c0_slips_and_a_slipping_one_does_not_lock_below_the_line() -> None:
    cap, throttle = _launch(LOCKED, 1070.0)
    assert throttle is not None and 0.0 < cap < 1.0  # the slip law: engine to launch speed
    # a small demand the engine gives at 530 rpm: stays locked
    assert _launch(LOCKED, 400.0) == (1.0, None)
    # slipping in sync at 530 rpm under full demand: not locked there
    slipping = replace(LOCKED, c0_locked=False)
    cap, throttle = _launch(slipping, 1070.0, prev=0.2)
    assert throttle is not None and cap < 1.0
    # in sync at the launch speed: locks
    at_launch = replace(
        slipping,
        vehicle_speed_mps=_speed_for(C.launch_radps),
        engine_speed_radps=C.launch_radps,
        carrier_speed_radps=C.launch_radps,
    )
    assert _launch(at_launch, 1070.0, prev=0.2) == (1.0, None)


def _p_capable_edge() -> float:
    """The lowest pressure (to 1 Pa) at which the P/M can launch the bus on the design grade."""
    lo, hi = C.p_min_pa, C.p_max_pa
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if C.pm_launch_capable(mid) else (mid, hi)
    return hi


STANDING = replace(
    FRAME,
    accel_pedal=0.3,
    vehicle_speed_mps=0.0,
    engine_speed_radps=0.0,
    carrier_speed_radps=0.0,
    ring_speed_radps=0.0,
    pm_speed_radps=0.0,
    c0_locked=True,
    c1_locked=True,
    c2_locked=True,
    engine_running=False,
    gear=1,
)


def test_hydraulic_launch_holds_grade_edge() -> None:
    p = _p_capable_edge()
    # the launch hold torque at the wheels beyond breakaway and friction: about 178 bar
    assert C.p_launch_pa < p < 185.0 * BAR
    assert not g.hydraulic_launch_holds_grade(
        replace(STANDING, accumulator_pressure_pa=p - 2.0), C, T
    )
    assert g.hydraulic_launch_holds_grade(replace(STANDING, accumulator_pressure_pa=p), C, T)
    ratio = C.overall_ratio(1) * C.eta_driveline
    assert C.pm_drive_nm(p, 0.0) * ratio >= C.launch_hold_nm


def test_no_hydraulic_launch_into_its_own_exit() -> None:
    f = replace(STANDING, accumulator_pressure_pa=180.0 * BAR, accel_pedal=1.0)
    assert not g.hydraulic_drive_can_carry(f, C, T)
    assert g.hydraulic_drive_should_end(replace(f, vehicle_speed_mps=0.5), C, T)
    assert g.hydraulic_drive_can_carry(replace(f, accel_pedal=0.3), C, T)
    assert g.hydraulic_drive_can_carry(replace(f, gear=0), C, T)  # neutral: no demand


def test_standstill_keeps_the_engine_for_a_launch_the_pm_cannot_make() -> None:
    """The standstill policy stops an idling engine (start-stop) only with a P/M that can
    launch the bus: between the launch threshold and the capable pressure the engine idles on
    for an engine launch, as the conventional bus's."""
    from controller.control_laws import Outputs, StandstillPolicy
    from controller.modes import Mode, SubState

    p = _p_capable_edge()
    idling = replace(
        STANDING, accel_pedal=0.0, engine_running=True, engine_speed_radps=C.idle_radps
    )

    def after_delay(pressure: float) -> SubState:
        policy, o, d = StandstillPolicy(), Outputs(), Derived()
        f = replace(idling, accumulator_pressure_pa=pressure)
        d.update(f, C)
        for _ in range(C.engine_stop_delay_ticks + 1):
            o.begin(0.0)
            policy.decide(Mode.STANDSTILL, f, C, d, o)
        return o.sub

    assert C.p_launch_pa < p
    assert after_delay(0.5 * (C.p_launch_pa + p)) is SubState.IDLING
    assert after_delay(p) is SubState.ENGINE_STOPPING


ROLLING = replace(
    STANDING,
    accel_pedal=1.0,
    vehicle_speed_mps=_speed_for(400.0 * RPM),
    engine_speed_radps=400.0 * RPM,
    carrier_speed_radps=400.0 * RPM,
    ring_speed_radps=400.0 * RPM,
    pm_speed_radps=400.0 * RPM,
    accumulator_pressure_pa=210.0 * BAR,
)


def _pm(f: SensorFrame) -> float:
    return C.pm_drive_nm(f.accumulator_pressure_pa, f.engine_speed_radps)


def _engine(f: SensorFrame) -> float:
    return C.engine_drive_nm(C.gearbox_input_radps(f.vehicle_speed_mps, f.gear))


def _demand(f: SensorFrame) -> float:
    ratio = C.overall_ratio(f.gear) * C.eta_driveline
    return C.wheel_torque_demand_nm(f.vehicle_speed_mps, f.accel_pedal) / ratio


def _pedal_for(f: SensorFrame, carrier_nm: float) -> float:
    """The lowest pedal (to 1e-9) asking at least this carrier torque."""
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _demand(replace(f, accel_pedal=mid)) < carrier_nm else (lo, mid)
    return hi


def test_engine_outpowers_pm_edges() -> None:
    assert _engine(ROLLING) > C.hd_handover_margin * _pm(ROLLING)
    assert g.engine_outpowers_pm(ROLLING, C, T)
    # the driver must ask more than the engine's C0 launch gives: a demand the P/M falls a
    # little short of is no reason to start the engine (trip-12-0260)
    a = _pedal_for(ROLLING, _engine(ROLLING))
    assert not g.engine_outpowers_pm(replace(ROLLING, accel_pedal=a - 1e-6), C, T)
    assert g.engine_outpowers_pm(replace(ROLLING, accel_pedal=a + 1e-6), C, T)
    # the engine must give the margin more than the P/M: the handover pressure, where the
    # engine's C0 launch equals the margin times the P/M's net torque, is the edge
    lo, hi = ROLLING.accumulator_pressure_pa, C.p_max_pa
    assert _engine(replace(ROLLING, accumulator_pressure_pa=hi)) < C.hd_handover_margin * _pm(
        replace(ROLLING, accumulator_pressure_pa=hi)
    )
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        at = replace(ROLLING, accumulator_pressure_pa=mid)
        lo, hi = (mid, hi) if _engine(at) > C.hd_handover_margin * _pm(at) else (lo, mid)
    assert g.engine_outpowers_pm(replace(ROLLING, accumulator_pressure_pa=lo), C, T)
    assert not g.engine_outpowers_pm(replace(ROLLING, accumulator_pressure_pa=hi), C, T)
    # carrier below firing speed: nothing to fire (hydraulic_drive_ends_at_crawl's business)
    slow = 0.9 * C.firing_radps
    assert not g.engine_outpowers_pm(replace(ROLLING, carrier_speed_radps=slow), C, T)
    # from the launch speed up the demand line of hydraulic_drive_should_end alone decides
    fast = _speed_for(C.launch_radps)
    assert not g.engine_outpowers_pm(replace(ROLLING, vehicle_speed_mps=fast), C, T)
    assert g.engine_outpowers_pm(
        replace(ROLLING, vehicle_speed_mps=math.nextafter(fast, 0.0)), C, T
    )
    assert not g.engine_outpowers_pm(replace(ROLLING, gear=0), C, T)


def test_pm_not_outpowered_is_the_hysteresis_of_the_handover() -> None:
    pm = _pm(ROLLING)
    entry = C.hd_enter_torque_fraction * pm
    a = _pedal_for(ROLLING, entry)
    assert g.pm_not_outpowered(replace(ROLLING, accel_pedal=a - 1e-6), C, T)
    # between the entry line and the handover line neither way
    b = _pedal_for(ROLLING, _engine(ROLLING))
    for pedal in (a + 1e-6, 0.5 * (a + b), b - 1e-6):
        f = replace(ROLLING, accel_pedal=pedal)
        assert not g.pm_not_outpowered(f, C, T) and not g.engine_outpowers_pm(f, C, T)
    # outside a launch, or where the P/M gives more than the engine's C0 launch: not this
    # guard's business (hydraulic_demand_ok's line)
    fast = _speed_for(C.launch_radps)
    assert g.pm_not_outpowered(replace(ROLLING, vehicle_speed_mps=fast), C, T)
    assert g.pm_not_outpowered(replace(ROLLING, accumulator_pressure_pa=C.p_max_pa), C, T)
    assert g.pm_not_outpowered(replace(ROLLING, gear=0), C, T)


# The tables above are wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
