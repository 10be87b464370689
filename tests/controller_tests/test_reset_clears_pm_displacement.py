"""A key cycle (SupervisoryController.reset) forgets the P/M displacement last commanded.

The supervisor hands last tick's displacement command to the shift gate, whose lagged estimate
of the P/M's displacement holds a gear change back while it is above 5 % (shift unloading,
controller/shifting.py). After reset nothing has been commanded yet, so nothing is displaced:
a bus keyed on while rolling in first gear gets the 1 -> 2 upshift on the very tick the
schedule first wants it, with no SHIFTING sub-state, also after a run that did displace the P/M.
"""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SubState, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.scenario import IdealActuators

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
UP12 = C.up_mps[0][0]  # 1 -> 2 upshift speed at pedal 0
# keyed on while rolling in first gear, engine off, every clutch open, pedals released
ROLLING = replace(
    FRAME,
    gear=1,
    engine_running=False,
    engine_speed_radps=0.0,
    pm_speed_radps=0.0,
    ring_speed_radps=0.0,
    carrier_speed_radps=0.0,
    c2_locked=False,
)


def _upshift_on_first_request(ctl: SupervisoryController) -> None:
    below, above = UP12 - 0.01, UP12 + 0.01
    cmd, diag = ctl.step(replace(ROLLING, vehicle_speed_mps=below))
    assert diag.mode is Mode.STANDSTILL
    assert cmd.requested_gear == 1 and cmd.pm_displacement_cmd == 0.0
    cmd, diag = ctl.step(replace(ROLLING, vehicle_speed_mps=above))
    assert cmd.requested_gear == 2  # not held back for a displacement never commanded
    assert diag.sub_state is not SubState.SHIFTING


def test_fresh_controller_shifts_at_once() -> None:
    _upshift_on_first_request(SupervisoryController(C))


def test_reset_after_hydraulic_drive_shifts_at_once() -> None:
    ctl = SupervisoryController(C)
    act = IdealActuators(C)
    inputs: dict[str, object] = {"key_on": True, "accumulator_pressure_bar": 250.0}
    x_max = 0.0
    for tick in range(60):
        if tick == 20:
            inputs["accel_pedal"] = 0.3  # hydraulic launch
        cmd, diag = ctl.step(act.frame(inputs))
        act.answer(cmd, diag)
        x_max = max(x_max, cmd.pm_displacement_cmd)
    assert diag.mode is Mode.HYDRAULIC_DRIVE
    assert x_max > 0.5  # the P/M was displaced well beyond the 5 % shift gate
    ctl.reset()
    _upshift_on_first_request(ctl)
