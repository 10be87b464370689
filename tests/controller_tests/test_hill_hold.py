"""Hill hold and roll-back protection (controller/hill_hold.py), to the tick and at each edge,
and carried by the controller into the launch."""

from __future__ import annotations

import math

from controller import Mode, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.hill_hold import ROLLBACK_MPS, HillHold
from controller.scenario import IdealActuators

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
BIG = 10.0 * C.launch_hold_nm  # a demand above the launch hold torque


def _held_standing() -> HillHold:
    h = HillHold(C)
    assert h.step(True, False, 0.0, 0.0, 0.0) == C.hold_nm
    assert h.armed and not h.spent
    return h


def test_hold_carries_into_the_launch_for_the_timeout_to_the_tick() -> None:
    assert C.launch_hold_ticks > 1
    h = _held_standing()
    for k in range(1, C.launch_hold_ticks + 1):
        assert h.step(True, True, 0.0, BIG, 0.0) == C.hold_nm, k
    assert h.step(True, True, 0.0, BIG, 0.0) == 0.0  # the timeout passed
    assert h.spent and not h.armed
    # spent while standing: not armed again with the accelerator still pressed
    assert h.step(True, True, 0.0, BIG, 0.0) == 0.0


def test_hold_released_once_the_drive_torque_reaches_the_need() -> None:
    need = C.launch_hold_nm
    h = _held_standing()
    assert h.step(True, True, 0.0, BIG, math.nextafter(need, 0.0)) == C.hold_nm
    assert h.step(True, True, 0.0, BIG, need) == 0.0
    # the need is the lesser of the launch hold torque and the driver's demand
    small = 0.25 * need
    h = _held_standing()
    assert h.step(True, True, 0.0, small, math.nextafter(small, 0.0)) == C.hold_nm
    assert h.step(True, True, 0.0, small, small) == 0.0


def test_moving_off_ends_spent_and_a_hop_is_held() -> None:
    h = _held_standing()
    assert h.step(True, True, 0.0, BIG, BIG) == 0.0  # released, spent
    assert h.step(False, True, 2.0, BIG, BIG) == 0.0  # moving: no longer spent
    assert not h.spent
    # come to rest with the accelerator pressed (a hop): armed and held again
    assert h.step(True, True, 0.0, BIG, 0.0) == C.hold_nm
    assert h.armed


def test_not_standing_and_not_armed_no_hold() -> None:
    h = HillHold(C)
    assert h.step(False, True, 5.0, BIG, 0.0) == 0.0
    assert h.step(False, False, 5.0, 0.0, 0.0) == 0.0


def test_roll_back_protection_at_its_edge() -> None:
    h = HillHold(C)
    back = math.nextafter(-ROLLBACK_MPS, -1.0)
    assert h.step(False, True, back, BIG, 0.0) == C.hold_nm
    assert h.step(False, True, -ROLLBACK_MPS, BIG, 0.0) == 0.0
    # enough drive to stop it: no hold
    assert h.step(False, True, back, BIG, C.launch_hold_nm) == 0.0
    assert h.step(False, True, back, BIG, math.nextafter(C.launch_hold_nm, 0.0)) == C.hold_nm
    assert not h.armed  # roll-back does not arm the launch hold


def test_reset() -> None:
    h = _held_standing()
    h.ticks = 5
    h.spent = True
    h.reset()
    assert (h.armed, h.spent, h.ticks) == (False, False, 0)


def test_controller_holds_the_bus_into_the_launch_mode() -> None:
    """The accelerator pressed at standstill: the first ticks of the mode the launch enters
    keep the hold torque on the friction brake (the drive is not there yet)."""
    ctl = SupervisoryController(C)
    act = IdealActuators(C)
    held: dict[str, object] = {"key_on": True, "accumulator_pressure_pa": 250e5}
    for _ in range(100):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
    assert diag.mode == Mode.STANDSTILL
    held["accel_pedal"] = 0.5
    first = None
    for _ in range(50):
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
        if diag.mode != Mode.STANDSTILL:
            first = cmd
            break
    assert first is not None, "no launch"
    assert first.friction_brake_torque_nm >= C.hold_nm
