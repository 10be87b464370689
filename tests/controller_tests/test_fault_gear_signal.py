"""The gear signal's checks in the fault monitor (controller/faults.py, docs/faults.md).

The gear is an integer in 0..n_gears (SensorFrame). A whole float is taken as that gear; a value
that is not an integer at all (a fraction, NaN, None, a bool, a string: a CAN timeout or a
garbled frame) is SENSOR_MISSING after ``missing_debounce_s``; a gear outside 0..n_gears is
SENSOR_OUT_OF_RANGE after ``range_debounce_s``. Either way the control laws see the last good
gear meanwhile.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from test_fault_ranges import NOMINAL  # the frame at rest, every channel nominal

from controller.calibration import load_calibration
from controller.compiled import CompiledCalibration
from controller.faults import FaultMonitor
from controller.modes import Fault
from controller.signals import SensorFrame

CAL = CompiledCalibration.from_calibration(load_calibration("baseline"))
MISSING = int(Fault.SENSOR_MISSING)
RANGE = int(Fault.SENSOR_OUT_OF_RANGE)
GOOD_GEAR = 3


def _gear(value: Any) -> SensorFrame:
    kw: dict[str, Any] = {"gear": value}
    return dataclasses.replace(NOMINAL, **kw)


def _after_good_gear(value: Any, ticks: int) -> tuple[list[int], list[SensorFrame]]:
    """One frame in GOOD_GEAR, then ``ticks`` frames with the gear ``value``: the confirmed
    bits and the frame passed on at each of those ticks."""
    mon = FaultMonitor(CAL)
    mon.step(_gear(GOOD_GEAR), 0.0)
    assert not mon.confirmed and not mon.pending
    confirmed: list[int] = []
    out: list[SensorFrame] = []
    for _ in range(ticks):
        out.append(mon.step(_gear(value), 0.0))
        confirmed.append(mon.confirmed)
    return confirmed, out


NOT_AN_INTEGER = [2.5, math.nan, math.inf, None, True, False, "3"]


@pytest.mark.parametrize("value", NOT_AN_INTEGER, ids=repr)
def test_a_gear_that_is_not_an_integer_is_missing_after_its_debounce(value: Any) -> None:
    n = CAL.missing_ticks
    confirmed, out = _after_good_gear(value, n + 3)
    assert all(not c for c in confirmed[: n - 1]), "confirmed before missing_debounce_s"
    assert all(c == MISSING for c in confirmed[n - 1 :]), confirmed
    for frame in out:
        assert type(frame.gear) is int and frame.gear == GOOD_GEAR


@pytest.mark.parametrize("value", NOT_AN_INTEGER, ids=repr)
def test_a_gear_missing_is_pending_from_its_first_tick(value: Any) -> None:
    mon = FaultMonitor(CAL)
    mon.step(_gear(GOOD_GEAR), 0.0)
    mon.step(_gear(value), 0.0)
    assert mon.pending == MISSING


@pytest.mark.parametrize("value", [0.0, 1.0, float(CAL.n_gears)])
def test_a_whole_float_gear_is_that_gear(value: float) -> None:
    mon = FaultMonitor(CAL)
    for _ in range(5 * CAL.missing_ticks):
        mon.step(_gear(value), 0.0)
        assert not mon.pending and not mon.confirmed
    # it is now the last good gear: a missing gear reads as it
    out = mon.step(_gear(None), 0.0)
    assert out.gear == int(value) and type(out.gear) is int


@pytest.mark.parametrize("value", [-1, -1.0, CAL.n_gears + 1, float(CAL.n_gears + 1), 99])
def test_a_whole_gear_outside_neutral_to_top_is_out_of_range_not_missing(value: Any) -> None:
    n = CAL.range_ticks
    confirmed, out = _after_good_gear(value, n + 3)
    assert all(not c for c in confirmed[: n - 1])
    assert all(c == RANGE for c in confirmed[n - 1 :]), confirmed
    assert all(frame.gear == GOOD_GEAR for frame in out)


@pytest.mark.parametrize("value", [0, CAL.n_gears])
def test_neutral_and_top_gear_are_valid(value: int) -> None:
    confirmed, out = _after_good_gear(value, 5 * CAL.range_ticks)
    assert not any(confirmed)
    assert all(frame.gear == value for frame in out)


def test_a_gear_glitch_shorter_than_the_debounce_never_confirms() -> None:
    """Repeated garbled gear frames, each one tick short of missing_debounce_s, separated by
    one good frame: the debounce restarts each time and nothing is confirmed."""
    assert CAL.missing_ticks >= 2
    mon = FaultMonitor(CAL)
    for _ in range(10):
        for _ in range(CAL.missing_ticks - 1):
            mon.step(_gear(2.5), 0.0)
            assert not mon.confirmed
        mon.step(_gear(GOOD_GEAR), 0.0)
        assert not mon.confirmed and not mon.pending
    for _ in range(CAL.missing_ticks):
        mon.step(_gear(2.5), 0.0)
    assert mon.confirmed == MISSING


def test_a_whole_float_gear_reaches_the_control_laws_as_an_integer() -> None:
    mon = FaultMonitor(CAL)
    out = mon.step(_gear(2.0), 0.0)
    assert type(out.gear) is int and out.gear == 2
