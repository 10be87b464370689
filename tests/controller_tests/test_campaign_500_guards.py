"""Rules added for the failures of the 500-trip campaign of seed 12 (docs/campaign.md, Findings),
held at their edges:

| rule | trip | what it stops |
|---|---|---|
| ``dynamic_start_cannot_pump`` (DYNAMIC_HYDRAULIC_START -> ENGINE_DRIVE) | 0368 | a dynamic start with C1 open and the accumulator at the pumping cut-off: nothing closes C1's slip, CLUTCH_C1_NO_LOCK |
| ``ring_speed_allows_high_tier`` (the high tier's entries) | 0257 | C2 locked in top gear with the P/M above its speed limit |
| ``overrun_brake_nm`` | 0257 | the wheels driving the engine past its maximum speed downhill in top gear |
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.machine import TRANSITIONS
from controller.modes import Mode
from controller.overrun import OVERRUN_BAND, overrun_brake_nm

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
T = g.Timers()


# --- dynamic start whose pumping is blocked ------------------------------------------------


def _starting(**kw: object):  # type: ignore[no-untyped-def]
    base = dict(c1_locked=False, engine_running=False, accumulator_pressure_pa=C.p_pumping_off_pa)
    return replace(FRAME, **{**base, **kw})  # type: ignore[arg-type]


def test_pumping_blocked_at_the_cut_off_not_below() -> None:
    assert g.dynamic_start_cannot_pump(_starting(), C, T)
    below = math.nextafter(C.p_pumping_off_pa, 0.0)
    assert not g.dynamic_start_cannot_pump(_starting(accumulator_pressure_pa=below), C, T)


def test_pumping_blocked_only_while_c1_is_open_and_the_engine_stopped() -> None:
    # C1 locked: the P/M motors the engine up, no pumping needed; engine running: it locks C1
    assert not g.dynamic_start_cannot_pump(_starting(c1_locked=True), C, T)
    assert not g.dynamic_start_cannot_pump(_starting(engine_running=True), C, T)


def test_the_exit_lies_above_the_entry_threshold_no_chatter() -> None:
    # a dynamic start with C1 open is entered below 2 p_pumping_off - p_max (330 bar) and left
    # at p_pumping_off (335 bar): the band between is the hysteresis
    entry = _starting(
        accumulator_pressure_pa=math.nextafter(2.0 * C.p_pumping_off_pa - C.p_max_pa, 0.0)
    )
    assert g.dynamic_start_possible(entry, C, T)
    assert not g.dynamic_start_cannot_pump(entry, C, T)


def test_the_exit_is_declared_from_the_dynamic_start_to_engine_drive() -> None:
    rows = [t for t in TRANSITIONS if t["trigger"] == "dynamic_start_pumping_blocked"]
    assert len(rows) == 1
    assert rows[0]["source"] is Mode.DYNAMIC_HYDRAULIC_START
    assert rows[0]["dest"] is Mode.ENGINE_DRIVE
    assert rows[0]["conditions"] == [g.dynamic_start_cannot_pump]


# --- the high tier in top gear -------------------------------------------------------------


def _speed_for_carrier(w: float, gear: int) -> float:
    return w * C.wheel_radius_m / C.overall_ratio(gear)


def test_high_tier_in_top_gear_only_within_the_pm_speed_margin() -> None:
    top = C.n_gears
    limit = C.pm_speed_margin * C.pm_max_speed_radps
    at = replace(FRAME, gear=top, vehicle_speed_mps=_speed_for_carrier(limit, top) * (1 - 1e-9))
    over = replace(FRAME, gear=top, vehicle_speed_mps=_speed_for_carrier(limit, top) * (1 + 1e-9))
    assert g.ring_speed_allows_high_tier(at, C, T)
    assert not g.ring_speed_allows_high_tier(over, C, T)
    # below top gear the regeneration gear choice upshifts for the P/M: no limit here
    assert g.ring_speed_allows_high_tier(replace(over, gear=top - 1), C, T)


@pytest.mark.parametrize("trigger", ["brake_high_tier", "brake_high_tier_c1_kept"])
def test_both_high_tier_entries_check_the_pm_speed(trigger: str) -> None:
    (row,) = [t for t in TRANSITIONS if t["trigger"] == trigger]
    assert g.ring_speed_allows_high_tier in row["conditions"]


# --- engine overrun ------------------------------------------------------------------------


def test_no_overrun_brake_up_to_the_engines_maximum_speed() -> None:
    assert overrun_brake_nm(C, 0.0) == 0.0
    assert overrun_brake_nm(C, C.engine_max_radps) == 0.0


def test_overrun_brake_proportional_then_full_at_the_band() -> None:
    w_full = C.engine_max_radps * (1.0 + OVERRUN_BAND)
    half = overrun_brake_nm(C, C.engine_max_radps * (1.0 + 0.5 * OVERRUN_BAND))
    assert half == pytest.approx(0.5 * C.brake_max_nm)
    assert overrun_brake_nm(C, w_full) == pytest.approx(C.brake_max_nm)
    assert overrun_brake_nm(C, 2.0 * w_full) == C.brake_max_nm
    # full brake before the bench's bound for an engine over-speed (1.05 x its maximum)
    assert 1.0 + OVERRUN_BAND < 1.05


def test_the_controller_brakes_an_overrun_engine_whatever_the_mode() -> None:
    """Top gear, accelerator pressed, the wheels turning the coupled engine 2 % over its
    maximum, a few ticks after key-on: the command brakes (half the band: half the brake) in
    whatever mode the controller is in, throttle closed."""
    from controller.supervisor import SupervisoryController

    ctl = SupervisoryController(load_calibration("baseline"))
    top = C.n_gears
    w = 1.02 * C.engine_max_radps
    f = replace(
        FRAME,
        accel_pedal=0.5,
        vehicle_speed_mps=_speed_for_carrier(w, top),
        engine_speed_radps=w,
        carrier_speed_radps=w,
        ring_speed_radps=w,
        pm_speed_radps=0.0,
        c0_locked=True,
        c1_locked=True,
        c2_locked=False,
        gear=top,
    )
    cmd, _ = ctl.step(replace(f, vehicle_speed_mps=0.0, gear=0, engine_speed_radps=C.idle_radps))
    for _ in range(3):
        cmd, _ = ctl.step(f)
    assert cmd.friction_brake_torque_nm == pytest.approx(overrun_brake_nm(C, w))
    assert cmd.friction_brake_torque_nm == pytest.approx(0.5 * C.brake_max_nm)
    assert cmd.throttle == 0.0
    assert ctl.mode is not Mode.OFF


# The module docstring table is wider than the line limit on purpose.
# ruff: noqa: E501
