"""The hill hold's estimate of the drive torque at the wheels (SupervisoryController's
_drive_wheel_nm), term by term, as its docstring states it.

From the last command: the P/M's torque through the locked coupler (C1 and C2 locked: the
lagged displacement estimate x the ring torque at full displacement), the engine's through C1
(running and fuelled: throttle x its wide-open-throttle torque), at most what a slipping C0
carries (its capacity command x its full capacity), times the overall ratio and the driveline
efficiency; none before the first command, in neutral, or with C0 released (it may report
locked at rest). Then, in the controller, the hold itself: an armed launch hold stays on while
that estimate is short of the need and goes once it is not.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.signals import CommandFrame, SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
X_EST = 0.4  # the shift gate's lagged displacement estimate
THROTTLE = 0.3
LAST = CommandFrame(
    engine_start_request=False,
    fuel_enable=True,
    throttle=THROTTLE,
    c0_capacity_cmd=1.0,
    c1_capacity_cmd=1.0,
    c2_capacity_cmd=1.0,
    pm_displacement_cmd=X_EST,
    friction_brake_torque_nm=0.0,
    requested_gear=FRAME.gear,
)
# everything locked, engine running: both terms count, C0 does not limit
LOCKED = replace(FRAME, c0_locked=True, c1_locked=True, c2_locked=True, engine_running=True)


def _estimate(f: SensorFrame, last: CommandFrame | None = LAST) -> float:
    ctl = SupervisoryController(C)
    ctl._last = last  # the command of the tick before
    ctl._shift.x_est = X_EST
    d = Derived()
    d.update(f, C)
    return ctl._drive_wheel_nm(f, d)


def _pm_carrier_nm(f: SensorFrame) -> float:
    return X_EST * C.pm_max_ring_nm(f.accumulator_pressure_pa)


def _engine_carrier_nm(f: SensorFrame) -> float:
    return THROTTLE * C.wot_nm_at(f.engine_speed_radps)


def _at_wheels(carrier_nm: float, f: SensorFrame) -> float:
    return carrier_nm * C.overall_ratio(f.gear) * C.eta_driveline


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-9)


def test_both_terms_through_locked_clutches() -> None:
    want = _at_wheels(_pm_carrier_nm(LOCKED) + _engine_carrier_nm(LOCKED), LOCKED)
    assert want > 0.0
    assert _close(_estimate(LOCKED), want)


def test_pm_term_needs_c1_and_c2_locked() -> None:
    engine_only = _at_wheels(_engine_carrier_nm(LOCKED), LOCKED)
    assert _close(_estimate(replace(LOCKED, c2_locked=False)), engine_only)
    assert _close(_estimate(replace(LOCKED, c1_locked=False)), 0.0)  # neither through C1


def test_engine_term_needs_it_running_and_fuelled() -> None:
    pm_only = _at_wheels(_pm_carrier_nm(LOCKED), LOCKED)
    assert _close(_estimate(replace(LOCKED, engine_running=False)), pm_only)
    assert _close(_estimate(LOCKED, replace(LAST, fuel_enable=False)), pm_only)


def test_none_before_a_command_in_neutral_or_with_c0_released() -> None:
    assert _estimate(LOCKED, None) == 0.0
    assert _estimate(replace(LOCKED, gear=0)) == 0.0
    assert _estimate(LOCKED, replace(LAST, c0_capacity_cmd=0.0)) == 0.0
    # the smallest capacity command still carries (capped by it while C0 slips)
    tiny = 1e-6
    f = replace(LOCKED, c0_locked=False)
    got = _estimate(f, replace(LAST, c0_capacity_cmd=tiny))
    assert _close(got, _at_wheels(tiny * C.c0_capacity_nm, f))
    assert got > 0.0


@pytest.mark.parametrize("cap", [0.001, 0.01, 0.05, 0.5, 1.0])
def test_slipping_c0_carries_at_most_its_capacity(cap: float) -> None:
    f = replace(LOCKED, c0_locked=False)
    carrier = _pm_carrier_nm(f) + _engine_carrier_nm(f)
    c0_nm = cap * C.c0_capacity_nm
    got = _estimate(f, replace(LAST, c0_capacity_cmd=cap))
    assert _close(got, _at_wheels(min(carrier, c0_nm), f))
    # a locked C0 does not limit it
    assert _close(_estimate(LOCKED, replace(LAST, c0_capacity_cmd=cap)), _at_wheels(carrier, f))


def test_a_negative_pm_estimate_counts_against_the_drive() -> None:
    ctl = SupervisoryController(C)
    ctl._last = LAST
    ctl._shift.x_est = -X_EST
    d = Derived()
    d.update(LOCKED, C)
    want = _at_wheels(-_pm_carrier_nm(LOCKED) + _engine_carrier_nm(LOCKED), LOCKED)
    assert _close(ctl._drive_wheel_nm(LOCKED, d), want)


def test_an_overdrive_gear_still_carries() -> None:
    """An overall ratio below 1 (overdrive top gear, 1:1 final drive) is a gear, not neutral."""
    c = replace(C, final_drive=1.0)
    f = replace(LOCKED, gear=c.n_gears)
    assert 0.0 < c.overall_ratio(f.gear) < 1.0
    ctl = SupervisoryController(c)
    ctl._last = LAST
    ctl._shift.x_est = X_EST
    d = Derived()
    d.update(f, c)
    carrier = X_EST * c.pm_max_ring_nm(f.accumulator_pressure_pa) + _engine_carrier_nm(f)
    want = carrier * c.overall_ratio(f.gear) * c.eta_driveline
    assert want > 0.0
    assert _close(ctl._drive_wheel_nm(f, d), want)
