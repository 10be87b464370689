"""The supervisor runs the synchronisers whenever the clutch sequencer synchronises a clutch.

Keyed on with the bus rolling in first gear, C1 and C2 reported locked, the coupler and the
engine at rest and C0 open: the standstill mode wants C0 applied, so the sequencer holds it open
to be synchronised (SYNCHRONISING) and the P/M, through the locked coupler, turns the carrier
up towards the gearbox input speed (controller/synchronisers.py, C0 row: pm_loaded on the whole
coupler): a positive displacement, within full displacement, on every tick of it; C0 is not
applied meanwhile.
"""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SubState, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
ROLLING_ON_A_STOPPED_COUPLER = replace(
    FRAME,
    gear=1,
    vehicle_speed_mps=1.0,
    c0_locked=False,
    c1_locked=True,
    c2_locked=True,
    engine_running=False,
    engine_speed_radps=0.0,
    carrier_speed_radps=0.0,
    ring_speed_radps=0.0,
    pm_speed_radps=0.0,
)


def test_c0_synchronised_by_the_pm_through_the_locked_coupler() -> None:
    f = ROLLING_ON_A_STOPPED_COUPLER
    assert C.gearbox_input_radps(f.vehicle_speed_mps, f.gear) > C.slip_tol_radps
    assert C.pm_max_ring_nm(f.accumulator_pressure_pa) > 0.0
    ctl = SupervisoryController(C)
    for tick in range(5):
        cmd, diag = ctl.step(f)
        assert Mode(diag.mode) is Mode.STANDSTILL
        assert SubState(diag.sub_state) is SubState.SYNCHRONISING, tick
        assert cmd.c0_capacity_cmd == 0.0 and cmd.c1_capacity_cmd > 0.0
        assert cmd.c2_capacity_cmd > 0.0
        assert 0.0 < cmd.pm_displacement_cmd <= 1.0, tick  # speeding the carrier up
