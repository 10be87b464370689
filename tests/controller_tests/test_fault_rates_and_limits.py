"""The fault monitor's rate and limit checks, and its debouncers (controller/faults.py,
docs/faults.md).

- SENSOR_IMPLAUSIBLE: vehicle speed, engine speed or accumulator pressure changing by more
  than ``max_vehicle_accel_mps2``, ``max_engine_accel_radps2``, ``max_pressure_rate_bar_per_s``
  times the period since the last tick, in either direction, for ``implausible_debounce_s``.
- ACCUMULATOR_OVERPRESSURE: pressure above ``overpressure_bar`` for ``overpressure_debounce_s``.
- PM_OVERSPEED: abs(P/M speed) above ``pm_overspeed_rpm`` for ``pm_overspeed_debounce_s``.

Each held at its threshold (a change exactly at the limit is plausible, one floating-point step
more is not: the limits are set to binary fractions so the differences are exact), to the tick of
its debounce, in both directions, and against repeated glitches one tick shorter than the
debounce, which must never confirm.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from controller.calibration import load_calibration
from controller.compiled import CompiledCalibration
from controller.faults import FaultMonitor
from controller.modes import Fault
from controller.signals import SensorFrame

BASE = CompiledCalibration.from_calibration(load_calibration("baseline"))
# limits per tick as binary fractions near the shipped ones (0.15 m/s, 50 rad/s, 20 bar)
EXACT = dataclasses.replace(BASE, max_dv_mps=0.125, max_dw_engine_radps=32.0, max_dp_pa=2.0**21)
IMPLAUSIBLE = int(Fault.SENSOR_IMPLAUSIBLE)
OVERPRESSURE = int(Fault.ACCUMULATOR_OVERPRESSURE)
OVERSPEED = int(Fault.PM_OVERSPEED)
FRAME = SensorFrame(
    accel_pedal=0.2,
    brake_pedal=0.0,
    vehicle_speed_mps=8.0,
    engine_speed_radps=160.0,
    pm_speed_radps=100.0,
    ring_speed_radps=100.0,
    carrier_speed_radps=90.0,
    accumulator_pressure_pa=15e6,
    accumulator_gas_temperature_k=300.0,
    c0_pressure_pa=0.0,
    c1_pressure_pa=0.0,
    c2_pressure_pa=0.0,
    c0_locked=False,
    c1_locked=False,
    c2_locked=False,
    engine_running=True,
    gear=2,
    key_on=True,
)
# channel, the EXACT limit per tick
RATES = [
    ("vehicle_speed_mps", EXACT.max_dv_mps),
    ("engine_speed_radps", EXACT.max_dw_engine_radps),
    ("accumulator_pressure_pa", EXACT.max_dp_pa),
]


def _with(**kw: Any) -> SensorFrame:
    return dataclasses.replace(FRAME, **kw)


def _run(
    frames: list[SensorFrame], cal: CompiledCalibration = EXACT
) -> tuple[list[int], list[int]]:
    mon = FaultMonitor(cal)
    pending, confirmed = [], []
    for fr in frames:
        mon.step(fr, 0.0)
        pending.append(mon.pending)
        confirmed.append(mon.confirmed)
    return pending, confirmed


def _first(masks: list[int], bit: int) -> int | None:
    return next((k for k, m in enumerate(masks) if m & bit), None)


# --- rates --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "limit"), RATES, ids=[r[0] for r in RATES])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["rising", "falling"])
def test_a_change_at_the_rate_limit_is_plausible_and_one_step_more_is_not(
    name: str, limit: float, sign: float
) -> None:
    x0 = getattr(FRAME, name)
    at = x0 + sign * limit
    assert abs(at - x0) == limit
    pending, _ = _run([FRAME, _with(**{name: at})])
    assert not pending[1] & IMPLAUSIBLE
    beyond = math.nextafter(at, sign * math.inf)
    assert abs(beyond - x0) > limit  # exact: x0 and beyond within a factor 2
    pending, confirmed = _run([FRAME, _with(**{name: beyond})])
    assert pending[1] & IMPLAUSIBLE and not confirmed[1]


@pytest.mark.parametrize(("name", "limit"), RATES, ids=[r[0] for r in RATES])
def test_an_implausible_rate_is_confirmed_after_its_debounce_to_the_tick(
    name: str, limit: float
) -> None:
    """A signal jumping up and down by 1.1 times the limit every tick: pending from its first
    jump, confirmed on its implausible_debounce_s-th."""
    n = EXACT.implausible_ticks
    x0 = getattr(FRAME, name)
    frames = [_with(**{name: x0 + (1.1 * limit if k % 2 else 0.0)}) for k in range(n + 3)]
    pending, confirmed = _run(frames)
    assert all(p & IMPLAUSIBLE for p in pending[1:])
    assert _first(confirmed, IMPLAUSIBLE) == n


@pytest.mark.parametrize(("name", "limit"), RATES, ids=[r[0] for r in RATES])
def test_repeated_rate_glitches_shorter_than_the_debounce_never_confirm(
    name: str, limit: float
) -> None:
    """Bursts of implausible steps, each one tick short of the debounce, separated by one
    plausible tick: the count restarts at each, nothing is confirmed."""
    n = EXACT.implausible_ticks
    assert n >= 2
    x = getattr(FRAME, name)
    frames = [FRAME]
    for _ in range(8):
        for _ in range(n - 1):
            x += 1.1 * limit
            frames.append(_with(**{name: x}))
        frames.append(_with(**{name: x}))  # a plausible tick: no change
        # and a burst back down, so that the channel stays in its range
        for _ in range(n - 1):
            x -= 1.1 * limit
            frames.append(_with(**{name: x}))
        frames.append(_with(**{name: x}))
    pending, confirmed = _run(frames)
    assert any(p & IMPLAUSIBLE for p in pending)
    assert not any(c & IMPLAUSIBLE for c in confirmed)


def test_each_rate_channel_alone_is_checked() -> None:
    """Only the one channel jumps, the others hold: each is implausible on its own (the first
    frame of a monitor has no previous one: never a rate)."""
    for name, limit in RATES:
        x0 = getattr(FRAME, name)
        pending, _ = _run([_with(**{name: x0 + 2 * limit}), FRAME])
        assert not pending[0] & IMPLAUSIBLE
        assert pending[1] & IMPLAUSIBLE, name


def test_the_shipped_rate_limits_are_the_calibrated_accelerations_times_the_period() -> None:
    cal = load_calibration("baseline").faults
    dt = BASE.dt_s
    for name, accel, unit in (
        ("vehicle_speed_mps", cal.max_vehicle_accel_mps2, 1.0),
        ("engine_speed_radps", cal.max_engine_accel_radps2, 1.0),
        ("accumulator_pressure_pa", cal.max_pressure_rate_bar_per_s, 1e5),
    ):
        x0 = getattr(FRAME, name)
        step = accel * unit * dt
        pending, _ = _run([FRAME, _with(**{name: x0 + 0.99 * step})], cal=BASE)
        assert not pending[1] & IMPLAUSIBLE, name
        pending, _ = _run([FRAME, _with(**{name: x0 - 1.01 * step})], cal=BASE)
        assert pending[1] & IMPLAUSIBLE, name


# --- limits ------------------------------------------------------------------------------------


def _limit_cases() -> list[tuple[str, str, float, int, int]]:
    """(name, channel, limit, debounce ticks, fault bit); the P/M both ways."""
    p, w = "accumulator_pressure_pa", "pm_speed_radps"
    p_max, p_n = BASE.overpressure_pa, BASE.overpressure_ticks
    w_max, w_n = BASE.pm_overspeed_radps, BASE.pm_overspeed_ticks
    return [
        ("overpressure", p, p_max, p_n, OVERPRESSURE),
        ("overspeed_forward", w, w_max, w_n, OVERSPEED),
        ("overspeed_reverse", w, -w_max, w_n, OVERSPEED),
    ]


LIMITS = _limit_cases()


def _approach(channel: str, value: float) -> list[SensorFrame]:
    """Frames that ramp the channel from FRAME's value to ``value`` at a plausible rate."""
    x0 = getattr(FRAME, channel)
    k = max(
        1, math.ceil(abs(value - x0) / (0.5 * EXACT.max_dp_pa if "pressure" in channel else 20.0))
    )
    return [_with(**{channel: x0 + (value - x0) * i / k}) for i in range(k)] + [
        _with(**{channel: value})
    ]


@pytest.mark.parametrize(
    ("case", "channel", "limit", "ticks", "bit"), LIMITS, ids=[c[0] for c in LIMITS]
)
def test_a_limit_is_exceeded_only_beyond_it_and_confirmed_after_its_debounce(
    case: str, channel: str, limit: float, ticks: int, bit: int
) -> None:
    up = _approach(channel, limit)
    held_at = up + [_with(**{channel: limit})] * (3 * ticks)
    pending, confirmed = _run(held_at)
    assert not any(p & bit for p in pending), f"{case}: at the limit itself"
    beyond = math.nextafter(limit, math.copysign(math.inf, limit))
    over = up + [_with(**{channel: beyond})] * (ticks + 3)
    pending, confirmed = _run(over)
    start = len(up)
    assert all(p & bit for p in pending[start:])
    assert _first(confirmed, bit) == start + ticks - 1, case
    assert all(c & bit for c in confirmed[start + ticks - 1 :])


@pytest.mark.parametrize(
    ("case", "channel", "limit", "ticks", "bit"), LIMITS, ids=[c[0] for c in LIMITS]
)
def test_repeated_limit_glitches_shorter_than_the_debounce_never_confirm(
    case: str, channel: str, limit: float, ticks: int, bit: int
) -> None:
    assert ticks >= 2
    up = _approach(channel, limit)
    beyond = math.nextafter(limit, math.copysign(math.inf, limit))
    frames = list(up)
    for _ in range(8):
        frames += [_with(**{channel: beyond})] * (ticks - 1) + [_with(**{channel: limit})]
    pending, confirmed = _run(frames)
    assert any(p & bit for p in pending)
    assert not any(c & bit for c in confirmed), case
    frames += [_with(**{channel: beyond})] * ticks
    _, confirmed = _run(frames)
    assert confirmed[-1] & bit and not confirmed[-2] & bit


def test_the_limits_do_not_trip_on_each_other() -> None:
    """Over-pressure alone is not over-speed, and the other way round."""
    p_frames = _approach("accumulator_pressure_pa", BASE.overpressure_pa + 1e5)
    p_frames += [p_frames[-1]] * (2 * BASE.overpressure_ticks)
    _, confirmed = _run(p_frames)
    assert confirmed[-1] & OVERPRESSURE and not confirmed[-1] & OVERSPEED
    w_frames = _approach("pm_speed_radps", BASE.pm_overspeed_radps + 1.0)
    w_frames += [w_frames[-1]] * (2 * BASE.pm_overspeed_ticks)
    _, confirmed = _run(w_frames)
    assert confirmed[-1] & OVERSPEED and not confirmed[-1] & OVERPRESSURE
