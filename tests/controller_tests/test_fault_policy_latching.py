"""The fault-reaction policy's latching and healing, fault by fault (controller/fault_policy.py,
docs/faults.md): a latched fault stays active until the key cycles and is not counted again;
each healable fault heals on its own quiet time; a fault latched at once by the starter
(ENGINE_NO_FIRE) is one occurrence in the memory."""

from __future__ import annotations

import pytest

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.fault_policy import FaultPolicy
from controller.modes import Fault

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
HEALABLE = [Fault.SENSOR_MISSING, Fault.SENSOR_OUT_OF_RANGE, Fault.SENSOR_FROZEN]
AT_ONCE = [Fault.SENSOR_IMPLAUSIBLE, Fault.ACCUMULATOR_OVERPRESSURE, Fault.PM_OVERSPEED]


def _quiet(p: FaultPolicy, ticks: int) -> None:
    for _ in range(ticks):
        p.step(0, 0)


def test_the_starter_latch_is_one_occurrence_that_never_heals() -> None:
    p = FaultPolicy(C)
    bit = int(Fault.ENGINE_NO_FIRE)
    p.latch(Fault.ENGINE_NO_FIRE)
    assert (p.active, p.latched, p.memory) == (bit, bit, bit)
    assert p.occurrences[Fault.ENGINE_NO_FIRE] == 1
    p.latch(Fault.ENGINE_NO_FIRE)  # latched already: the same occurrence
    assert p.occurrences[Fault.ENGINE_NO_FIRE] == 1
    _quiet(p, 3 * C.heal_ticks)
    assert (p.active, p.latched) == (bit, bit)
    assert not p.hydraulics_inhibited  # a latch is a fault reaction, not a degradation
    p.reset()
    assert (p.active, p.latched, p.memory) == (0, 0, 0)
    assert p.occurrences[Fault.ENGINE_NO_FIRE] == 0


@pytest.mark.parametrize("fault", HEALABLE)
def test_each_healable_fault_heals_to_the_tick(fault: Fault) -> None:
    bit = int(fault)
    p = FaultPolicy(C)
    p.step(bit, bit)
    assert p.active == bit and p.occurrences[fault] == 1 and not p.latched
    _quiet(p, C.heal_ticks - 1)
    assert p.active == bit
    p.step(0, 0)
    assert p.active == 0 and p.memory == bit


@pytest.mark.parametrize("fault", AT_ONCE)
def test_a_fault_latched_at_once_confirmed_again_is_not_counted_again(fault: Fault) -> None:
    bit = int(fault)
    p = FaultPolicy(C)
    for _ in range(C.sensor_latch_occurrences + 2):
        p.step(bit, bit)
        _quiet(p, 5)
    assert p.occurrences[fault] == 1
    assert p.latched == bit and p.active == bit


@pytest.mark.parametrize("fault", HEALABLE)
def test_a_latched_healable_fault_is_not_counted_again_and_never_heals(fault: Fault) -> None:
    bit = int(fault)
    p = FaultPolicy(C)
    n = C.sensor_latch_occurrences
    for k in range(1, n + 3):
        p.step(bit, bit)
        assert p.occurrences[fault] == min(k, n)
        assert bool(p.latched & bit) == (k >= n)
        _quiet(p, C.heal_ticks)
        assert bool(p.active & bit) == (k >= n), k  # healed each time until it latched
    assert p.latched == bit


def test_a_fault_confirmed_again_before_it_healed_is_a_new_occurrence() -> None:
    """Confirmed, absent for less than the heal time, confirmed again: the second
    confirmation counts (an occurrence is a confirmation, healed or not), and the heal time
    runs from the second one."""
    bit = int(Fault.SENSOR_OUT_OF_RANGE)
    p = FaultPolicy(C)
    p.step(bit, bit)
    _quiet(p, C.heal_ticks // 2)
    p.step(bit, bit)
    assert p.occurrences[Fault.SENSOR_OUT_OF_RANGE] == 2
    _quiet(p, C.heal_ticks - 1)
    assert p.active == bit
    p.step(0, 0)
    assert p.active == 0


def test_healable_faults_heal_each_on_its_own_quiet_time() -> None:
    """Two healable faults active at once: the one whose symptom persists (pending) holds only
    itself back, the other heals on time; nor does a latched fault hold back another's healing."""
    miss, frozen = int(Fault.SENSOR_MISSING), int(Fault.SENSOR_FROZEN)
    p = FaultPolicy(C)
    p.step(miss | frozen, miss | frozen)
    for _ in range(C.heal_ticks - 1):
        p.step(0, miss)
    assert p.active == miss | frozen
    p.step(0, miss)
    assert p.active == miss  # frozen healed, missing still present
    _quiet(p, C.heal_ticks - 1)
    assert p.active == miss
    p.step(0, 0)
    assert p.active == 0
    # a latched implausible signal beside a healable fault
    imp, rng = int(Fault.SENSOR_IMPLAUSIBLE), int(Fault.SENSOR_OUT_OF_RANGE)
    p = FaultPolicy(C)
    p.step(imp | rng, imp | rng)
    _quiet(p, C.heal_ticks)
    assert p.active == imp and p.latched == imp


def test_only_a_new_confirmation_is_an_occurrence() -> None:
    """A fault confirmed on consecutive ticks is one occurrence, whatever other bit comes and
    goes meanwhile."""
    miss, rng = int(Fault.SENSOR_MISSING), int(Fault.SENSOR_OUT_OF_RANGE)
    p = FaultPolicy(C)
    for k in range(20):
        extra = rng if k % 4 == 1 else 0
        p.step(miss | extra, miss | extra)
    assert p.occurrences[Fault.SENSOR_MISSING] == 1
    # confirmed five times; counted until its latch_occurrences-th latched it
    assert C.sensor_latch_occurrences < 5
    assert p.occurrences[Fault.SENSOR_OUT_OF_RANGE] == C.sensor_latch_occurrences
    assert p.latched == rng
