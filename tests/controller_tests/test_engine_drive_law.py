"""The engine-drive law (controller/control_laws.py, engine_drive; also limp home), branch by
branch and at each edge.

- C1 out of the engine's reach (``o.reconnect``): the bus is brought to rest, the service
  brake holding at least ``hold_nm`` from the stop speed up (below it the pedal's brake is
  left alone), sub-state STOP_TO_RESTART, nothing fuelled.
- Engine running: fuelled, the throttle is the carrier demand over the wide-open-throttle
  torque at the engine's speed (none asked of an engine map with no torque there), and the
  start attempts are reset (a running engine ends them).
- Engine stopped with C1 open below 1.1 x idle at the gearbox input: braked to a stop
  (STOP_TO_RESTART), not cranked.
- Turned through a locked C1 at firing speed where it may run coupled: fuelled, FIRING, and
  the tick counts as a start attempt (its crank timeout runs).
- C0 still above a tenth of its release pressure: RELEASING, no starter.
- Otherwise the electric starter cranks it, unless the sequencer is releasing a clutch.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import SubState, load_calibration
from controller.calibration import set_by_path
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, engine_drive
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.signals import SensorFrame
from controller.starter import Starter

CAL = load_calibration("baseline")
C = CompiledCalibration.from_calibration(CAL)
BRAKE_NM = 1234.0  # the pedal's brake torque, well below the standstill hold torque
assert C.hold_nm > BRAKE_NM


def _up(v: float) -> float:
    return math.nextafter(v, math.inf)


def _down(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _run(
    f: SensorFrame,
    *,
    c: CompiledCalibration = C,
    demand_nm: float = 0.0,
    w_gbin: float | None = None,
    reconnect: bool = False,
    releasing: bool = False,
    starter: Starter | None = None,
) -> Outputs:
    d = Derived()
    d.update(f, c)
    d.carrier_demand_nm = demand_nm
    d.brake_nm = BRAKE_NM
    if w_gbin is not None:
        d.w_gbin = w_gbin
    o = Outputs()
    o.begin(BRAKE_NM)
    o.reconnect = reconnect
    seq = ClutchSequencer()
    seq.releasing = releasing
    engine_drive(f, c, d, o, seq, starter if starter is not None else Starter(FaultPolicy(c)))
    return o


RUNNING = replace(FRAME, engine_running=True, c1_locked=True, c0_locked=True)
STOPPED = replace(FRAME, engine_running=False, engine_speed_radps=0.0, c0_pressure_pa=0.0)


def test_reconnect_brings_the_bus_to_rest_with_the_hold_torque_from_the_stop_speed_up() -> None:
    for v in (C.stop_mps, _up(C.stop_mps), 5.0):
        o = _run(replace(RUNNING, vehicle_speed_mps=v), reconnect=True, demand_nm=500.0)
        assert o.friction == C.hold_nm, v
        assert o.sub is SubState.STOP_TO_RESTART
        assert not o.fuel and o.throttle == 0.0 and not o.start
    # below the stop speed the pedal's brake is left as it is (the standstill mode holds)
    o = _run(replace(RUNNING, vehicle_speed_mps=_down(C.stop_mps)), reconnect=True)
    assert o.friction == BRAKE_NM and o.sub is SubState.STOP_TO_RESTART
    # a harder pedal than the hold torque is kept
    d_big = 2.0 * C.hold_nm
    f = replace(RUNNING, vehicle_speed_mps=5.0)
    d = Derived()
    d.update(f, C)
    o = Outputs()
    o.begin(d_big)
    o.reconnect = True
    engine_drive(f, C, d, o, ClutchSequencer(), Starter(FaultPolicy(C)))
    assert o.friction == d_big


def test_without_reconnect_a_running_engine_is_driven() -> None:
    o = _run(RUNNING, demand_nm=500.0)
    assert o.fuel and o.sub is SubState.ACTIVE and o.friction == BRAKE_NM
    assert o.throttle > 0.0


@pytest.mark.parametrize("demand_nm", [0.0, 100.0, 450.0, 2000.0])
@pytest.mark.parametrize("we", [C.stall_radps, C.idle_radps, 150.0, 250.0])
def test_running_throttle_is_the_demand_over_the_wot_torque(demand_nm: float, we: float) -> None:
    o = _run(replace(RUNNING, engine_speed_radps=we), demand_nm=demand_nm)
    assert o.fuel and not o.start
    assert o.throttle == pytest.approx(demand_nm / C.wot_nm_at(we), rel=1e-12)


def _flat_wot(nm: float) -> CompiledCalibration:
    n = len(CAL.vehicle.engine_speed_axis_rpm)
    return CompiledCalibration.from_calibration(
        set_by_path(CAL, "vehicle.engine_wot_torque_nm", [nm] * n)
    )


def test_running_throttle_with_no_engine_torque_is_zero() -> None:
    """An engine map with (next to) no torque at the speed: no throttle asked (no division),
    from 1 N m down; just above it the demand over the torque again."""
    for nm in (0.0, 0.5, 1.0):
        c = _flat_wot(nm)
        o = _run(RUNNING, c=c, demand_nm=0.5)
        assert o.throttle == 0.0 and o.fuel, nm
    for nm in (_up(1.0), 1.5, 2.0, 3.0):
        c = _flat_wot(nm)
        o = _run(RUNNING, c=c, demand_nm=0.5)
        assert o.throttle == pytest.approx(0.5 / nm, rel=1e-12), nm


def test_a_running_engine_ends_the_start_attempts() -> None:
    starter = Starter(FaultPolicy(C))
    starter.attempts = C.max_attempts - 1
    starter.ticks = 7
    starter.pausing = True
    _run(RUNNING, starter=starter)
    assert starter.attempts == 0 and starter.ticks == 0 and not starter.pausing


# --- engine stopped, C1 open ------------------------------------------------------------------

DECOUPLED = replace(STOPPED, c1_locked=False)


@pytest.mark.parametrize("w", [0.0, 0.5 * C.idle_radps, C.idle_radps, _down(1.1 * C.idle_radps)])
def test_decoupled_and_too_slow_to_reconnect_brakes_to_a_stop(w: float) -> None:
    o = _run(DECOUPLED, w_gbin=w)
    assert o.sub is SubState.STOP_TO_RESTART
    assert o.friction == C.hold_nm and not o.start and not o.fuel


@pytest.mark.parametrize("w", [1.1 * C.idle_radps, 1.5 * C.idle_radps, 2.2 * C.idle_radps])
def test_decoupled_fast_enough_gets_the_electric_start(w: float) -> None:
    o = _run(DECOUPLED, w_gbin=w)
    assert o.sub is SubState.CRANKING and o.start
    assert o.friction == BRAKE_NM


# --- engine stopped, C1 locked -----------------------------------------------------------------

COUPLED = replace(STOPPED, c1_locked=True)
W_COUPLED = 1.5 * C.idle_radps  # gearbox input at which the engine may run coupled


def test_coupled_slow_is_not_braked_to_a_stop() -> None:
    """Braking to a stop is for C1 open only: with C1 locked the engine is cranked (or C0
    let go first), whatever the gearbox speed."""
    for w in (0.0, 0.5 * C.idle_radps):
        o = _run(COUPLED, w_gbin=w)
        assert o.sub is SubState.CRANKING and o.start and o.friction == BRAKE_NM, w


def test_turned_at_firing_speed_fires_without_the_starter() -> None:
    for we in (C.firing_radps, _up(C.firing_radps), C.idle_radps):
        o = _run(replace(COUPLED, engine_speed_radps=we), w_gbin=W_COUPLED)
        assert o.fuel and o.sub is SubState.FIRING and not o.start, we
        assert o.throttle == 0.0
    o = _run(replace(COUPLED, engine_speed_radps=_down(C.firing_radps)), w_gbin=W_COUPLED)
    assert o.start and o.sub is SubState.CRANKING and not o.fuel


def test_turned_at_firing_speed_but_too_slow_to_run_coupled_is_cranked() -> None:
    w_low = C.idle_radps - 2.0 * C.slip_tol_radps
    f = replace(COUPLED, engine_speed_radps=C.idle_radps)
    assert not C.engine_runs_coupled(w_low, 0.0)
    o = _run(f, w_gbin=w_low)
    assert o.start and o.fuel and o.sub is SubState.FIRING  # by the starter, fuelled
    # the same gearbox speed with the demand that lets it lug there: fires coupled
    assert C.engine_runs_coupled(w_low, C.coupled_min_nm)
    o = _run(f, w_gbin=w_low, demand_nm=C.coupled_min_nm)
    assert o.sub is SubState.FIRING and not o.start


def test_firing_by_the_vehicle_counts_as_a_start_attempt() -> None:
    """Each tick turned-and-fuelled runs the attempt's crank timeout: one attempt is counted
    once it has lasted crank_timeout_ticks + 1 ticks, and the law then pauses for a retry."""
    starter = Starter(FaultPolicy(C))
    f = replace(COUPLED, engine_speed_radps=C.idle_radps)
    for _ in range(C.crank_timeout_ticks):
        o = _run(f, w_gbin=W_COUPLED, starter=starter)
        assert o.sub is SubState.FIRING
    assert starter.attempts == 0 and starter.ticks == C.crank_timeout_ticks
    _run(f, w_gbin=W_COUPLED, starter=starter)
    assert starter.attempts == 1 and starter.pausing


def test_c0_lets_go_first_above_a_tenth_of_its_release_pressure() -> None:
    edge = 0.1 * C.release_pa
    f = replace(COUPLED, engine_speed_radps=0.0)
    for p in (_up(edge), C.release_pa, 2.0 * C.release_pa):
        o = _run(replace(f, c0_pressure_pa=p), w_gbin=W_COUPLED)
        assert o.sub is SubState.RELEASING and not o.start and not o.fuel, p
    for p in (edge, 0.5 * edge, 0.0):
        o = _run(replace(f, c0_pressure_pa=p), w_gbin=W_COUPLED)
        assert o.sub is SubState.CRANKING and o.start, p
    # with C1 open the pressure on C0 does not matter (the starter turns the engine alone)
    o = _run(replace(DECOUPLED, c0_pressure_pa=C.release_pa), w_gbin=W_COUPLED)
    assert o.sub is SubState.CRANKING and o.start


def test_no_electric_start_while_a_clutch_is_released() -> None:
    for f in (COUPLED, DECOUPLED):
        o = _run(f, w_gbin=W_COUPLED, releasing=True)
        assert not o.start and not o.fuel and o.sub is SubState.ACTIVE


def test_electric_start_fuels_from_the_firing_speed() -> None:
    for we, fuel in (
        (0.0, False),
        (_down(C.firing_radps), False),
        (C.firing_radps, True),
        (_up(C.firing_radps), True),
    ):
        o = _run(replace(DECOUPLED, engine_speed_radps=we), w_gbin=W_COUPLED)
        assert o.start and o.fuel is fuel, we
        assert o.sub is (SubState.FIRING if fuel else SubState.CRANKING)


def test_electric_start_pauses_after_the_crank_timeout() -> None:
    starter = Starter(FaultPolicy(C))
    for _ in range(C.crank_timeout_ticks):
        o = _run(DECOUPLED, w_gbin=W_COUPLED, starter=starter)
        assert o.start and o.sub is SubState.CRANKING
    o = _run(DECOUPLED, w_gbin=W_COUPLED, starter=starter)
    assert o.sub is SubState.RETRY_PAUSE and not o.start and not o.fuel
    assert starter.attempts == 1
