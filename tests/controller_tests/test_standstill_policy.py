"""The standstill engine policy (controller/control_laws.py, StandstillPolicy): when the
drivetrain is locked for engine-off, and when that latch lets go.

The latch (``standby``) is set once the stopped engine is at rest and holds while it stays
stopped, so that the engine speed wobbling as the clutches apply does not flip the
configuration back. It lets go as soon as the engine runs or engine-off is no longer allowed
(too little pressure for a hydraulic restart): a later stop must wait again for the engine to
come to rest before the drivetrain is locked.
"""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, StandstillPolicy
from controller.derived import Derived
from controller.modes import MODE_CLUTCHES, STANDSTILL_ENGINE_OFF

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
P_HIGH = max(C.p_crank_pa, C.p_launch_pa) + 20e5
STILL = replace(
    FRAME,
    vehicle_speed_mps=0.0,
    accumulator_pressure_pa=P_HIGH,
    engine_running=False,
    engine_speed_radps=0.0,
)


def _decide(policy: StandstillPolicy, **frame: object) -> tuple[object, Outputs]:
    f = replace(STILL, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    o = Outputs()
    return policy.decide(Mode.STANDSTILL, f, C, d, o), o


def _latched() -> StandstillPolicy:
    policy = StandstillPolicy()
    targets, o = _decide(policy)
    assert targets == STANDSTILL_ENGINE_OFF and o.sub is SubState.ENGINE_OFF
    assert policy.standby
    # latched: a speed wobble while stopped does not undo it
    targets, o = _decide(policy, engine_speed_radps=20.0)
    assert targets == STANDSTILL_ENGINE_OFF and o.sub is SubState.ENGINE_OFF
    return policy


def test_engine_off_waits_for_the_engine_at_rest() -> None:
    policy = StandstillPolicy()
    targets, o = _decide(policy, engine_speed_radps=3.0)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL] and o.sub is SubState.ENGINE_STOPPING
    assert not policy.standby
    targets, o = _decide(policy, engine_speed_radps=2.9)
    assert targets == STANDSTILL_ENGINE_OFF and o.sub is SubState.ENGINE_OFF


def test_a_running_engine_lets_the_latch_go() -> None:
    policy = _latched()
    _, o = _decide(policy, engine_running=True, engine_speed_radps=C.idle_radps)
    assert not policy.standby and o.sub in (SubState.IDLING, SubState.ENGINE_STOPPING)
    # stopped again, still spinning down: not locked for engine-off yet
    targets, o = _decide(policy, engine_speed_radps=20.0)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL] and o.sub is SubState.ENGINE_STOPPING


def test_too_little_pressure_lets_the_latch_go() -> None:
    policy = _latched()
    targets, o = _decide(policy, accumulator_pressure_pa=C.p_crank_pa - 1e5)
    assert not policy.standby and o.engine_wanted  # electric start asked for
    # pressure back while the engine turns (cranking): not locked for engine-off
    targets, o = _decide(policy, engine_speed_radps=20.0)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL] and o.sub is SubState.ENGINE_STOPPING


def _ticks_to_stop(c: CompiledCalibration, **frame: object) -> int:
    """Ticks idling at standstill (engine running, the frame held) until the policy decides to
    stop the engine (sub-state ENGINE_STOPPING)."""
    policy = StandstillPolicy()
    f = replace(STILL, engine_running=True, engine_speed_radps=c.idle_radps, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, c)
    for k in range(1, 10 * c.engine_stop_delay_ticks + 10):
        o = Outputs()
        policy.decide(Mode.STANDSTILL, f, c, d, o)
        if o.sub is SubState.ENGINE_STOPPING:
            return k
        assert o.sub is SubState.IDLING and o.fuel and o.engine_wanted
    raise AssertionError("never stopped")


def test_engine_stop_delay_to_the_tick() -> None:
    assert C.start_stop and C.engine_stop_delay_ticks > 1
    assert _ticks_to_stop(C) == C.engine_stop_delay_ticks


def test_conventional_start_stop_delay_to_the_tick() -> None:
    c = CompiledCalibration.from_calibration(load_calibration("conventional_start_stop"))
    assert c.starter_start_stop and c.engine_stop_delay_ticks > 1
    # the brake held: no restart wanted, the engine stops after the delay
    assert _ticks_to_stop(c, brake_pedal=max(c.brake_off, c.brake_on)) == (
        c.engine_stop_delay_ticks
    )
