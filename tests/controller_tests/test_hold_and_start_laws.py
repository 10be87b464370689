"""The holding and starting laws (controller/control_laws.py) at each edge: key off,
standstill, the standstill and dynamic hydraulic starts, hydraulic drive, friction braking.

- key off: the parking hold (at least ``hold_nm``) below the stop speed, the pedal's brake
  from it up;
- standstill: held unless the accelerator is pressed; an electric start only when the engine
  is wanted, stopped and the clutches are sequenced;
- standstill hydraulic start: always held; once sequenced the P/M cranks (``crank_ring_nm``
  over ``kdp``) below idle speed while there is capacity, fuel from the firing speed on; a
  running engine ends the attempt;
- dynamic hydraulic start: hydraulic drive, plus fuel and the start throttle from the firing
  speed on (no throttle below it);
- hydraulic drive: any positive demand with any positive capacity;
- friction braking: a running engine stays fuelled, a stopped one is not.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import (
    Outputs,
    dynamic_hydraulic_start,
    friction_braking,
    hydraulic_drive,
    key_off,
    standstill,
    standstill_hydraulic_start,
)
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.signals import SensorFrame
from controller.starter import Starter

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
BRAKE_NM = 1234.0
assert C.hold_nm > BRAKE_NM
KDP = 500.0


def _up(v: float) -> float:
    return math.nextafter(v, math.inf)


def _down(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _law(  # type: ignore[no-untyped-def]
    law,
    f: SensorFrame,
    *,
    brake_nm: float = BRAKE_NM,
    kdp: float = KDP,
    demand_nm: float = 0.0,
    accel_on: bool = False,
    sequenced: bool = True,
    engine_wanted: bool = False,
    starter: Starter | None = None,
) -> Outputs:
    d = Derived()
    d.update(f, C)
    d.brake_nm, d.kdp, d.carrier_demand_nm, d.accel_on = brake_nm, kdp, demand_nm, accel_on
    o = Outputs()
    o.begin(brake_nm)
    o.engine_wanted = engine_wanted
    seq = ClutchSequencer()
    seq.sequenced = sequenced
    law(f, C, d, o, seq, starter if starter is not None else Starter(FaultPolicy(C)))
    return o


STOPPED = replace(FRAME, engine_running=False, engine_speed_radps=0.0, vehicle_speed_mps=0.0)


def test_key_off_parking_hold_below_the_stop_speed() -> None:
    for v in (0.0, 0.5 * C.stop_mps, _down(C.stop_mps)):
        assert _law(key_off, replace(FRAME, vehicle_speed_mps=v)).friction == C.hold_nm, v
        big = 2.0 * C.hold_nm
        assert _law(key_off, replace(FRAME, vehicle_speed_mps=v), brake_nm=big).friction == big
    for v in (C.stop_mps, _up(C.stop_mps), 5.0):
        o = _law(key_off, replace(FRAME, vehicle_speed_mps=v))
        assert o.friction == BRAKE_NM, v
    o = _law(key_off, STOPPED)
    assert o.throttle == 0.0 and not o.fuel and not o.start and o.x == 0.0


def test_standstill_holds_unless_the_accelerator_is_pressed() -> None:
    assert _law(standstill, STOPPED).friction == C.hold_nm
    assert _law(standstill, STOPPED, brake_nm=2.0 * C.hold_nm).friction == 2.0 * C.hold_nm
    assert _law(standstill, STOPPED, accel_on=True).friction == BRAKE_NM


def test_standstill_electric_start_only_when_wanted_stopped_and_sequenced() -> None:
    o = _law(standstill, STOPPED, engine_wanted=True)
    assert o.start and o.sub is SubState.CRANKING and not o.fuel
    at_firing = replace(STOPPED, engine_speed_radps=C.firing_radps)
    o = _law(standstill, at_firing, engine_wanted=True)
    assert o.start and o.fuel and o.sub is SubState.FIRING
    # each condition alone keeps the starter off
    for kw in (
        {"engine_wanted": False},
        {"engine_wanted": True, "sequenced": False},
    ):
        o = _law(standstill, STOPPED, **kw)  # type: ignore[arg-type]
        assert not o.start and not o.fuel and o.sub is SubState.ACTIVE, kw
    o = _law(standstill, replace(STOPPED, engine_running=True), engine_wanted=True)
    assert not o.start and o.sub is SubState.ACTIVE


def test_standstill_hydraulic_start_holds_and_waits_for_the_sequence() -> None:
    o = _law(standstill_hydraulic_start, STOPPED, sequenced=False, brake_nm=0.0)
    assert o.friction == C.hold_nm
    assert o.x == 0.0 and not o.fuel and o.sub is SubState.ACTIVE
    o = _law(standstill_hydraulic_start, STOPPED, brake_nm=2.0 * C.hold_nm)
    assert o.friction == 2.0 * C.hold_nm


def test_standstill_hydraulic_start_cranks_below_idle_with_any_capacity() -> None:
    for we in (0.0, C.firing_radps, _down(C.idle_radps)):
        for kdp in (1e-3, 0.5, 1.0, KDP):
            o = _law(standstill_hydraulic_start, replace(STOPPED, engine_speed_radps=we), kdp=kdp)
            assert o.x == pytest.approx(C.crank_ring_nm / kdp, rel=1e-12), (we, kdp)
            assert o.sub is (SubState.FIRING if we >= C.firing_radps else SubState.CRANKING)
    for we in (C.idle_radps, _up(C.idle_radps)):
        o = _law(standstill_hydraulic_start, replace(STOPPED, engine_speed_radps=we))
        assert o.x == 0.0 and o.fuel and o.sub is SubState.FIRING
    o = _law(standstill_hydraulic_start, STOPPED, kdp=0.0)
    assert o.x == 0.0 and o.sub is SubState.CRANKING


def test_standstill_hydraulic_start_fuel_from_the_firing_speed() -> None:
    below = replace(STOPPED, engine_speed_radps=_down(C.firing_radps))
    o = _law(standstill_hydraulic_start, below)
    assert not o.fuel and o.sub is SubState.CRANKING
    for we in (C.firing_radps, _up(C.firing_radps)):
        o = _law(standstill_hydraulic_start, replace(STOPPED, engine_speed_radps=we))
        assert o.fuel and o.sub is SubState.FIRING
        assert o.throttle == 0.0 and not o.start  # the P/M cranks, not the starter


def test_standstill_hydraulic_start_ends_when_the_engine_runs() -> None:
    starter = Starter(FaultPolicy(C))
    starter.attempts, starter.ticks = 1, 9
    running = replace(STOPPED, engine_running=True, engine_speed_radps=C.idle_radps)
    o = _law(standstill_hydraulic_start, running, starter=starter)
    assert o.sub is SubState.ACTIVE and o.x == 0.0 and not o.fuel
    assert starter.attempts == 0 and starter.ticks == 0


def test_standstill_hydraulic_start_pauses_after_the_crank_timeout() -> None:
    starter = Starter(FaultPolicy(C))
    for _ in range(C.crank_timeout_ticks):
        assert _law(standstill_hydraulic_start, STOPPED, starter=starter).sub is SubState.CRANKING
    o = _law(standstill_hydraulic_start, STOPPED, starter=starter)
    assert o.sub is SubState.RETRY_PAUSE and o.x == 0.0 and not o.fuel


MOVING_STOPPED = replace(FRAME, engine_running=False, c1_locked=True)


def test_dynamic_start_throttle_only_from_the_firing_speed() -> None:
    for we in (0.0, _down(C.firing_radps)):
        o = _law(dynamic_hydraulic_start, replace(MOVING_STOPPED, engine_speed_radps=we))
        assert not o.fuel and o.throttle == 0.0 and o.sub is SubState.CRANKING, we
    for we in (C.firing_radps, _up(C.firing_radps), C.idle_radps):
        o = _law(dynamic_hydraulic_start, replace(MOVING_STOPPED, engine_speed_radps=we))
        assert o.fuel and o.sub is SubState.FIRING, we
        assert o.throttle == C.dyn_start_throttle
        assert not o.start


def test_dynamic_start_drives_hydraulically_meanwhile() -> None:
    f = replace(MOVING_STOPPED, engine_speed_radps=C.firing_radps)
    o = _law(dynamic_hydraulic_start, f, demand_nm=400.0)
    expected = (400.0 + C.drag_nm_at(C.firing_radps)) / KDP + C.pm_loss_x
    assert o.x == pytest.approx(expected, rel=1e-12)


def test_dynamic_start_waits_for_the_sequence_and_ends_when_running() -> None:
    f = replace(MOVING_STOPPED, engine_speed_radps=C.idle_radps)
    o = _law(dynamic_hydraulic_start, f, sequenced=False, demand_nm=400.0)
    assert not o.fuel and o.throttle == 0.0 and o.x == 0.0 and o.sub is SubState.ACTIVE
    starter = Starter(FaultPolicy(C))
    starter.attempts = 1
    o = _law(dynamic_hydraulic_start, replace(f, engine_running=True), starter=starter)
    assert o.sub is SubState.ACTIVE and not o.fuel and o.throttle == 0.0
    assert starter.attempts == 0


def test_dynamic_start_pauses_after_the_crank_timeout() -> None:
    starter = Starter(FaultPolicy(C))
    f = replace(MOVING_STOPPED, engine_speed_radps=C.idle_radps)
    for _ in range(C.crank_timeout_ticks):
        assert _law(dynamic_hydraulic_start, f, starter=starter).sub is SubState.FIRING
    o = _law(dynamic_hydraulic_start, f, starter=starter)
    assert o.sub is SubState.RETRY_PAUSE and not o.fuel and o.throttle == 0.0


@pytest.mark.parametrize("demand_nm", [1e-3, 0.5, 1.0, 1.5])
@pytest.mark.parametrize("kdp", [1e-3, 0.5, 1.0, 1.5])
def test_hydraulic_drive_answers_any_demand_with_any_capacity(kdp: float, demand_nm: float) -> None:
    o = _law(hydraulic_drive, FRAME, kdp=kdp, demand_nm=demand_nm)
    we = FRAME.engine_speed_radps
    load = C.drag_nm_at(we) + C.accessory_nm_at(we, FRAME.engine_running)
    expected = (demand_nm + load) / kdp + C.pm_loss_x
    assert o.x == pytest.approx(expected, rel=1e-12)


def test_hydraulic_drive_nothing_without_demand_capacity_or_sequence() -> None:
    for kw in ({"demand_nm": 0.0}, {"demand_nm": 400.0, "kdp": 0.0}):
        assert _law(hydraulic_drive, FRAME, **kw).x == 0.0, kw  # type: ignore[arg-type]
    assert _law(hydraulic_drive, FRAME, demand_nm=400.0, sequenced=False).x == 0.0


def test_friction_braking_keeps_a_running_engine_fuelled() -> None:
    o = _law(friction_braking, replace(FRAME, engine_running=True))
    assert o.fuel and o.friction == BRAKE_NM and o.x == 0.0 and o.throttle == 0.0
    assert not _law(friction_braking, replace(FRAME, engine_running=False)).fuel
