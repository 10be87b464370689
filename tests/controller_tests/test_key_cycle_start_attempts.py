"""A key cycle gives the engine start its full count of attempts again (controller/starter.py:
"attempts reset once the engine runs and at a key cycle").

An engine that will not fire is cranked ``max_attempts`` times (crank, time out, pause), then
ENGINE_NO_FIRE latches and the starter gives up until the key cycles. After key off and on the
same engine gets exactly ``max_attempts`` attempts again, no fewer and no more, and the fault
latches on the same tick after key on as the first time.
"""

from __future__ import annotations

from controller import Mode, SubState, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.modes import Fault
from controller.scenario import IdealActuators


def _until_no_fire(
    ctl: SupervisoryController, act: IdealActuators, c: CompiledCalibration
) -> tuple[int, int]:
    """Key on with an engine that never fires: (cranking episodes, ticks) until ENGINE_NO_FIRE
    latches."""
    limit = 2 * c.max_attempts * (c.crank_timeout_ticks + c.retry_pause_ticks + 50) + 200
    episodes, cranking = 0, False
    for tick in range(1, limit):
        cmd, diag = ctl.step(act.frame({"key_on": True, "engine_running": False}))
        act.answer(cmd, diag)
        now = SubState(diag.sub_state) is SubState.CRANKING
        episodes += now and not cranking
        cranking = now
        if diag.latched_faults & Fault.ENGINE_NO_FIRE:
            return episodes, tick
    raise AssertionError("ENGINE_NO_FIRE never latched")


def test_key_cycle_restores_every_start_attempt() -> None:
    # the conventional bus cranks its engine at key on (the hybrid keeps it off at standstill)
    c = CompiledCalibration.from_calibration(load_calibration("conventional"))
    assert c.max_attempts >= 2
    ctl = SupervisoryController(c)
    act = IdealActuators(c)
    first = _until_no_fire(ctl, act, c)
    assert first[0] == c.max_attempts
    for _ in range(3):  # key off
        cmd, diag = ctl.step(act.frame({"key_on": False, "engine_running": False}))
        act.answer(cmd, diag)
    assert Mode(diag.mode) is Mode.OFF
    second = _until_no_fire(ctl, act, c)
    assert second == first
