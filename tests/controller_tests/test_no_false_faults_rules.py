"""Issue 12: each new sequencing rule held at its threshold, on the part that implements it
(guards, launch control, synchronisers, the C1 reconnect plan). Break a rule and its test
fails; the closed-loop proofs are in bench_tests/test_no_false_faults_closed_loop.py."""

from __future__ import annotations

import dataclasses

import pytest

from controller import guards as g
from controller import load_calibration
from controller.calibration import CalibrationError, set_by_path
from controller.compiled import RPM, CompiledCalibration
from controller.control_laws import Outputs, c1_reconnect
from controller.derived import Derived
from controller.launch import c0_launch
from controller.modes import Clutch, Mode
from controller.signals import SensorFrame
from controller.synchronisers import Synchronisers

BASE = CompiledCalibration.from_calibration(load_calibration("baseline"))
T = g.Timers()
ON, OFF, HOLD, LAUNCH = Clutch.ON, Clutch.OFF, Clutch.HOLD, Clutch.LAUNCH


def _frame(**kw: object) -> SensorFrame:
    base = {
        "accel_pedal": 0.0, "brake_pedal": 0.0, "vehicle_speed_mps": 2.0,
        "engine_speed_radps": 0.0, "pm_speed_radps": 0.0, "ring_speed_radps": 0.0,
        "carrier_speed_radps": 0.0, "accumulator_pressure_pa": 200e5,
        "accumulator_gas_temperature_k": 300.0, "c0_pressure_pa": 2e6, "c1_pressure_pa": 2e6,
        "c2_pressure_pa": 2e6, "c0_locked": True, "c1_locked": True, "c2_locked": True,
        "engine_running": False, "gear": 1, "key_on": True,
    }  # fmt: skip
    base.update(kw)
    return SensorFrame(**base)  # type: ignore[arg-type]


def _speed_for_gearbox_input(radps: float, gear: int = 1) -> float:
    return radps * BASE.wheel_radius_m / BASE.overall_ratio(gear)


def _derived(f: SensorFrame) -> Derived:
    d = Derived()
    d.update(f, BASE)
    return d


# --- braking never opens C1 where the engine could not lock it again ---------------------------


def test_c1_open_tiers_only_at_or_above_c1_open_min_speed() -> None:
    w = BASE.c1_open_min_radps
    above = _frame(vehicle_speed_mps=_speed_for_gearbox_input(w + 0.01))
    below = _frame(vehicle_speed_mps=_speed_for_gearbox_input(w - 0.01))
    assert g.c1_relockable(above, BASE, T) and not g.c1_not_relockable(above, BASE, T)
    assert not g.c1_relockable(below, BASE, T) and g.c1_not_relockable(below, BASE, T)
    assert not g.c1_relockable(_frame(gear=0, vehicle_speed_mps=20.0), BASE, T)  # neutral


def test_c1_relock_is_due_below_c1_relock_speed_in_gear() -> None:
    w = BASE.c1_relock_radps
    assert g.c1_relock_due(_frame(vehicle_speed_mps=_speed_for_gearbox_input(w - 0.01)), BASE, T)
    assert not g.c1_relock_due(
        _frame(vehicle_speed_mps=_speed_for_gearbox_input(w + 0.01)), BASE, T
    )
    assert not g.c1_relock_due(_frame(gear=0), BASE, T)  # in a shift: wait for the gear


def test_the_relock_band_is_a_hysteresis_validated_against_idle() -> None:
    cal = load_calibration("baseline")
    with pytest.raises(CalibrationError, match="hysteresis: need c1_relock_speed"):
        set_by_path(cal, "braking.c1_relock_speed_rpm", 1000.0)
    with pytest.raises(CalibrationError, match=r"must exceed vehicle\.engine_idle_speed_rpm"):
        set_by_path(cal, "braking.c1_relock_speed_rpm", 690.0)
    assert BASE.c1_relock_radps < BASE.c1_open_min_radps
    assert BASE.c1_relock_radps > BASE.idle_radps + BASE.slip_tol_radps


# --- the engine runs coupled below idle only under load -----------------------------------------


def test_engine_runs_coupled_below_idle_only_with_enough_demand() -> None:
    w = BASE.idle_radps - BASE.slip_tol_radps - 1.0
    assert not BASE.engine_runs_coupled(w, BASE.coupled_min_nm - 1.0)
    assert BASE.engine_runs_coupled(w, BASE.coupled_min_nm)
    assert BASE.engine_runs_coupled(BASE.idle_radps, 0.0)
    creep = _frame(vehicle_speed_mps=_speed_for_gearbox_input(w), accel_pedal=0.05)
    assert g.engine_cannot_run_coupled(creep, BASE, T)
    full = dataclasses.replace(creep, accel_pedal=1.0)
    assert g.engine_can_run_coupled(full, BASE, T)


# --- regeneration and dynamic start need the P/M to be able to synchronise ---------------------


def test_regeneration_with_c2_open_needs_pressure_to_motor_the_free_pm() -> None:
    p = BASE.p_min_pa + 0.5 * (BASE.p_motoring_off_pa - BASE.p_min_pa)
    moving = {"vehicle_speed_mps": 10.0, "accumulator_pressure_pa": p}
    assert not g.regen_possible(_frame(c2_locked=False, **moving), BASE, T)
    assert g.regen_possible(_frame(c2_locked=True, **moving), BASE, T)


def test_dynamic_start_with_c1_open_needs_room_to_pump() -> None:
    entry = 2.0 * BASE.p_pumping_off_pa - BASE.p_max_pa
    assert g.dynamic_start_possible(
        _frame(c1_locked=False, accumulator_pressure_pa=entry - 1e5), BASE, T
    )
    assert not g.dynamic_start_possible(
        _frame(c1_locked=False, accumulator_pressure_pa=entry + 1e5), BASE, T
    )
    assert g.dynamic_start_possible(
        _frame(c1_locked=True, accumulator_pressure_pa=entry + 1e5), BASE, T
    )


def test_degraded_to_engine_only_no_hydraulic_function_is_offered() -> None:
    t = g.Timers()
    t.hydraulics_inhibited = True
    f = _frame(vehicle_speed_mps=0.5, accel_pedal=0.3, accumulator_pressure_pa=250e5)
    for guard in (g.hydraulic_launch_ready, g.hydraulic_restart_wanted, g.dynamic_start_possible):
        assert guard(f, BASE, T) and not guard(f, BASE, t), guard.__name__
    fast = _frame(vehicle_speed_mps=10.0, accumulator_pressure_pa=250e5)
    assert g.regen_possible(fast, BASE, T) and not g.regen_possible(fast, BASE, t)
    assert g.regen_lost(fast, BASE, t) and g.hybrid_window_left(fast, BASE, t)


# --- launch control: no cranking against the bus, no idle-governor lurch (mechanism 3) ---------


@pytest.mark.parametrize("speed_mps", [0.0, 0.5, 1.5])  # gearbox input below idle in 1st
def test_c0_stays_open_while_a_coupled_engine_is_cranked_at_a_crawl(speed_mps: float) -> None:
    """Below idle speed with a small demand the engine may not run coupled: C0 stays open
    whatever it was, and whatever the starter does (a7091dd re-applied it while cranking)."""
    f = _frame(
        vehicle_speed_mps=speed_mps, c0_locked=False, accel_pedal=0.1, engine_speed_radps=30.0
    )
    for prev in (0.0, 0.3, 1.0):
        cmd, throttle = c0_launch(BASE, f, _derived(f), prev, True, False)
        assert cmd == 0.0 and throttle is None


def test_c0_opens_below_idle_under_little_demand_and_stays_locked_under_load() -> None:
    w = BASE.idle_radps - BASE.slip_tol_radps - 2.0
    v = _speed_for_gearbox_input(w)
    creep = _frame(vehicle_speed_mps=v, engine_running=True, engine_speed_radps=w, accel_pedal=0.05)
    assert c0_launch(BASE, creep, _derived(creep), 1.0, True, False)[0] == 0.0
    # under a load the lugging engine carries (above coupled_below_idle_min_torque_nm, within
    # its full torque there): locked
    climb = dataclasses.replace(creep, accel_pedal=0.5)
    d = _derived(climb)
    assert BASE.coupled_min_nm <= d.carrier_demand_nm <= BASE.wot_nm_at(w)
    assert c0_launch(BASE, climb, d, 1.0, True, False)[0] == 1.0
    # at full pedal, more than it gives locked there and than a slip launch gives: C0 slips
    # under the launch law rather than lug (trip-12-0413; test_hill_launch_rules.py)
    full = dataclasses.replace(creep, accel_pedal=1.0)
    cap, throttle = c0_launch(BASE, full, _derived(full), 1.0, True, False)
    assert throttle is not None and cap < 1.0


def test_c0_slip_holds_down_to_accel_off() -> None:
    f = _frame(
        vehicle_speed_mps=1.0,
        c0_locked=False,
        engine_running=True,
        engine_speed_radps=BASE.launch_radps,
        accel_pedal=0.5 * (BASE.accel_on + BASE.accel_off),
    )
    assert c0_launch(BASE, f, _derived(f), 0.2, True, False)[0] > 0.0  # slipping: held
    assert c0_launch(BASE, f, _derived(f), 0.0, True, False)[0] == 0.0  # not yet: not begun


# --- C0 synchronisation overcomes breakaway (mechanism 2) ---------------------------------------


def test_c0_synchronisation_by_the_pm_overcomes_the_stopped_engines_breakaway() -> None:
    """C1 and C2 locked, engine and coupler at rest, the bus at 1.05 km/h: at a7091dd the
    proportional law asked ~150 N m of the 200 N m the stopped engine resists with."""
    f = _frame(vehicle_speed_mps=1.05 / 3.6, c0_locked=False)
    d = _derived(f)
    o = Outputs()
    sync = Synchronisers()
    sync.step(BASE, f, d, o, [True, False, False], ON)
    assert o.x_sync is not None and o.x_sync * d.kdp > BASE.breakaway_nm


# --- C1 is asked for only within the engine's reach ---------------------------------------------


def test_c1_is_withheld_where_only_the_engine_could_lock_it_and_cannot() -> None:
    w = BASE.idle_radps - BASE.slip_tol_radps - 1.0
    crawl = _frame(
        vehicle_speed_mps=_speed_for_gearbox_input(w),
        c1_locked=False,
        c2_locked=False,
        engine_running=True,
        engine_speed_radps=BASE.idle_radps,
        carrier_speed_radps=w,
    )
    o = Outputs()
    o.engine_wanted = True
    assert c1_reconnect(Mode.ENGINE_DRIVE, crawl, BASE, _derived(crawl), o, (LAUNCH, ON, OFF)) == (
        LAUNCH,
        HOLD,
        OFF,
    )
    assert o.reconnect and not o.engine_wanted
    reachable = dataclasses.replace(
        crawl, vehicle_speed_mps=_speed_for_gearbox_input(BASE.idle_radps)
    )
    o = Outputs()
    targets = c1_reconnect(
        Mode.ENGINE_DRIVE, reachable, BASE, _derived(reachable), o, (LAUNCH, ON, OFF)
    )
    assert targets == (LAUNCH, ON, OFF) and not o.reconnect
    at_rest = dataclasses.replace(
        crawl,
        vehicle_speed_mps=0.0,
        engine_running=False,
        engine_speed_radps=0.0,
        carrier_speed_radps=0.0,
    )
    o = Outputs()
    assert (
        c1_reconnect(Mode.STANDSTILL, at_rest, BASE, _derived(at_rest), o, (OFF, ON, OFF))[1] is ON
    )
    # at standstill with the engine idling and C1 open: the engine is stopped first
    idling = dataclasses.replace(at_rest, engine_running=True, engine_speed_radps=BASE.idle_radps)
    o = Outputs()
    o.fuel = True
    assert (
        c1_reconnect(Mode.STANDSTILL, idling, BASE, _derived(idling), o, (OFF, ON, OFF))[1] is HOLD
    )
    assert not o.fuel


def test_idle_speed_is_the_reconnect_limit() -> None:
    assert pytest.approx(BASE.idle_radps) == RPM * 700.0


def test_regeneration_at_a_crawl_spares_a_running_engine() -> None:
    crawl = _frame(vehicle_speed_mps=_speed_for_gearbox_input(BASE.c1_relock_radps - 0.5))
    assert g.regen_spares_engine(crawl, BASE, T)  # engine off: regenerate
    assert not g.regen_spares_engine(dataclasses.replace(crawl, engine_running=True), BASE, T)
    fast = _frame(vehicle_speed_mps=_speed_for_gearbox_input(BASE.c1_relock_radps + 0.5))
    assert g.regen_spares_engine(dataclasses.replace(fast, engine_running=True), BASE, T)
