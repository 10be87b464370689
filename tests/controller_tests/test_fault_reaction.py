"""Issue 12: the fault-reaction policy, the frozen-signal detector's tolerance and witness, and
the hill hold, each held to the tick (docs/faults.md names these tests)."""

from __future__ import annotations

import dataclasses

import pytest

from controller import Fault, Mode, SupervisoryController, load_calibration
from controller.calibration import set_by_path
from controller.compiled import CompiledCalibration
from controller.fault_policy import FaultPolicy
from controller.faults import FaultMonitor
from controller.hill_hold import ROLLBACK_MPS, HillHold
from controller.scenario import IdealActuators
from controller.signals import SensorFrame

BASE = CompiledCalibration.from_calibration(load_calibration("baseline"))
KMH = 1 / 3.6
CAN_SPEED_QUANTUM_KMH = 1 / 256  # the wheel-speed signal's resolution docs/faults.md assumes


def _q(speed_mps: float) -> float:
    """The speed as a CAN signal of 1/256 km/h resolution reports it."""
    return round(speed_mps / KMH / CAN_SPEED_QUANTUM_KMH) * CAN_SPEED_QUANTUM_KMH * KMH


def _cruise_frame(
    speed_mps: float, carrier_radps: float | None = None, **kw: object
) -> SensorFrame:
    gear = 4
    wc = speed_mps / BASE.wheel_radius_m * BASE.overall_ratio(gear)
    base = {
        "accel_pedal": 0.3, "brake_pedal": 0.0, "vehicle_speed_mps": speed_mps,
        "engine_speed_radps": wc if carrier_radps is None else carrier_radps,
        "pm_speed_radps": 0.0, "ring_speed_radps": wc,
        "carrier_speed_radps": wc if carrier_radps is None else carrier_radps,
        "accumulator_pressure_pa": 200e5, "accumulator_gas_temperature_k": 300.0,
        "c0_pressure_pa": 2e6, "c1_pressure_pa": 2e6, "c2_pressure_pa": 0.0,
        "c0_locked": True, "c1_locked": True, "c2_locked": False, "engine_running": True,
        "gear": gear, "key_on": True,
    }  # fmt: skip
    base.update(kw)
    return SensorFrame(**base)  # type: ignore[arg-type]


# --- frozen-signal detector (mechanism 4) -----------------------------------------------------


def test_mechanism_4_steady_cruise_with_a_quantised_speed_signal_is_not_frozen() -> None:
    """A steady 50 km/h cruise, pedal applied, the speed signal bit-identical (a CAN signal of
    1/256 km/h): SENSOR_FROZEN latched after 1 s at a7091dd. Nothing is frozen here."""
    ctl = SupervisoryController(BASE)
    act = IdealActuators(BASE)
    held = {"key_on": True, "accumulator_pressure_pa": 200e5}
    for _ in range(50):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
    held.update(accel_pedal=0.3, vehicle_speed_mps=50 * KMH)
    for _ in range(600):
        frame = act.frame(held)
        frame = dataclasses.replace(frame, vehicle_speed_mps=_q(50 * KMH))
        cmd, diag = ctl.step(frame)
        act.answer(cmd, diag)
        assert not diag.fault_codes & Fault.SENSOR_FROZEN, "steady cruise taken for frozen"


def _monitor_run(frames: list[SensorFrame], x_cmd: float = 0.0) -> list[int]:
    mon = FaultMonitor(BASE)
    out = []
    for fr in frames:
        mon.step(fr, x_cmd)
        out.append(mon.confirmed)
    return out


def test_a_stuck_speed_is_frozen_once_the_carrier_shows_the_bus_accelerating() -> None:
    """The speed stuck at 40 km/h (within its tolerance) while the carrier, C0 locked in 4th,
    shows 1 m/s^2: confirmed on the frozen_time_s-th sample of the window."""
    v0 = 40 * KMH
    n = BASE.frozen_ticks
    frames = []
    for k in range(n + 20):
        true_v = v0 + 1.0 * k * BASE.dt_s
        wc = true_v / BASE.wheel_radius_m * BASE.overall_ratio(4)
        frames.append(_cruise_frame(_q(v0), carrier_radps=wc))
    confirmed = _monitor_run(frames)
    first = next(k for k, c in enumerate(confirmed) if c & Fault.SENSOR_FROZEN)
    # the window opens on the second frame (the first has no predecessor to compare with), and
    # the fault is confirmed on its n-th sample
    assert first == n
    # the witness moved by more than the evidence by then: 1 m/s^2 over ~1 s is 3.6 km/h
    assert BASE.frozen_evidence_mps < 1.0 * (n - 1) * BASE.dt_s


def test_a_steady_speed_without_a_moving_witness_is_not_frozen() -> None:
    """Stuck and steady are the same thing when the carrier agrees: never confirmed."""
    frames = [_cruise_frame(_q(40 * KMH)) for _ in range(3 * BASE.frozen_ticks)]
    assert not any(c & Fault.SENSOR_FROZEN for c in _monitor_run(frames))


def test_a_speed_that_moves_beyond_its_tolerance_restarts_the_window() -> None:
    """The signal moves by more than frozen_speed_tolerance_kmh every half window: the witness
    moves too, but no window ever reaches frozen_time_s."""
    n = BASE.frozen_ticks
    frames = []
    for k in range(3 * n):
        true_v = 40 * KMH + 1.0 * k * BASE.dt_s
        step = (k // (n // 2)) * 2 * BASE.frozen_tol_mps
        wc = true_v / BASE.wheel_radius_m * BASE.overall_ratio(4)
        frames.append(_cruise_frame(_q(40 * KMH + step), carrier_radps=wc))
    assert not any(c & Fault.SENSOR_FROZEN for c in _monitor_run(frames))


def test_pressure_within_its_tolerance_while_the_pm_displaces_is_frozen() -> None:
    """Pressure dithering by less than frozen_pressure_tolerance_bar (not bit-identical) while
    the P/M displaces with C2 locked: confirmed after frozen_time_s."""
    n = BASE.frozen_ticks
    frames = [
        _cruise_frame(
            40 * KMH + 0.01 * k,
            c2_locked=True,
            pm_speed_radps=100.0,
            ring_speed_radps=100.0,
            accumulator_pressure_pa=200e5 + (0.3 if k % 2 else -0.3) * BASE.frozen_tol_pa,
        )
        for k in range(n + 5)
    ]
    confirmed = _monitor_run(frames, x_cmd=0.5)
    first = next(k for k, c in enumerate(confirmed) if c & Fault.SENSOR_FROZEN)
    assert first == n  # opened on the second frame, confirmed on its n-th sample


# --- fault policy -------------------------------------------------------------------------------

MISSING = int(Fault.SENSOR_MISSING)


def test_a_healable_sensor_fault_heals_after_its_heal_time_to_the_tick() -> None:
    p = FaultPolicy(BASE)
    p.step(MISSING, MISSING)
    assert p.active == MISSING and p.memory == MISSING and not p.latched
    for _ in range(BASE.heal_ticks - 1):
        p.step(0, 0)
    assert p.active == MISSING  # one tick short
    p.step(0, 0)
    assert p.active == 0 and p.memory == MISSING and p.occurrences[Fault.SENSOR_MISSING] == 1


def test_a_condition_that_returns_restarts_the_heal_time() -> None:
    p = FaultPolicy(BASE)
    p.step(MISSING, MISSING)
    for _ in range(BASE.heal_ticks - 1):
        p.step(0, 0)
    p.step(0, MISSING)  # present again (debouncing): not healed, the count restarts
    for _ in range(BASE.heal_ticks - 1):
        p.step(0, 0)
    assert p.active == MISSING
    p.step(0, 0)
    assert p.active == 0


def test_a_repeated_sensor_fault_latches_at_its_nth_occurrence() -> None:
    p = FaultPolicy(BASE)
    for k in range(BASE.sensor_latch_occurrences):
        p.step(MISSING, MISSING)
        assert bool(p.latched) == (k == BASE.sensor_latch_occurrences - 1)
        for _ in range(BASE.heal_ticks):
            p.step(0, 0)
    assert p.latched == MISSING and p.active == MISSING  # latched: no healing


@pytest.mark.parametrize(
    "fault", [Fault.SENSOR_IMPLAUSIBLE, Fault.ACCUMULATOR_OVERPRESSURE, Fault.PM_OVERSPEED]
)
def test_an_implausible_or_hazardous_symptom_latches_at_once(fault: Fault) -> None:
    p = FaultPolicy(BASE)
    p.step(int(fault), int(fault))
    for _ in range(3 * BASE.heal_ticks):
        p.step(0, 0)
    assert p.latched == int(fault) and p.active == int(fault)


def test_a_clutch_timeout_is_retried_with_doubling_back_off_then_degrades_then_latches() -> None:
    p = FaultPolicy(BASE)
    for occurrence in range(1, BASE.clutch_latch_occurrences + 1):
        backoffs = [p.clutch_timeout(1) for _ in range(BASE.clutch_retries)]
        assert backoffs == [BASE.clutch_backoff_ticks << k for k in range(BASE.clutch_retries)]
        assert not p.hydraulics_inhibited and p.occurrences[Fault.CLUTCH_C1_NO_LOCK] == (
            occurrence - 1
        )
        assert p.clutch_timeout(1) == 0  # retries spent: an occurrence
        assert p.occurrences[Fault.CLUTCH_C1_NO_LOCK] == occurrence
        if occurrence < BASE.clutch_latch_occurrences:
            assert p.active == 0 and p.hydraulics_inhibited  # degraded, not a fault reaction
            for _ in range(BASE.degrade_ticks - 1):
                p.step(0, 0)
            assert p.hydraulics_inhibited
            p.step(0, 0)
            assert not p.hydraulics_inhibited  # the inhibition ends by time, to the tick
    assert p.latched == int(Fault.CLUTCH_C1_NO_LOCK)


def test_a_clutch_that_locks_resets_its_retries() -> None:
    p = FaultPolicy(BASE)
    for _ in range(3 * BASE.clutch_retries):
        assert p.clutch_timeout(0) > 0
        p.clutch_locked(0)
    assert p.occurrences[Fault.CLUTCH_C0_NO_LOCK] == 0


def test_the_policy_fields_are_calibrations() -> None:
    cal = set_by_path(load_calibration("baseline"), "fault_reaction.clutch_retries", 0)
    p = FaultPolicy(CompiledCalibration.from_calibration(cal))
    assert p.clutch_timeout(2) == 0 and p.hydraulics_inhibited


# --- limp home: healed, back to engine drive ---------------------------------------------------


def test_a_nan_burst_drives_limp_home_and_recovers_once_healed() -> None:
    """NaN pressure for 0.3 s: SENSOR_MISSING within missing_debounce_s, limp home; healed
    sensor_heal_time_s after the last NaN, engine drive again (limp_home_recovered); the
    fault stays in the memory."""
    ctl = SupervisoryController(BASE)
    act = IdealActuators(BASE)
    held: dict[str, object] = {"key_on": True, "accumulator_pressure_pa": 200e5}
    for _ in range(40):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
    held.update(accel_pedal=0.3, vehicle_speed_mps=20 * KMH)
    for _ in range(200):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
    modes = []
    for k in range(30 + BASE.heal_ticks + 60):
        frame = act.frame(held)
        if k < 30:
            frame = dataclasses.replace(frame, accumulator_pressure_pa=float("nan"))
        cmd, diag = ctl.step(frame)
        act.answer(cmd, diag)
        modes.append(Mode(diag.mode))
        if k == BASE.missing_ticks:
            assert diag.mode == Mode.LIMP_HOME and diag.fault_codes == MISSING
    assert modes[29] is Mode.LIMP_HOME
    assert modes[29 + BASE.heal_ticks - 1] is Mode.LIMP_HOME  # not yet healed
    assert modes[-1] is not Mode.LIMP_HOME
    assert diag.fault_codes == 0 and diag.latched_faults == 0 and diag.fault_memory == MISSING


# --- hill hold (mechanism 5) ------------------------------------------------------------------


def test_hill_hold_stays_until_the_drive_torque_reaches_the_need() -> None:
    h = HillHold(BASE)
    assert h.step(True, False, 0.0, 0.0, 0.0) == BASE.hold_nm  # standing, pedal released
    demand = 20000.0
    need = min(BASE.launch_hold_nm, demand)
    # accelerator pressed, the engine still restarting (no drive torque): held
    for _ in range(10):
        assert h.step(True, True, 0.0, demand, 0.0) == BASE.hold_nm
    assert h.step(False, True, 0.0, demand, need - 1.0) == BASE.hold_nm  # just short
    assert h.step(False, True, 0.1, demand, need) == 0.0  # drive takes over: released
    assert h.step(False, True, 0.5, demand, 0.0) == 0.0  # and it stays released


def test_hill_hold_releases_at_its_timeout_to_the_tick() -> None:
    h = HillHold(BASE)
    h.step(True, False, 0.0, 0.0, 0.0)
    for _ in range(BASE.launch_hold_ticks):
        assert h.step(True, True, 0.0, 5000.0, 0.0) == BASE.hold_nm
    assert h.step(True, True, 0.0, 5000.0, 0.0) == 0.0


def test_hill_hold_needs_only_the_drivers_demand_on_the_flat() -> None:
    h = HillHold(BASE)
    h.step(True, False, 0.0, 0.0, 0.0)
    assert h.step(True, True, 0.0, 500.0, 500.0) == 0.0  # a gentle pedal, met at once


def test_roll_back_protection_holds_only_while_the_drive_is_short() -> None:
    h = HillHold(BASE)
    assert h.step(False, True, -2 * ROLLBACK_MPS, 8000.0, 0.0) == BASE.hold_nm
    assert h.step(False, True, -2 * ROLLBACK_MPS, 8000.0, 9000.0) == 0.0
    assert h.step(False, True, -0.5 * ROLLBACK_MPS, 8000.0, 0.0) == 0.0


def test_hill_hold_holds_a_bus_come_to_rest_with_the_accelerator_pressed() -> None:
    """A hop: the bus stops with the pedal still pressed while the engine restarts. Held until
    the drive takes over, and not held again during the same standstill once released."""
    h = HillHold(BASE)
    assert h.step(False, True, 1.0, 5000.0, 0.0) == 0.0  # moving: nothing
    assert h.step(True, True, 0.0, 5000.0, 0.0) == BASE.hold_nm  # at rest: held
    assert h.step(True, True, 0.0, 5000.0, 5000.0) == 0.0  # drive takes over
    assert h.step(True, True, 0.0, 5000.0, 0.0) == 0.0  # spent for this standstill
    assert h.step(False, True, 0.5, 5000.0, 5000.0) == 0.0  # moving again
    assert h.step(True, True, 0.0, 5000.0, 0.0) == BASE.hold_nm  # the next standstill
