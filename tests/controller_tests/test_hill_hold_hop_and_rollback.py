"""Hill hold (controller/hill_hold.py): the roll-back speed as documented, the hop's timeout to
the tick, and a hold released by the drive that stays released.

The module docstring promises: backwards faster than 0.05 m/s (0.18 km/h) with too little drive
is rolling back and gets the standstill hold; a bus come to rest with the accelerator pressed (a
hop) is held until the drive reaches the need or ``launch_hold_timeout_s`` has passed; once
released, the hold is not armed again until the standstill ends.
"""

from __future__ import annotations

import math

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.hill_hold import HillHold

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
BIG = 10.0 * C.launch_hold_nm  # a demand above the launch hold torque
ROLLBACK_DOC_MPS = 0.18 / 3.6  # the docstring's 0.18 km/h, written out here, not imported


def test_roll_back_speed_is_the_documented_0_05_mps() -> None:
    assert math.isclose(ROLLBACK_DOC_MPS, 0.05)
    h = HillHold(C)
    # just faster backwards than 0.05 m/s, no drive: held, whatever the mode (not standing)
    assert h.step(False, True, math.nextafter(-0.05, -1.0), BIG, 0.0) == C.hold_nm
    # at 0.05 m/s backwards and slower: not rolling back
    for v in (-0.05, -0.049, -0.01, 0.0, 0.04):
        assert h.step(False, True, v, BIG, 0.0) == 0.0, v
    # rolling back faster: held
    for v in (-0.051, -0.2, -1.0):
        assert h.step(False, True, v, BIG, 0.0) == C.hold_nm, v


def _hop_hold_ticks(h: HillHold) -> int:
    """Ticks a hop is held for: come to rest with the accelerator pressed, no drive."""
    n = 0
    while h.step(True, True, 0.0, BIG, 0.0) == C.hold_nm:
        n += 1
        assert n <= C.launch_hold_ticks + 5, "the hop's hold never times out"
    return n


def test_a_hop_is_held_for_the_launch_hold_timeout_to_the_tick() -> None:
    assert C.launch_hold_ticks > 1
    # a fresh hold (nothing released yet): the first tick at rest counts as the first held
    h = HillHold(C)
    assert _hop_hold_ticks(h) == C.launch_hold_ticks
    assert h.spent and not h.armed
    # spent: not armed again while the bus still stands with the accelerator pressed
    for _ in range(3):
        assert h.step(True, True, 0.0, BIG, 0.0) == 0.0
    # moving off ends the standstill; the next hop is held for the full timeout again
    assert h.step(False, True, 3.0, BIG, BIG) == 0.0
    assert _hop_hold_ticks(h) == C.launch_hold_ticks


def test_hold_released_by_the_drive_stays_released_when_the_drive_drops() -> None:
    need = C.launch_hold_nm
    # released by the drive while standing: spent; the drive dropping again does not re-hold
    h = HillHold(C)
    assert h.step(True, False, 0.0, 0.0, 0.0) == C.hold_nm
    assert h.step(True, True, 0.0, BIG, need) == 0.0
    assert not h.armed
    for _ in range(3):
        assert h.step(True, True, 0.0, BIG, 0.0) == 0.0
    # released by the drive, then moving forwards: a drive lost while moving holds nothing
    h = HillHold(C)
    assert h.step(True, False, 0.0, 0.0, 0.0) == C.hold_nm
    assert h.step(True, True, 0.0, BIG, need) == 0.0
    for _ in range(3):
        assert h.step(False, True, 2.0, BIG, 0.0) == 0.0
    assert not h.armed and not h.spent


def test_a_hop_is_not_released_by_the_drive_of_the_command_before_the_stop() -> None:
    """The crawl bridge drives with the P/M until the bus comes to rest; the standstill mode
    then releases C2. On the tick the hop arms the hold, the drive estimate is still that last
    bridged command's: judged on it the hold let go at once and Manhattan on +4 % rolled back
    (81 ticks). The hold now counts the estimate from the next tick."""
    need = C.launch_hold_nm
    h = HillHold(C)
    assert h.step(False, True, 0.5, BIG, need) == 0.0  # crawling, bridged
    # first tick at rest, the stale estimate meets the need: held all the same
    assert h.step(True, True, 0.0, BIG, need) == C.hold_nm
    assert h.armed
    # the stop's own command gives no drive: still held
    assert h.step(True, True, 0.0, BIG, 0.0) == C.hold_nm
    # a drive built up while held releases it, as before
    assert h.step(True, True, 0.0, BIG, need) == 0.0
    assert h.spent and not h.armed
