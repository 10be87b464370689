"""The output guards (controller/output_guards.py) at each limit, from both sides, to the bit.

Each limit is hit exactly and one floating-point step either side of it: a guard whose
comparison is flipped or whose boundary moves by one (``<`` to ``<=``) fails here. The P/M's
sign convention (signals.py): motoring when displacement and P/M speed have the same sign
(x * w_pm > 0, the accumulator discharges), pumping when they differ (it charges).
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from controller import Mode, SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.derived import Derived
from controller.output_guards import clamp, guard_outputs
from controller.sequencer import ClutchSequencer
from controller.signals import CommandFrame, SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
P_MID = 0.5 * (C.p_min_pa + C.p_max_pa)
W_PM = 100.0  # rad/s: a P/M turning forwards, well below its maximum speed

FRAME = SensorFrame(
    accel_pedal=0.0,
    brake_pedal=0.0,
    vehicle_speed_mps=5.0,
    engine_speed_radps=C.idle_radps,
    pm_speed_radps=W_PM,
    ring_speed_radps=W_PM,
    carrier_speed_radps=W_PM,
    accumulator_pressure_pa=P_MID,
    accumulator_gas_temperature_k=300.0,
    c0_pressure_pa=0.0,
    c1_pressure_pa=0.0,
    c2_pressure_pa=0.0,
    c0_locked=False,
    c1_locked=False,
    c2_locked=True,
    engine_running=True,
    gear=2,
    key_on=True,
)


def _guard(
    x: float = 0.0,
    mode: Mode = Mode.HYDRAULIC_DRIVE,
    c: CompiledCalibration = C,
    clutches: tuple[float, float, float] = (0.0, 0.0, 1.0),
    prev: tuple[float, float, float] | None = None,
    x_sync: float | None = None,
    inhibited: bool = False,
    **frame: object,
) -> tuple[CommandFrame, Outputs]:
    """One call of the output guards with C2 held engaged (the P/M connected) by default."""
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, c)
    o = Outputs()
    o.x = x
    o.x_sync = x_sync
    seq = ClutchSequencer()
    seq.cmd = list(clutches)
    seq.prev = list(clutches if prev is None else prev)
    cmd = guard_outputs(f, c, d, o, seq, mode, 2, inhibited)
    return cmd, o


def _below(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _above(v: float) -> float:
    return math.nextafter(v, math.inf)


# --- p_max: pumping cut at and above it, motoring allowed ---


@pytest.mark.parametrize("w_pm", [W_PM, -W_PM])
def test_pumping_cut_at_and_above_p_max_and_allowed_just_below(w_pm: float) -> None:
    pumping = -0.4 if w_pm > 0 else 0.4  # opposite sign to the P/M speed
    for p in (C.p_max_pa, _above(C.p_max_pa), C.p_max_pa + 1e5):
        cmd, _ = _guard(pumping, accumulator_pressure_pa=p, pm_speed_radps=w_pm)
        assert cmd.pm_displacement_cmd == 0.0, p
    cmd, _ = _guard(pumping, accumulator_pressure_pa=_below(C.p_max_pa), pm_speed_radps=w_pm)
    assert cmd.pm_displacement_cmd == pumping


@pytest.mark.parametrize("w_pm", [W_PM, -W_PM])
def test_motoring_allowed_at_and_above_p_max(w_pm: float) -> None:
    motoring = 0.4 if w_pm > 0 else -0.4
    for p in (_below(C.p_max_pa), C.p_max_pa, C.p_max_pa + 1e5):
        cmd, _ = _guard(motoring, accumulator_pressure_pa=p, pm_speed_radps=w_pm)
        assert cmd.pm_displacement_cmd == motoring, p


def test_p_max_with_the_pm_at_rest_keeps_the_command() -> None:
    # x * w = 0: neither pumping nor motoring; the p_max cut needs a pumping direction
    cmd, _ = _guard(0.3, accumulator_pressure_pa=C.p_max_pa, pm_speed_radps=0.0)
    assert cmd.pm_displacement_cmd == 0.3


# --- p_min: motoring cut at and below it, pumping allowed ---


@pytest.mark.parametrize("w_pm", [W_PM, -W_PM])
def test_motoring_cut_at_and_below_p_min_and_allowed_just_above(w_pm: float) -> None:
    motoring = 0.4 if w_pm > 0 else -0.4
    for p in (C.p_min_pa, _below(C.p_min_pa), C.p_min_pa - 1e5):
        cmd, _ = _guard(motoring, accumulator_pressure_pa=p, pm_speed_radps=w_pm)
        assert cmd.pm_displacement_cmd == 0.0, p
    cmd, _ = _guard(motoring, accumulator_pressure_pa=_above(C.p_min_pa), pm_speed_radps=w_pm)
    assert cmd.pm_displacement_cmd == motoring


@pytest.mark.parametrize("w_pm", [W_PM, -W_PM])
def test_pumping_allowed_at_and_below_p_min(w_pm: float) -> None:
    pumping = -0.4 if w_pm > 0 else 0.4
    for p in (C.p_min_pa, C.p_min_pa - 1e5):
        cmd, _ = _guard(pumping, accumulator_pressure_pa=p, pm_speed_radps=w_pm)
        assert cmd.pm_displacement_cmd == pumping, p


def test_at_p_min_a_pm_below_1_radps_gets_no_displacement_either_way() -> None:
    # near rest the direction is unknown: any displacement could motor it
    for x in (0.4, -0.4):
        for w in (0.0, _below(1.0), -_below(1.0)):
            cmd, _ = _guard(x, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=w)
            assert cmd.pm_displacement_cmd == 0.0, (x, w)
    # at 1 rad/s the direction counts again: pumping passes
    cmd, _ = _guard(-0.4, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=1.0)
    assert cmd.pm_displacement_cmd == -0.4
    # above p_min the crawl rule does not apply
    cmd, _ = _guard(0.4, accumulator_pressure_pa=_above(C.p_min_pa), pm_speed_radps=0.0)
    assert cmd.pm_displacement_cmd == 0.4


# --- P/M overspeed ---


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_no_motoring_above_the_pm_maximum_speed_pumping_allowed(sign: float) -> None:
    w_max = C.pm_max_speed_radps
    cmd, _ = _guard(0.4 * sign, pm_speed_radps=sign * w_max)
    assert cmd.pm_displacement_cmd == 0.4 * sign  # at the limit: allowed
    cmd, _ = _guard(0.4 * sign, pm_speed_radps=sign * _above(w_max))
    assert cmd.pm_displacement_cmd == 0.0
    cmd, _ = _guard(-0.4 * sign, pm_speed_radps=sign * _above(w_max))
    assert cmd.pm_displacement_cmd == -0.4 * sign  # pumping slows it: allowed


# --- the P/M kept still ---


def test_pm_kept_still_with_c2_open_unless_synchronising() -> None:
    cmd, _ = _guard(0.4, clutches=(0.0, 0.0, 0.0))
    assert cmd.pm_displacement_cmd == 0.0
    cmd, _ = _guard(0.0, clutches=(0.0, 0.0, 0.0), x_sync=0.2)
    assert cmd.pm_displacement_cmd == 0.0  # not syncing C2: still held
    f = FRAME
    d = Derived()
    d.update(f, C)
    o = Outputs()
    o.x_sync = 0.2
    seq = ClutchSequencer()
    seq.syncing = [False, False, True]
    cmd = guard_outputs(f, C, d, o, seq, Mode.HYDRAULIC_DRIVE, 2)
    assert cmd.pm_displacement_cmd == 0.2
    # a partly applied C2 counts as connected
    cmd, _ = _guard(0.4, clutches=(0.0, 0.0, 0.5))
    assert cmd.pm_displacement_cmd == 0.4 and cmd.c2_capacity_cmd == 0.5


@pytest.mark.parametrize("mode", [Mode.LIMP_HOME, Mode.OFF])
def test_pm_at_zero_in_limp_home_and_off(mode: Mode) -> None:
    cmd, _ = _guard(0.4, mode=mode)
    assert cmd.pm_displacement_cmd == 0.0


def test_pm_at_zero_without_hydraulics_or_when_inhibited() -> None:
    cmd, _ = _guard(0.4, inhibited=True)
    assert cmd.pm_displacement_cmd == 0.0
    conv = CompiledCalibration.from_calibration(load_calibration("conventional"))
    assert not conv.hydraulics
    cmd, _ = _guard(0.4, c=conv)
    assert cmd.pm_displacement_cmd == 0.0
    cmd, _ = _guard(0.4)
    assert cmd.pm_displacement_cmd == 0.4  # and none of these: it passes


def test_displacement_clamped_into_minus_one_one() -> None:
    assert _guard(1.5)[0].pm_displacement_cmd == 1.0
    assert _guard(-1.5, pm_speed_radps=-W_PM)[0].pm_displacement_cmd == -1.0
    assert _guard(1.0)[0].pm_displacement_cmd == 1.0
    assert _guard(-1.0, pm_speed_radps=-W_PM)[0].pm_displacement_cmd == -1.0


# --- arbitration ---


def test_brake_pedal_cancels_propulsion_but_not_pumping_or_a_synchroniser() -> None:
    on = C.brake_on
    cmd, _ = _guard(0.4, brake_pedal=on)
    assert cmd.pm_displacement_cmd == 0.0
    cmd, _ = _guard(0.4, brake_pedal=_below(on))
    assert cmd.pm_displacement_cmd == 0.4
    cmd, _ = _guard(-0.4, brake_pedal=on)
    assert cmd.pm_displacement_cmd == -0.4  # pumping brakes: kept
    cmd, _ = _guard(0.0, x_sync=0.4, brake_pedal=on)
    assert cmd.pm_displacement_cmd == 0.4
    cmd, _ = _guard(0.4, mode=Mode.BRAKING_HIGH, brake_pedal=on)
    assert cmd.pm_displacement_cmd == 0.4  # not a propulsion mode


def test_synchroniser_overrides_the_control_law() -> None:
    cmd, _ = _guard(0.4, x_sync=-0.2)
    assert cmd.pm_displacement_cmd == -0.2
    cmd, _ = _guard(0.4, x_sync=0.0)
    assert cmd.pm_displacement_cmd == 0.0


def test_neutral_zeroes_the_pm_and_reports_shifting() -> None:
    cmd, o = _guard(0.4, gear=0)
    assert cmd.pm_displacement_cmd == 0.0 and o.sub is SubState.SHIFTING
    cmd, o = _guard(0.0, x_sync=0.3, gear=0)
    assert cmd.pm_displacement_cmd == 0.3 and o.sub is SubState.SHIFTING
    cmd, o = _guard(0.4, gear=1)
    assert cmd.pm_displacement_cmd == 0.4 and o.sub is SubState.ACTIVE
    # at standstill neutral is no shift
    _, o = _guard(0.0, mode=Mode.STANDSTILL, gear=0)
    assert o.sub is SubState.ACTIVE
    _, o = _guard(0.0, mode=Mode.OFF, gear=0)
    assert o.sub is SubState.NONE


def test_interlock_holds_back_an_engagement_in_a_releasing_tick() -> None:
    # C1 released this tick (prev 1 -> 0): C0's new engagement waits
    cmd, _ = _guard(0.0, clutches=(1.0, 0.0, 1.0), prev=(0.0, 1.0, 1.0))
    assert (cmd.c0_capacity_cmd, cmd.c1_capacity_cmd) == (0.0, 0.0)
    # nothing released: the engagement passes
    cmd, _ = _guard(0.0, clutches=(1.0, 1.0, 1.0), prev=(0.0, 1.0, 1.0))
    assert cmd.c0_capacity_cmd == 1.0


# --- engine, starter, friction brake ---


def test_throttle_needs_fuel_and_an_engine_below_its_maximum_speed() -> None:
    def throttle(fuel: bool, we: float, t: float = 0.5) -> float:
        f = replace(FRAME, engine_speed_radps=we)
        d = Derived()
        d.update(f, C)
        o = Outputs()
        o.throttle, o.fuel = t, fuel
        seq = ClutchSequencer()
        return guard_outputs(f, C, d, o, seq, Mode.ENGINE_DRIVE, 2).throttle

    assert throttle(True, C.engine_max_radps) == 0.5
    assert throttle(True, _above(C.engine_max_radps)) == 0.0
    assert throttle(False, C.idle_radps) == 0.0
    assert throttle(True, C.idle_radps, 1.5) == 1.0
    assert throttle(True, C.idle_radps, -0.5) == 0.0


def test_throttle_synchroniser_overrides_and_fuels() -> None:
    f = FRAME
    d = Derived()
    d.update(f, C)
    o = Outputs()
    o.throttle, o.fuel, o.throttle_sync = 0.0, False, 0.3
    cmd = guard_outputs(f, C, d, o, ClutchSequencer(), Mode.ENGINE_DRIVE, 2)
    assert cmd.throttle == 0.3 and cmd.fuel_enable


def test_starter_cut_out_at_its_limit_speed() -> None:
    def start(we: float) -> bool:
        f = replace(FRAME, engine_speed_radps=we, engine_running=False)
        d = Derived()
        d.update(f, C)
        o = Outputs()
        o.start = True
        return guard_outputs(f, C, d, o, ClutchSequencer(), Mode.STANDSTILL, 1).engine_start_request

    assert start(_below(C.starter_limit_radps))
    assert not start(C.starter_limit_radps)
    assert start(0.0)


def test_friction_brake_within_zero_and_its_maximum() -> None:
    def friction(nm: float) -> float:
        d = Derived()
        d.update(FRAME, C)
        o = Outputs()
        o.friction = nm
        seq = ClutchSequencer()
        return guard_outputs(FRAME, C, d, o, seq, Mode.ENGINE_DRIVE, 2).friction_brake_torque_nm

    assert friction(C.brake_max_nm + 1.0) == C.brake_max_nm
    assert friction(C.brake_max_nm) == C.brake_max_nm
    assert friction(-1.0) == 0.0
    assert friction(100.0) == 100.0
    assert friction(math.nan) == 0.0


def test_clutch_commands_clamped_and_kept_as_prev() -> None:
    f = FRAME
    d = Derived()
    d.update(f, C)
    seq = ClutchSequencer()
    seq.cmd = [1.5, -0.5, 0.5]
    seq.prev = [1.0, 0.0, 1.0]
    cmd = guard_outputs(f, C, d, Outputs(), seq, Mode.ENGINE_DRIVE, 3)
    assert (cmd.c0_capacity_cmd, cmd.c1_capacity_cmd, cmd.c2_capacity_cmd) == (1.0, 0.0, 0.5)
    assert seq.prev == [1.0, 0.0, 0.5] and cmd.requested_gear == 3


def test_clamp() -> None:
    assert clamp(0.5, 0.0, 1.0) == 0.5
    assert clamp(0.0, 0.0, 1.0) == 0.0
    assert clamp(1.0, 0.0, 1.0) == 1.0
    assert clamp(2.0, 0.0, 1.0) == 1.0
    assert clamp(-2.0, 0.0, 1.0) == 0.0
    assert clamp(math.nan, -1.0, 1.0) == -1.0


def test_outputs_begin_commands_nothing_but_the_pedal_friction() -> None:
    o = Outputs()
    o.x, o.throttle, o.fuel, o.start, o.sub = 0.7, 0.5, True, True, SubState.SHIFTING
    o.x_sync, o.throttle_sync, o.reconnect = 0.1, 0.1, True
    o.begin(123.0)
    assert (o.x, o.throttle, o.fuel, o.start) == (0.0, 0.0, False, False)
    assert (o.x_sync, o.throttle_sync, o.reconnect) == (None, None, False)
    assert o.sub is SubState.ACTIVE and o.friction == 123.0
    fresh = Outputs()
    assert fresh.x == 0.0 and fresh.friction == 0.0 and not fresh.engine_wanted
