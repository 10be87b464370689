"""The frame the fault monitor hands the control laws (controller/faults.py): every channel in
its place. A channel off its nominal range is clamped to it, a missing one replaced by its last
valid value, and nothing else in the frame changes: the other channels, the clutch flags, the
engine and key flags and the gear pass through as read. Which channels were unknown this tick
(missing, or outside the valid range) is reported in ``substituted``."""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import pytest

from controller.calibration import load_calibration
from controller.compiled import CompiledCalibration
from controller.faults import FLOAT_FIELDS, FaultMonitor
from controller.modes import Fault
from controller.signals import SensorFrame

CAL = CompiledCalibration.from_calibration(load_calibration("baseline"))
# every channel a different nominal value, so that a channel read from the wrong place shows
READ = SensorFrame(
    accel_pedal=0.31,
    brake_pedal=0.07,
    vehicle_speed_mps=6.5,
    engine_speed_radps=140.0,
    pm_speed_radps=-35.0,
    ring_speed_radps=-36.5,
    carrier_speed_radps=91.0,
    accumulator_pressure_pa=21.5e6,
    accumulator_gas_temperature_k=312.0,
    c0_pressure_pa=1.1e6,
    c1_pressure_pa=1.7e6,
    c2_pressure_pa=0.4e6,
    c0_locked=True,
    c1_locked=False,
    c2_locked=True,
    engine_running=True,
    gear=3,
    key_on=True,
)
# channel: (a value between its valid and nominal low edge, or None where they coincide;
# a value beyond its valid high edge; the nominal low and high it is clamped to)
OFF_NOMINAL = {
    "accel_pedal": (-0.01, 1.5, 0.0, 1.0),
    "brake_pedal": (-0.01, 1.5, 0.0, 1.0),
    "vehicle_speed_mps": (-0.2, 45.0, 0.0, 40.0),
    "engine_speed_radps": (-10.0, 400.0, 0.0, 320.0),
    "pm_speed_radps": (None, 500.0, -450.0, 450.0),
    "ring_speed_radps": (None, 500.0, -450.0, 450.0),
    "carrier_speed_radps": (None, 400.0, -50.0, 320.0),
    "accumulator_pressure_pa": (-0.1e6, 50e6, 0.0, 45e6),
    "accumulator_gas_temperature_k": (None, 500.0, 200.0, 450.0),
    "c0_pressure_pa": (-0.1e6, 4e6, 0.0, 3e6),
    "c1_pressure_pa": (-0.1e6, 4e6, 0.0, 3e6),
    "c2_pressure_pa": (-0.1e6, 4e6, 0.0, 3e6),
}
# the valid edges where they lie beyond the nominal ones (SensorFrame ranges widened by the noise
# band): a value there is clamped but still a reading
VALID_EDGES = {
    "accel_pedal": (-0.02, 1.02),
    "brake_pedal": (-0.02, 1.02),
    "vehicle_speed_mps": (-0.5, None),
    "engine_speed_radps": (-20.0, None),
    "accumulator_pressure_pa": (-0.2e6, None),
    "c0_pressure_pa": (-0.2e6, None),
    "c1_pressure_pa": (-0.2e6, None),
    "c2_pressure_pa": (-0.2e6, None),
}
MISSING = int(Fault.SENSOR_MISSING)
RANGE = int(Fault.SENSOR_OUT_OF_RANGE)
FLAGS = ("c0_locked", "c1_locked", "c2_locked", "engine_running", "key_on")


def test_the_table_covers_every_float_channel() -> None:
    assert set(OFF_NOMINAL) == set(FLOAT_FIELDS)


def _set(frame: SensorFrame, **kw: Any) -> SensorFrame:
    return dataclasses.replace(frame, **kw)


def _one_tick(frame: SensorFrame, before: SensorFrame = READ) -> tuple[SensorFrame, FaultMonitor]:
    mon = FaultMonitor(CAL)
    mon.step(before, 0.0)
    return mon.step(frame, 0.0), mon


def test_a_frame_all_nominal_passes_unchanged() -> None:
    out, mon = _one_tick(READ)
    assert out == READ and not mon.substituted


@pytest.mark.parametrize("name", sorted(OFF_NOMINAL))
def test_an_off_nominal_channel_is_clamped_and_nothing_else_changes(name: str) -> None:
    low, high, nlo, nhi = OFF_NOMINAL[name]
    cases = [(high, nhi, True)] + ([(low, nlo, False)] if low is not None else [])
    for value, clamped, unknown in cases:
        out, mon = _one_tick(_set(READ, **{name: value}))
        assert out == _set(READ, **{name: clamped}), (name, value)
        assert list(mon.substituted) == ([FLOAT_FIELDS.index(name)] if unknown else [])
        assert mon.pending & (RANGE | MISSING) == (RANGE if unknown else 0), (name, value)


@pytest.mark.parametrize("name", sorted(OFF_NOMINAL))
def test_a_missing_channel_reads_as_its_last_value_and_nothing_else_changes(name: str) -> None:
    out, mon = _one_tick(_set(READ, **{name: math.nan}))
    assert out == READ
    assert list(mon.substituted) == [FLOAT_FIELDS.index(name)]
    assert mon.pending == MISSING
    assert all(type(getattr(out, flag)) is bool for flag in FLAGS)


def test_the_last_value_is_the_last_nominal_one_or_the_clamped_one() -> None:
    """A clamped reading is the channel's last value too (its nominal bound), a nominal one
    replaces it, a missing one leaves it."""
    mon = FaultMonitor(CAL)
    mon.step(READ, 0.0)
    mon.step(dataclasses.replace(READ, engine_speed_radps=400.0), 0.0)
    out = mon.step(dataclasses.replace(READ, engine_speed_radps=math.nan), 0.0)
    assert out.engine_speed_radps == 320.0
    mon.step(dataclasses.replace(READ, engine_speed_radps=150.0), 0.0)
    out = mon.step(dataclasses.replace(READ, engine_speed_radps=math.nan), 0.0)
    assert out.engine_speed_radps == 150.0
    out = mon.step(dataclasses.replace(READ, engine_speed_radps=math.inf), 0.0)
    assert out.engine_speed_radps == 150.0  # infinite is missing, not clamped


@pytest.mark.parametrize("flags", list(itertools.product([False, True], repeat=len(FLAGS))))
def test_the_flags_and_the_gear_pass_through_a_sanitised_frame(flags: tuple[bool, ...]) -> None:
    read = dataclasses.replace(READ, **dict(zip(FLAGS, flags, strict=True)))
    out, _ = _one_tick(_set(read, accel_pedal=math.nan), before=read)
    assert out == read
    assert tuple(getattr(out, flag) for flag in FLAGS) == flags


def test_several_channels_off_at_once_are_each_handled_in_place() -> None:
    bad = dataclasses.replace(
        READ,
        brake_pedal=math.nan,
        engine_speed_radps=400.0,
        ring_speed_radps=math.nan,
        accumulator_pressure_pa=-0.1e6,
        c2_pressure_pa=4e6,
    )
    out, mon = _one_tick(bad)
    expected = dataclasses.replace(
        READ, engine_speed_radps=320.0, accumulator_pressure_pa=0.0, c2_pressure_pa=3e6
    )
    assert out == expected
    names = ["brake_pedal", "engine_speed_radps", "ring_speed_radps", "c2_pressure_pa"]
    assert list(mon.substituted) == sorted(FLOAT_FIELDS.index(n) for n in names)


@pytest.mark.parametrize("name", sorted(VALID_EDGES))
def test_a_value_at_its_valid_edge_is_clamped_but_still_a_reading(name: str) -> None:
    _, _, nlo, nhi = OFF_NOMINAL[name]
    for edge, nominal in zip(VALID_EDGES[name], (nlo, nhi), strict=True):
        if edge is None:
            continue
        out, mon = _one_tick(_set(READ, **{name: edge}))
        assert out == _set(READ, **{name: nominal})
        assert not mon.substituted and not mon.pending, (name, edge)


def test_channels_at_their_nominal_edges_pass_unchanged_beside_an_off_nominal_one() -> None:
    """A tick with one channel off nominal takes the channel-by-channel path: there, a value
    exactly at its nominal edge is nominal, passed on as read."""
    lows = {name: OFF_NOMINAL[name][2] for name in FLOAT_FIELDS}
    highs = {name: OFF_NOMINAL[name][3] for name in FLOAT_FIELDS}
    for edges in (lows, highs):
        for odd in ("accel_pedal", "c2_pressure_pa"):
            at_edges = _set(READ, **edges)
            off = _set(at_edges, **{odd: OFF_NOMINAL[odd][1]})
            out, mon = _one_tick(off, before=at_edges)
            assert out == _set(at_edges, **{odd: OFF_NOMINAL[odd][3]}), odd
            assert list(mon.substituted) == [FLOAT_FIELDS.index(odd)]


@pytest.mark.parametrize("edge", ["low", "high"])
def test_a_reading_at_its_nominal_edge_is_checked_for_its_rate_beside_an_off_nominal_one(
    edge: str,
) -> None:
    """The engine speed jumping to exactly 0 or 320 rad/s (its nominal edges) on a tick where
    another channel is missing: a reading, so its implausible rate is seen (a clamped or
    substituted value would not be)."""
    target = 0.0 if edge == "low" else 320.0
    before = _set(READ, engine_speed_radps=160.0)
    assert abs(target - 160.0) > CAL.max_dw_engine_radps
    _, mon = _one_tick(_set(READ, engine_speed_radps=target, brake_pedal=math.nan), before)
    assert mon.pending & int(Fault.SENSOR_IMPLAUSIBLE)
