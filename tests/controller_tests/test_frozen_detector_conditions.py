"""The frozen-signal detector's conditions one by one (controller/faults.py, docs/faults.md).

A frozen vehicle speed is a speed within ``frozen_speed_tolerance_kmh`` of its value at the
window's start for ``frozen_time_s`` while the carrier (C0 locked, a gear engaged, the same
gear) shows the bus's speed moving by more than ``frozen_speed_evidence_kmh``, above
``frozen_min_speed_kmh``. A frozen pressure is a pressure within
``frozen_pressure_tolerance_bar`` for ``frozen_time_s`` while the P/M displaces (abs x >=
``frozen_min_displacement``) with C2 locked and its shaft turning (abs speed > 10 rad/s). A
missing or clamped sample is no sample: the window restarts. Once confirmed, a channel stays
frozen until its value departs from the frozen one by more than the tolerance.

Each test breaks one condition of the conjunction alone, each threshold is held on both sides
(to the tick, or to the floating-point step where the tolerance is a binary fraction).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest

from controller.calibration import load_calibration, set_by_path
from controller.compiled import CompiledCalibration
from controller.faults import FaultMonitor
from controller.modes import Fault
from controller.signals import SensorFrame

BASE = CompiledCalibration.from_calibration(load_calibration("baseline"))
FROZEN = int(Fault.SENSOR_FROZEN)
N = BASE.frozen_ticks
GEAR = 4
V_STUCK = 10.0  # m/s, the speed signal stuck here (above frozen_min_speed_kmh)
ACCEL = 1.0  # m/s^2, what the carrier shows meanwhile
P0 = 20e6  # Pa


def _carrier(speed_mps: float, gear: int = GEAR, cal: CompiledCalibration = BASE) -> float:
    return speed_mps / cal.wheel_radius_m * cal.overall_ratio(gear)


def _frame(**kw: Any) -> SensorFrame:
    base: dict[str, Any] = {
        "accel_pedal": 0.3, "brake_pedal": 0.0, "vehicle_speed_mps": V_STUCK,
        "engine_speed_radps": 120.0, "pm_speed_radps": 0.0, "ring_speed_radps": 0.0,
        "carrier_speed_radps": _carrier(V_STUCK), "accumulator_pressure_pa": P0,
        "accumulator_gas_temperature_k": 300.0,
        "c0_pressure_pa": 2e6, "c1_pressure_pa": 2e6, "c2_pressure_pa": 0.0,
        "c0_locked": True, "c1_locked": True, "c2_locked": False, "engine_running": True,
        "gear": GEAR, "key_on": True,
    }  # fmt: skip
    base.update(kw)
    return SensorFrame(**base)


def _stuck_speed(k: int, accel: float = ACCEL, **kw: Any) -> SensorFrame:
    """Tick k: the speed signal stuck at V_STUCK, the carrier showing the bus at
    V_STUCK + accel * t."""
    true_v = V_STUCK + accel * k * BASE.dt_s
    gear = kw.get("gear", GEAR)
    base: dict[str, Any] = {"carrier_speed_radps": _carrier(true_v, gear if gear else GEAR)}
    base.update(kw)
    return _frame(**base)


def _displacing(k: int, **kw: Any) -> SensorFrame:
    """Tick k: the P/M turning at 100 rad/s with C2 locked, the pressure dithering within a
    third of its tolerance (P0 on odd ticks: the window, opened on tick 1, starts at P0)."""
    base: dict[str, Any] = {
        "c2_locked": True,
        "pm_speed_radps": 100.0,
        "ring_speed_radps": 100.0,
        "accumulator_pressure_pa": P0 + (0.0 if k % 2 else BASE.frozen_tol_pa / 3),
    }
    base.update(kw)
    return _frame(**base)


def _run(
    frames: list[SensorFrame],
    x_cmd: float | Callable[[int], float] = 0.0,
    cal: CompiledCalibration = BASE,
) -> list[bool]:
    """Whether SENSOR_FROZEN is confirmed at each tick (and pending with it)."""
    mon = FaultMonitor(cal)
    out = []
    for k, fr in enumerate(frames):
        mon.step(fr, x_cmd(k) if callable(x_cmd) else x_cmd)
        assert bool(mon.confirmed & FROZEN) == bool(mon.pending & FROZEN)
        out.append(bool(mon.confirmed & FROZEN))
    return out


def _first(confirmed: list[bool]) -> int | None:
    return next((k for k, c in enumerate(confirmed) if c), None)


def test_a_bus_at_rest_from_key_on_is_not_frozen() -> None:
    """Speed, carrier and pressure at zero from the first frame on, C0 and C2 locked: the
    preconditions never hold (no speed, no P/M motion), nothing was ever confirmed, so nothing
    is held frozen."""
    rest = _frame(
        vehicle_speed_mps=0.0,
        carrier_speed_radps=0.0,
        engine_speed_radps=0.0,
        accumulator_pressure_pa=0.0,
        c2_locked=True,
    )
    assert not any(_run([rest] * (3 * N), x_cmd=0.5))


# --- the vehicle speed ------------------------------------------------------------------------


def test_a_stuck_speed_is_confirmed_on_the_windows_nth_sample() -> None:
    # the first frame has no predecessor: the window opens on the second
    confirmed = _run([_stuck_speed(k) for k in range(N + 10)])
    assert _first(confirmed) == N and all(confirmed[N:])


@pytest.mark.parametrize(
    "broken",
    [
        {"c0_locked": False},
        {"gear": 0},  # neutral: no ratio, no witness
    ],
    ids=["c0_open", "neutral"],
)
def test_no_speed_window_without_the_carrier_as_witness(broken: dict[str, Any]) -> None:
    assert not any(_run([_stuck_speed(k, **broken) for k in range(3 * N)]))


@pytest.mark.parametrize("gear", [4, 5])
def test_the_speed_is_checked_in_an_overall_ratio_at_or_below_one(gear: int) -> None:
    """A final drive of 1 (the calibration allows 1..12; gear ratios go down to 0.3): 4th is
    direct (overall ratio 1.0), 5th an overdrive (0.83). The carrier is a witness there too."""
    cal = set_by_path(load_calibration("baseline"), "vehicle.final_drive_ratio", 1.0)
    c = CompiledCalibration.from_calibration(cal)
    assert c.overall_ratio(4) == 1.0 and 0.0 < c.overall_ratio(5) < 1.0
    frames = [
        _stuck_speed(0, gear=gear, carrier_speed_radps=_carrier(V_STUCK + k * 0.01, gear, c))
        for k in range(N + 5)
    ]
    assert _first(_run(frames, cal=c)) == N


def test_the_speed_is_checked_only_above_frozen_min_speed() -> None:
    vmin = BASE.frozen_min_mps
    at_min = [_stuck_speed(k, vehicle_speed_mps=vmin) for k in range(3 * N)]
    assert not any(_run(at_min))
    above = math.nextafter(vmin, math.inf)
    just_above = [_stuck_speed(k, vehicle_speed_mps=above) for k in range(N + 5)]
    assert _first(_run(just_above)) == N


@pytest.mark.parametrize("accel", [ACCEL, -ACCEL], ids=["accelerating", "braking"])
def test_the_witness_counts_in_both_directions(accel: float) -> None:
    assert _first(_run([_stuck_speed(k, accel) for k in range(N + 5)])) == N


def _witness(k: int) -> float:
    """The speed the carrier implies on tick k of a witness that rises for N // 2 ticks and
    then stays (the formula of docs/faults.md: carrier speed x wheel radius / overall ratio)."""
    wc = _carrier(V_STUCK + ACCEL * min(k, N // 2) * BASE.dt_s)
    return wc * BASE.wheel_radius_m / BASE.overall_ratio(GEAR)


def test_the_carrier_must_move_by_more_than_the_evidence() -> None:
    """The witness's range over the window exactly equal to frozen_speed_evidence_kmh is no
    evidence; one floating-point step more is."""
    frames = [
        _stuck_speed(0, carrier_speed_radps=_carrier(V_STUCK + ACCEL * min(k, N // 2) * BASE.dt_s))
        for k in range(3 * N)
    ]
    # the window opens on frame 1: its witness range is from frame 1's to the top
    span = _witness(N // 2) - _witness(1)
    assert span > 0.0
    equal = dataclasses.replace(BASE, frozen_evidence_mps=span)
    assert not any(_run(frames, cal=equal))
    below = dataclasses.replace(BASE, frozen_evidence_mps=math.nextafter(span, 0.0))
    assert _first(_run(frames, cal=below)) == N


def test_the_speed_tolerance_is_inclusive_to_the_floating_point_step() -> None:
    """A speed exactly frozen_speed_tolerance from the window's start is still within it
    (frozen); one step beyond it restarts the window, so a signal that keeps doing that is
    alive. The tolerance is set to a binary fraction so that the difference is exact."""
    tol = 2.0**-5  # 0.1125 km/h, near the shipped 0.1 km/h
    cal = dataclasses.replace(BASE, frozen_tol_mps=tol)
    inside = [
        _stuck_speed(k, vehicle_speed_mps=V_STUCK + (tol if k % 2 else 0.0)) for k in range(N + 5)
    ]
    assert (V_STUCK + tol) - V_STUCK == tol
    assert _first(_run(inside, cal=cal)) == N
    beyond = math.nextafter(V_STUCK + tol, math.inf)
    outside = [
        _stuck_speed(k, vehicle_speed_mps=beyond if k % 2 else V_STUCK) for k in range(3 * N)
    ]
    assert not any(_run(outside, cal=cal))


def test_a_precondition_lost_for_one_tick_restarts_the_speed_window() -> None:
    """C0 slipping for one tick at tick m: no window that tick; a new one from tick m + 1,
    confirmed on its N-th sample."""
    m = N // 2
    frames = [_stuck_speed(k, c0_locked=k != m) for k in range(m + N + 10)]
    assert _first(_run(frames)) == m + N


def test_a_restarted_speed_window_forgets_the_old_witness_range() -> None:
    """The carrier shows the bus accelerating for half a window, then C0 slips for a tick, then
    the carrier is steady: the new window's witness did not move, so no evidence, however far
    the old window's witness went."""
    m = N // 2
    frames = [_stuck_speed(k, c0_locked=k != m) for k in range(m + 1)]
    steady = frames[-1].carrier_speed_radps
    frames += [_stuck_speed(0, carrier_speed_radps=steady) for _ in range(3 * N)]
    assert not any(_run(frames))


def test_a_gear_change_restarts_the_speed_window() -> None:
    """A shift from 4th to 3rd at tick m: the witness's ratio changed, no window that tick."""
    m = N // 2
    frames = [_stuck_speed(k, gear=GEAR if k < m else GEAR - 1) for k in range(m + N + 10)]
    assert _first(_run(frames)) == m + N


@pytest.mark.parametrize(
    "channel", ["vehicle_speed_mps", "carrier_speed_radps"], ids=["speed", "carrier"]
)
def test_a_missing_sample_is_no_sample_of_the_speed_window(channel: str) -> None:
    """The channel (or its witness) NaN on the tick that would have completed the window: not
    confirmed then; the window restarts afterwards (after the speed's own gap, the tick after
    a missing speed has no previous sample either)."""
    frames = [_stuck_speed(k) for k in range(3 * N)]
    gap: dict[str, Any] = {channel: math.nan}
    frames[N] = dataclasses.replace(frames[N], **gap)
    confirmed = _run(frames)
    assert not any(confirmed[: N + 1])
    restart = N + 2 if channel == "vehicle_speed_mps" else N + 1
    assert _first(confirmed) == restart + N - 1


def test_a_speed_confirmed_frozen_stays_frozen_until_it_moves_beyond_its_tolerance() -> None:
    """Confirmed, then C0 opens (no witness, no window): still frozen while the reading stays
    within its tolerance of the frozen value, whether read or missing; frozen no more the tick
    it departs beyond it."""
    tol = 2.0**-5
    cal = dataclasses.replace(BASE, frozen_tol_mps=tol)
    frames = [_stuck_speed(k) for k in range(N + 1)]
    after = [
        _stuck_speed(0, c0_locked=False),
        _stuck_speed(0, c0_locked=False, vehicle_speed_mps=V_STUCK + tol),
        _stuck_speed(0, c0_locked=False, vehicle_speed_mps=math.nan),
        _stuck_speed(0, c0_locked=False, vehicle_speed_mps=V_STUCK - tol),
        _stuck_speed(0, c0_locked=False),
    ]
    gone = _stuck_speed(0, c0_locked=False, vehicle_speed_mps=math.nextafter(V_STUCK - tol, 0.0))
    confirmed = _run([*frames, *after, gone, _stuck_speed(0, c0_locked=False)], cal=cal)
    assert confirmed[N : N + 1 + len(after)] == [True] * (1 + len(after))
    assert confirmed[-2:] == [False, False]


def test_a_frozen_speed_that_moves_while_watched_is_alive_again() -> None:
    """Confirmed, the witness still there: a reading beyond the tolerance ends the fault on
    that tick and starts a new window from it."""
    frames = [_stuck_speed(k) for k in range(N + 3)]
    moved = V_STUCK + 2 * BASE.frozen_tol_mps
    frames += [_stuck_speed(N + 3 + k, vehicle_speed_mps=moved) for k in range(N + 5)]
    confirmed = _run(frames)
    assert all(confirmed[N : N + 3])
    assert not any(confirmed[N + 3 : 2 * N + 2])
    assert confirmed[2 * N + 2]  # the new window's N-th sample: stuck again


# --- the accumulator pressure -----------------------------------------------------------------


def test_a_stuck_pressure_is_confirmed_on_the_windows_nth_sample() -> None:
    confirmed = _run([_displacing(k) for k in range(N + 10)], x_cmd=0.5)
    assert _first(confirmed) == N and all(confirmed[N:])


@pytest.mark.parametrize("x_cmd", [0.5, -0.5], ids=["motoring", "pumping"])
@pytest.mark.parametrize("pm_speed", [100.0, -100.0], ids=["forward", "reverse"])
def test_the_pressure_check_takes_both_signs(x_cmd: float, pm_speed: float) -> None:
    frames = [_displacing(k, pm_speed_radps=pm_speed) for k in range(N + 5)]
    assert _first(_run(frames, x_cmd=x_cmd)) == N


def test_no_pressure_window_with_c2_open() -> None:
    frames = [_displacing(k, c2_locked=False) for k in range(3 * N)]
    assert not any(_run(frames, x_cmd=0.5))


def test_the_pressure_check_starts_at_frozen_min_displacement_inclusive() -> None:
    xmin = BASE.frozen_min_x
    frames = [_displacing(k) for k in range(3 * N)]
    assert _first(_run(frames, x_cmd=xmin)) == N
    assert _first(_run(frames, x_cmd=-xmin)) == N
    assert not any(_run(frames, x_cmd=math.nextafter(xmin, 0.0)))


def test_the_pressure_check_needs_the_pm_turning_faster_than_10_radps() -> None:
    at = [_displacing(k, pm_speed_radps=10.0, ring_speed_radps=10.0) for k in range(3 * N)]
    assert not any(_run(at, x_cmd=0.5))
    above = math.nextafter(10.0, math.inf)
    just = [_displacing(k, pm_speed_radps=above, ring_speed_radps=above) for k in range(N + 5)]
    assert _first(_run(just, x_cmd=0.5)) == N


def test_a_displacement_below_the_minimum_for_one_tick_restarts_the_pressure_window() -> None:
    """The evidence is last tick's command (the monitor's argument): below the minimum for one
    tick, no window that tick."""
    m = N // 2
    frames = [_displacing(k) for k in range(m + N + 10)]
    assert _first(_run(frames, x_cmd=lambda k: 0.0 if k == m else 0.5)) == m + N


def test_the_pressure_tolerance_is_inclusive() -> None:
    """frozen_tol_pa (5000 Pa shipped, exact in binary at 200 bar) away from the start is
    within; one floating-point step more restarts the window."""
    tol = BASE.frozen_tol_pa
    assert (P0 + tol) - P0 == tol
    inside = [
        _displacing(k, accumulator_pressure_pa=P0 + (tol if k % 2 else 0.0)) for k in range(N + 5)
    ]
    assert _first(_run(inside, x_cmd=0.5)) == N
    beyond = math.nextafter(P0 + tol, math.inf)
    outside = [
        _displacing(k, accumulator_pressure_pa=beyond if k % 2 else P0) for k in range(3 * N)
    ]
    assert not any(_run(outside, x_cmd=0.5))


def test_a_missing_pressure_sample_restarts_the_pressure_window() -> None:
    frames = [_displacing(k) for k in range(3 * N)]
    frames[N] = dataclasses.replace(frames[N], accumulator_pressure_pa=math.nan)
    confirmed = _run(frames, x_cmd=0.5)
    assert not any(confirmed[: N + 1])
    assert _first(confirmed) == N + 2 + N - 1


def test_a_pressure_confirmed_frozen_stays_frozen_in_limp_home_until_it_moves() -> None:
    """docs/faults.md: a pressure frozen in limp home, where the P/M is idle (C2 open, x = 0),
    stays confirmed until it moves beyond its tolerance."""
    tol = BASE.frozen_tol_pa
    frames = [_displacing(k) for k in range(N + 1)]
    idle = {"c2_locked": False, "pm_speed_radps": 0.0, "ring_speed_radps": 0.0}
    after = [_displacing(0, **idle, accumulator_pressure_pa=P0 + tol) for _ in range(3 * N)]
    after.append(_displacing(0, **idle, accumulator_pressure_pa=math.nan))
    gone = _displacing(0, **idle, accumulator_pressure_pa=math.nextafter(P0 + tol, math.inf))
    x = [0.5] * (N + 1) + [0.0] * (len(after) + 2)
    confirmed = _run([*frames, *after, gone, gone], x_cmd=lambda k: x[k])
    assert all(confirmed[N : N + 1 + len(after)])
    assert confirmed[-2:] == [False, False]


def test_either_frozen_channel_alone_raises_the_fault() -> None:
    """The speed frozen while the pressure lives, and the pressure frozen while the speed has
    no witness: each sets SENSOR_FROZEN on its own."""
    speed_only = [_stuck_speed(k, c2_locked=True, pm_speed_radps=100.0) for k in range(N + 3)]
    assert _first(_run(speed_only, x_cmd=0.0)) == N
    pressure_only = [_displacing(k, c0_locked=False) for k in range(N + 3)]
    assert _first(_run(pressure_only, x_cmd=0.5)) == N
