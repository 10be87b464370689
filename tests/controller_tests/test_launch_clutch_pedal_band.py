"""The launch clutch's pedal hysteresis as the supervisor runs it (controller/launch.py through
SupervisoryController._launch, which hands it C0's own command of the tick before).

In engine drive below idle speed at the gearbox input, C0 slips under launch control while the
accelerator is pressed (at or above accel_on). With the pedal let back into the band between
accel_off and accel_on, a slipping C0 stays applied (it was applied last tick) and a released
C0 stays released (it was not): the band is a hysteresis on C0's own state, whatever C1 (applied)
and C2 (released) were commanded.
"""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SubState, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
# engine drive at a crawl in first gear, engine idling on locked C1, C0 open, C2 open
CRAWL = replace(
    FRAME,
    gear=1,
    vehicle_speed_mps=1.0,
    c0_locked=False,
    c1_locked=True,
    c2_locked=False,
    engine_running=True,
    engine_speed_radps=C.idle_radps,
    carrier_speed_radps=C.idle_radps,
    ring_speed_radps=C.idle_radps,
    pm_speed_radps=0.0,
    accumulator_pressure_pa=C.p_crank_pa - 1e6,  # nothing for a hand-over to hydraulic drive
)
BAND = 0.5 * (C.accel_off + C.accel_on)


def _c0(first_pedal: float, n: int = 6) -> tuple[list[float], list[float]]:
    """C0 capacity commands: n ticks at first_pedal, then n ticks with the pedal in the band."""
    assert C.gearbox_input_radps(CRAWL.vehicle_speed_mps, CRAWL.gear) < C.idle_radps
    ctl = SupervisoryController(C)
    ctl._machine.set_state(Mode.ENGINE_DRIVE)
    ctl.timers.ticks_in_mode = 10 * C.mode_dwell_ticks
    before: list[float] = []
    after: list[float] = []
    for i in range(2 * n):
        cmd, diag = ctl.step(replace(CRAWL, accel_pedal=first_pedal if i < n else BAND))
        assert Mode(diag.mode) is Mode.ENGINE_DRIVE
        assert cmd.c1_capacity_cmd > 0.0 and cmd.c2_capacity_cmd == 0.0
        (before if i < n else after).append(cmd.c0_capacity_cmd)
        if i >= n and cmd.c0_capacity_cmd > 0.0:
            assert SubState(diag.sub_state) is SubState.LAUNCH
    return before, after


def test_a_slipping_c0_stays_applied_in_the_band() -> None:
    before, after = _c0(0.3)
    assert all(x > 0.0 for x in before)
    assert all(0.0 < x < 1.0 for x in after)  # still slipping under launch control


def test_a_released_c0_stays_released_in_the_band() -> None:
    before, after = _c0(0.0)
    assert before == after == [0.0] * len(before)
