"""The output guards (controller/output_guards.py) hold for every command, however small, and
clamp every output on its own.

test_output_guards.py hits each limit with a large command (x * w_pm of tens); here the
P/M limits are checked with commands whose power is small (|x * w_pm| below 1), since "no
motoring at or below p_min" means any motoring; each clutch's command is clamped separately
(partly applied, negative, above 1); the friction brake passes a small torque unchanged; and
the starter is only requested when asked. The P/M's sign convention (signals.py): motoring
when displacement and P/M speed have the same sign, pumping when they differ.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME, _guard

from controller import Mode, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.derived import Derived
from controller.output_guards import guard_outputs
from controller.sequencer import ClutchSequencer
from controller.signals import CommandFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
W_SLOW = 2.0  # rad/s: a P/M turning slowly, above the 1 rad/s where its direction is unknown


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_p_min_cuts_motoring_of_small_power_and_keeps_small_pumping(sign: float) -> None:
    w = sign * W_SLOW
    for x in (0.4, 0.01, 1e-6):  # x * w from 0.8 down to 2e-6, all motoring
        cmd, _ = _guard(sign * x, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == 0.0, x
        # just above p_min the same command passes
        above = math.nextafter(C.p_min_pa, math.inf)
        cmd, _ = _guard(sign * x, accumulator_pressure_pa=above, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == sign * x, x
    for x in (0.4, 0.01, 1e-6):  # pumping at p_min charges: allowed
        cmd, _ = _guard(-sign * x, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == -sign * x, x


def test_p_min_near_rest_cuts_full_displacement_of_either_sign() -> None:
    # below 1 rad/s the direction is unknown: even a full-stroke command could motor it
    for x in (1.0, -1.0, 0.5, -0.5):
        for w in (0.0, 0.5, -0.5):
            cmd, _ = _guard(x, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=w)
            assert cmd.pm_displacement_cmd == 0.0, (x, w)
    # from 1 rad/s on the direction is known again: pumping passes
    for w in (1.0, 1.5):
        cmd, _ = _guard(-0.4, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == -0.4, w
    # a zero command stays zero
    cmd, _ = _guard(0.0, accumulator_pressure_pa=C.p_min_pa, pm_speed_radps=0.0)
    assert cmd.pm_displacement_cmd == 0.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_p_max_cuts_pumping_of_small_power_and_keeps_small_motoring(sign: float) -> None:
    w = sign * W_SLOW
    for x in (0.4, 0.01, 1e-6):
        cmd, _ = _guard(-sign * x, accumulator_pressure_pa=C.p_max_pa, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == 0.0, x  # pumping at p_max: cut
        below = math.nextafter(C.p_max_pa, -math.inf)
        cmd, _ = _guard(-sign * x, accumulator_pressure_pa=below, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == -sign * x, x
        cmd, _ = _guard(sign * x, accumulator_pressure_pa=C.p_max_pa, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == sign * x, x  # motoring discharges: allowed


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_overspeed_cuts_small_motoring_and_keeps_small_pumping(sign: float) -> None:
    w = sign * math.nextafter(C.pm_max_speed_radps, math.inf)
    for x in (1e-3, 1e-6):  # |x * w| below 1
        cmd, _ = _guard(sign * x, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == 0.0, x
        cmd, _ = _guard(-sign * x, pm_speed_radps=w)
        assert cmd.pm_displacement_cmd == -sign * x, x


def _clutches(cmd_in: list[float]) -> tuple[CommandFrame, ClutchSequencer]:
    """The output guards over clutch commands ``cmd_in``; every clutch was applied last tick,
    so that no release happens in this tick (the interlock holds nothing back)."""
    d = Derived()
    d.update(FRAME, C)
    seq = ClutchSequencer()
    seq.cmd = list(cmd_in)
    seq.prev = [1.0, 1.0, 1.0]
    return guard_outputs(FRAME, C, d, Outputs(), seq, Mode.ENGINE_DRIVE, 2), seq


@pytest.mark.parametrize("i", [0, 1, 2])
@pytest.mark.parametrize(
    ("value", "clamped"),
    [(0.3, 0.3), (0.999, 0.999), (1.0, 1.0), (1.5, 1.0), (-0.5, 0.0), (-2.0, 0.0), (math.nan, 0.0)],
)
def test_each_clutch_command_clamped_into_0_1_on_its_own(
    i: int, value: float, clamped: float
) -> None:
    others = [0.6, 0.6, 0.6]
    cmd_in = list(others)
    cmd_in[i] = value
    cmd, seq = _clutches(cmd_in)
    want = list(others)
    want[i] = clamped
    got = [cmd.c0_capacity_cmd, cmd.c1_capacity_cmd, cmd.c2_capacity_cmd]
    assert got == want
    # the sequencer's commands are clamped in place and kept as its prev
    assert seq.cmd == want and seq.prev == want


def _friction(nm: float) -> float:
    d = Derived()
    d.update(FRAME, C)
    o = Outputs()
    o.friction = nm
    cmd = guard_outputs(FRAME, C, d, o, ClutchSequencer(), Mode.ENGINE_DRIVE, 2)
    return cmd.friction_brake_torque_nm


def test_small_friction_brake_torques_pass_unchanged() -> None:
    for nm in (0.0, 5e-324, 0.5, 0.999, 1.0, 1.5):
        assert _friction(nm) == nm, nm
    assert _friction(-0.5) == 0.0
    assert _friction(math.nextafter(0.0, -1.0)) == 0.0


def test_no_starter_request_unless_asked() -> None:
    def start(asked: bool, we: float) -> bool:
        f = replace(FRAME, engine_speed_radps=we, engine_running=False)
        d = Derived()
        d.update(f, C)
        o = Outputs()
        o.start = asked
        seq = ClutchSequencer()
        return guard_outputs(f, C, d, o, seq, Mode.STANDSTILL, 1).engine_start_request

    for we in (0.0, 0.5 * C.starter_limit_radps, C.starter_limit_radps, C.idle_radps):
        assert not start(False, we), we
    assert start(True, 0.0) and start(True, 0.5 * C.starter_limit_radps)
