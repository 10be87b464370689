"""The sequencer's release phase to the tick (controller/sequencer.py): a released clutch
whose pressure stays up holds every engagement back for release_timeout_s exactly, counted
afresh for each release; one whose pressure is down does not."""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.faults import FaultMonitor
from controller.modes import Clutch
from controller.sequencer import ClutchSequencer

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
OFF, ON = Clutch.OFF, Clutch.ON


def _tick(seq: ClutchSequencer, targets: tuple[Clutch, Clutch, Clutch], **frame: object) -> None:
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    seq.step(C, f, d, targets, FaultMonitor(C), FaultPolicy(C))
    seq.prev = seq.cmd  # as the output guards leave it


def _releasing_ticks(seq: ClutchSequencer, pressure_pa: float) -> int:
    """C2 released (it was applied), its pressure held; C1 asked for, in sync: ticks in the
    RELEASING phase before C1 is applied."""
    for n in range(10 * C.release_timeout_ticks):
        _tick(
            seq,
            (OFF, ON, OFF),
            c2_pressure_pa=pressure_pa,
            c2_locked=False,
            c1_locked=False,
            engine_speed_radps=50.0,
            carrier_speed_radps=50.0,
        )
        if seq.cmd[1] > 0.0:
            return n
        assert seq.phase is SubState.RELEASING
    raise AssertionError("C1 never applied")


def _with_c2_applied() -> ClutchSequencer:
    seq = ClutchSequencer()
    # a tick with nothing to release first (C2 applied and wanted)
    _tick(seq, (OFF, OFF, ON), c2_locked=True, c2_pressure_pa=2.0e6)
    assert seq.cmd[2] == 1.0 and seq.phase is SubState.ACTIVE
    return seq


def test_stuck_pressure_holds_engagements_for_the_release_timeout_to_the_tick() -> None:
    assert C.release_timeout_ticks > 2
    seq = _with_c2_applied()
    assert _releasing_ticks(seq, 2.0e6) == C.release_timeout_ticks - 1


def test_released_pressure_down_goes_on_at_once() -> None:
    seq = _with_c2_applied()
    # the tick C2 is released it still counts as applied (prev > 0): one tick
    assert _releasing_ticks(seq, C.release_pa) == 1


def test_each_release_counted_afresh() -> None:
    seq = _with_c2_applied()
    assert _releasing_ticks(seq, 2.0e6) == C.release_timeout_ticks - 1
    seq.prev = [0.0, 0.0, 1.0]  # C2 applied again, C1 released meanwhile
    _tick(seq, (OFF, OFF, ON), c2_locked=True, c2_pressure_pa=2.0e6, c1_pressure_pa=0.0)
    assert _releasing_ticks(seq, 2.0e6) == C.release_timeout_ticks - 1
