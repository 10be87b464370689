"""Every way out of STANDSTILL waits for the mode's minimum dwell (min_mode_dwell_s): keyed on
with the accelerator already pressed (or the reserve already low), the bus stays in STANDSTILL
for at least ``mode_dwell_ticks`` ticks after the entry tick, then leaves by the expected row
within one more tick (the dwell counter is advanced after the guards are evaluated, so the
guards first see the full dwell on the tick after it has passed).

Rows: hydraulic_launch (charged), hydraulic_restart (the driver wants to go, engine off, too
little for a launch; or the reserve for a later restart running out, pedals released) and
engine_launch (engine running at idle, too little for a hydraulic restart).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from controller import Mode, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.scenario import IdealActuators

BASE = CompiledCalibration.from_calibration(load_calibration("baseline"))
IDLE = {"engine_running": True, "engine_speed_radps": BASE.idle_radps}
CASES = {
    "hydraulic_launch": (
        {"accumulator_pressure_pa": BASE.p_launch_pa + 5e6, "accel_pedal": 0.3},
        Mode.HYDRAULIC_DRIVE,
    ),
    "hydraulic_restart (driver)": (
        {"accumulator_pressure_pa": BASE.p_launch_pa - 5e5, "accel_pedal": 0.2},
        Mode.STANDSTILL_HYDRAULIC_START,
    ),
    "hydraulic_restart (reserve)": (
        {"accumulator_pressure_pa": BASE.p_restart_pa - 5e5, "accel_pedal": 0.0},
        Mode.STANDSTILL_HYDRAULIC_START,
    ),
    "engine_launch": (
        {"accumulator_pressure_pa": BASE.p_crank_pa - 1e6, "accel_pedal": 0.2, **IDLE},
        Mode.ENGINE_DRIVE,
    ),
}


@pytest.mark.parametrize("dwell", [BASE.mode_dwell_ticks, 5])
@pytest.mark.parametrize("case", list(CASES))
def test_standstill_is_left_only_after_its_dwell(case: str, dwell: int) -> None:
    assert BASE.p_restart_pa < BASE.p_launch_pa and BASE.p_crank_pa < BASE.p_restart_pa
    c = replace(BASE, mode_dwell_ticks=dwell)
    inputs, dest = CASES[case]
    ctl = SupervisoryController(c)
    act = IdealActuators(c)
    held = {"key_on": True, **inputs}
    modes = []
    for _ in range(dwell + 10):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
        modes.append(Mode(diag.mode))
    assert modes[0] is Mode.STANDSTILL  # the entry tick (key on)
    left = next(i for i, m in enumerate(modes) if m is not Mode.STANDSTILL)
    assert modes[left] is dest
    assert dwell <= left <= dwell + 1  # ticks after the entry tick
