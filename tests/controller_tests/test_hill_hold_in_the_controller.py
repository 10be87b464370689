"""The hill hold as the supervisor applies it (controller/hill_hold.py through
SupervisoryController._hold): which modes and speeds count as standing, and how long the hold
carries into the launch.

- "Standing" is a standstill mode *below* the stop speed: a bus keyed on while rolling at or
  above the stop speed, accelerator pressed, is not held (no friction brake); just below the
  stop speed it is held (come to rest with the accelerator pressed, a hop).
- Launching from a held standstill, the hold stays on into hydraulic drive while the drive
  torque estimated from the last command is short of the need (the lesser of
  launch_hold_torque_nm and the driver's demand). The P/M's displacement estimate follows the
  command with the first-order lag pm_displacement_lag_s, so after k ticks the P/M can give at
  most (1 - (1 - a)^k) of its torque at full displacement (a = dt / (lag + dt)): for every
  tick on which that bound is short of the need, the hold must still be on.
"""

from __future__ import annotations

import math
from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.scenario import IdealActuators

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
P_PA = 250e5
# keyed on with the accelerator pressed, engine off, clutches open, first gear
KEYED_ON = replace(
    FRAME,
    gear=1,
    accel_pedal=0.3,
    engine_running=False,
    engine_speed_radps=0.0,
    pm_speed_radps=0.0,
    ring_speed_radps=0.0,
    carrier_speed_radps=0.0,
    c2_locked=False,
    accumulator_pressure_pa=P_PA,
)


def _friction_first_ticks(v_mps: float, n: int = 5) -> list[float]:
    """Fresh controller, n frames at speed v with the accelerator pressed: the friction
    commands (the dwell of STANDSTILL keeps it there, no launch yet)."""
    assert n < C.mode_dwell_ticks
    ctl = SupervisoryController(C)
    out = []
    for _ in range(n):
        cmd, diag = ctl.step(replace(KEYED_ON, vehicle_speed_mps=v_mps))
        assert Mode(diag.mode) is Mode.STANDSTILL
        out.append(cmd.friction_brake_torque_nm)
    return out


def test_rolling_at_or_above_the_stop_speed_is_not_held() -> None:
    for v in (C.stop_mps, math.nextafter(C.stop_mps, math.inf), 2.0 * C.stop_mps, 3.0):
        assert _friction_first_ticks(v) == [0.0] * 5, v


def test_below_the_stop_speed_a_pressed_accelerator_is_still_held() -> None:
    for v in (math.nextafter(C.stop_mps, 0.0), 0.5 * C.stop_mps, 0.0):
        assert _friction_first_ticks(v) == [C.hold_nm] * 5, v


def test_hold_carries_into_the_launch_while_the_drive_cannot_have_built() -> None:
    ctl = SupervisoryController(C)
    act = IdealActuators(C)
    held: dict[str, object] = {"key_on": True, "accumulator_pressure_pa": P_PA}
    for _ in range(2 * C.mode_dwell_ticks):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
    assert Mode(diag.mode) is Mode.STANDSTILL
    assert cmd.friction_brake_torque_nm == C.hold_nm
    held["accel_pedal"] = 1.0  # the demand is above the launch hold torque: need = that
    need = C.launch_hold_nm
    assert C.wheel_torque_demand_nm(0.0, 1.0) > need
    # the most the P/M can give at the wheels, engine off, through the locked coupler
    max_drive = C.pm_max_ring_nm(P_PA) * C.overall_ratio(1) * C.eta_driveline
    a = C.dt_s / (C.pm_lag_s + C.dt_s)
    short = [k for k in range(1, 200) if (1.0 - (1.0 - a) ** k) * max_drive < need]
    assert len(short) >= 3  # the bound leaves something to check
    friction = []
    for _ in range(C.launch_hold_ticks + 5):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
        assert Mode(diag.mode) is Mode.HYDRAULIC_DRIVE
        friction.append(cmd.friction_brake_torque_nm)
    # held on every tick on which the drive cannot yet reach the need (the first is tick 1:
    # the command of the tick before it was the standstill's, x = 0)
    assert friction[: len(short) + 1] == [C.hold_nm] * (len(short) + 1)
    # and released for good by the launch hold timeout at the latest
    assert friction[C.launch_hold_ticks :] == [0.0] * 5
