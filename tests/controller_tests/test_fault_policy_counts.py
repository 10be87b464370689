"""The fault-reaction policy's counts (controller/fault_policy.py), for each clutch and each
sensor fault class: retries and their back-offs, the occurrence that degrades, the one that
latches, healing to the tick, and what a lock or a key cycle clears."""

from __future__ import annotations

import pytest

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.fault_policy import CLUTCH_FAULTS, FaultPolicy
from controller.modes import Fault

C = CompiledCalibration.from_calibration(load_calibration("baseline"))


def _timeouts_to_occurrence(p: FaultPolicy, i: int) -> list[int]:
    """Back-offs returned until the retries are spent (the last, 0, is the occurrence)."""
    out = []
    for _ in range(C.clutch_retries + 1):
        out.append(p.clutch_timeout(i))
    return out


@pytest.mark.parametrize("i", [0, 1, 2])
def test_clutch_retries_back_off_doubling_then_an_occurrence(i: int) -> None:
    assert C.clutch_retries >= 1
    p = FaultPolicy(C)
    backoffs = _timeouts_to_occurrence(p, i)
    expected = [max(1, C.clutch_backoff_ticks << k) for k in range(C.clutch_retries)] + [0]
    assert backoffs == expected
    fault = CLUTCH_FAULTS[i]
    assert p.memory == int(fault) and p.occurrences[fault] == 1
    if C.clutch_latch_occurrences > 1:
        assert p.hydraulics_inhibited and not p.latched and not p.active
    # the other clutches untouched
    for j in {0, 1, 2} - {i}:
        assert p.occurrences[CLUTCH_FAULTS[j]] == 0


@pytest.mark.parametrize("i", [0, 1, 2])
def test_clutch_latches_at_the_nth_occurrence(i: int) -> None:
    p = FaultPolicy(C)
    fault = CLUTCH_FAULTS[i]
    for n in range(1, C.clutch_latch_occurrences + 1):
        _timeouts_to_occurrence(p, i)
        assert p.occurrences[fault] == n
        assert bool(p.latched & int(fault)) == (n >= C.clutch_latch_occurrences), n
    assert p.active & int(fault)


@pytest.mark.parametrize("i", [0, 1, 2])
def test_a_lock_starts_the_retries_afresh(i: int) -> None:
    p = FaultPolicy(C)
    assert p.clutch_timeout(i) > 0
    p.clutch_locked(i)
    assert _timeouts_to_occurrence(p, i)[-1] == 0
    assert p.occurrences[CLUTCH_FAULTS[i]] == 1


def test_degradation_lasts_degrade_time_to_the_tick() -> None:
    p = FaultPolicy(C)
    _timeouts_to_occurrence(p, 2)
    assert C.degrade_ticks > 1 and p.hydraulics_inhibited
    for _ in range(C.degrade_ticks - 1):
        p.step(0, 0)
        assert p.hydraulics_inhibited
    p.step(0, 0)
    assert not p.hydraulics_inhibited


def test_sensor_fault_heals_after_heal_time_to_the_tick_and_latches_on_repeat() -> None:
    bit = int(Fault.SENSOR_MISSING)
    p = FaultPolicy(C)
    p.step(bit, bit)
    assert p.active & bit and p.occurrences[Fault.SENSOR_MISSING] == 1
    p.step(bit, bit)  # still confirmed: the same occurrence
    assert p.occurrences[Fault.SENSOR_MISSING] == 1
    for _ in range(C.heal_ticks - 1):
        p.step(0, 0)
        assert p.active & bit
    p.step(0, 0)
    assert not p.active & bit and p.memory & bit
    # pending again restarts the quiet count
    n = 1
    while n < C.sensor_latch_occurrences:
        p.step(bit, bit)
        n += 1
        p.step(0, 0)
    assert p.occurrences[Fault.SENSOR_MISSING] == C.sensor_latch_occurrences
    assert p.latched & bit


def test_a_pending_symptom_holds_the_healing_back() -> None:
    bit = int(Fault.SENSOR_OUT_OF_RANGE)
    p = FaultPolicy(C)
    p.step(bit, bit)
    for _ in range(C.heal_ticks - 1):
        p.step(0, 0)
    p.step(0, bit)  # the symptom back for a tick, not confirmed again
    for _ in range(C.heal_ticks - 1):
        p.step(0, 0)
        assert p.active & bit
    p.step(0, 0)
    assert not p.active & bit


def test_reset_clears_everything() -> None:
    p = FaultPolicy(C)
    _timeouts_to_occurrence(p, 1)
    p.step(int(Fault.SENSOR_MISSING), 0)
    p.reset()
    assert (p.active, p.latched, p.memory, p.hydraulics_inhibited) == (0, 0, 0, False)
    assert _timeouts_to_occurrence(p, 1)[0] == max(1, C.clutch_backoff_ticks)


def test_a_zero_back_off_still_waits_one_tick() -> None:
    """clutch_retry_backoff_s may be 0 (the calibration allows it): each retry still holds the
    clutch released for one tick before synchronising it again."""
    cal = load_calibration("baseline")
    cal = cal.model_copy(
        update={
            "fault_reaction": cal.fault_reaction.model_copy(update={"clutch_retry_backoff_s": 0.0})
        }
    )
    c = CompiledCalibration.from_calibration(cal)
    assert c.clutch_backoff_ticks == 0
    p = FaultPolicy(c)
    assert [p.clutch_timeout(1) for _ in range(c.clutch_retries + 1)] == [1] * c.clutch_retries + [
        0
    ]
