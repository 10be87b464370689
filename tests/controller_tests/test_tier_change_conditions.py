"""Each condition of each braking-tier change row (controller/machine.py) is needed on its own.

As test_braking_entry_conditions for the entries: for tier_up_to_high, tier_up_to_middle,
tier_down_to_middle and tier_down_to_low, a frame on which the row fires out of its source
tier, and for each condition a frame, calibration or dwell on which it alone is false (the
others shown to hold): the row must not fire. The minimum tier dwell counts as a condition (one
tick short of it); a z inside a hysteresis band is false for both of that band's guards.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest
from test_braking_entry_conditions import (
    NO_REACTION,
    TOP_C,
    TOP_F,
    W_FAST,
    W_SLOW,
    Z_HIGH,
    Z_LOW,
    Z_MID,
    C,
    _frame,
)

from controller import Mode, SupervisoryController
from controller import guards as g
from controller.compiled import CompiledCalibration
from controller.guards import Timers
from controller.scenario import pedal_for_z
from controller.signals import SensorFrame

LONG = 10 * C.tier_dwell_ticks
SHORT = C.tier_dwell_ticks - 1  # one tick short of the tier dwell
ON_Z1, ON_Z2 = _frame(C.z1, W_FAST), _frame(C.z2, W_FAST)  # inside the bands
KEEP_C1 = replace(
    C,
    high_tier_while_c1_locked=True,
    high_tier_while_c1_locked_min_mps=0.5 * _frame(Z_MID, W_FAST).vehicle_speed_mps,
)

# row -> source, (frame, calibration, ticks in the tier) on which it fires, {condition: the
# same with that condition alone false}
Case = tuple[SensorFrame, Any, int]
CASES: dict[str, tuple[Mode, Case, dict[str, Case]]] = {
    "tier_up_to_high": (
        Mode.BRAKING_MIDDLE,
        (_frame(Z_HIGH, W_FAST), C, LONG),
        {
            "tier_dwell_elapsed": (_frame(Z_HIGH, W_FAST), C, SHORT),
            "z_above_z2_band": (ON_Z2, C, LONG),
        },
    ),
    "tier_up_to_middle": (
        Mode.BRAKING_LOW,
        (_frame(Z_MID, W_FAST), C, LONG),
        {
            "tier_dwell_elapsed": (_frame(Z_MID, W_FAST), C, SHORT),
            "z_above_z1_band": (ON_Z1, C, LONG),
        },
    ),
    "tier_down_to_middle": (
        Mode.BRAKING_HIGH,
        (_frame(Z_MID, W_FAST), C, LONG),
        {
            "tier_dwell_elapsed": (_frame(Z_MID, W_FAST), C, SHORT),
            "c1_open_tiers_allowed": (_frame(Z_MID, W_FAST), KEEP_C1, LONG),
            "c1_relockable": (_frame(Z_MID, W_SLOW), C, LONG),
            "z_below_z2_band": (ON_Z2, C, LONG),
            "sun_reaction_available": (_frame(Z_MID, W_FAST), NO_REACTION, LONG),
            "ring_speed_allows_c1_open": (TOP_F, TOP_C, LONG),
        },
    ),
    "tier_down_to_low": (
        Mode.BRAKING_MIDDLE,
        (_frame(Z_LOW, W_FAST), C, LONG),
        {
            "tier_dwell_elapsed": (_frame(Z_LOW, W_FAST), C, SHORT),
            "z_below_z1_band": (ON_Z1, C, LONG),
        },
    ),
}


def _first_trigger(mode: Mode, f: SensorFrame, c: CompiledCalibration, ticks: int) -> str | None:
    ctl = SupervisoryController(c)
    ctl._machine.set_state(mode)
    ctl.timers.ticks_in_mode = ticks
    fired: list[str] = []
    ctl.add_transition_listener(lambda trigger, source, dest: fired.append(trigger))
    ctl.step(f)
    return fired[0] if fired else None


def _holds(name: str, f: SensorFrame, c: CompiledCalibration, ticks: int) -> bool:
    t = Timers()
    t.ticks_in_mode = ticks
    return bool(getattr(g, name)(f, c, t))


@pytest.mark.parametrize("row", list(CASES))
def test_row_fires_on_its_frame(row: str) -> None:
    source, (f, c, ticks), alone = CASES[row]
    assert all(_holds(name, f, c, ticks) for name in alone)
    assert _first_trigger(source, f, c, ticks) == row


@pytest.mark.parametrize(
    ("row", "condition"),
    [(row, cond) for row, (_, _, alone) in CASES.items() for cond in alone],
)
def test_each_condition_is_needed_alone(row: str, condition: str) -> None:
    source, _, alone = CASES[row]
    f, c, ticks = alone[condition]
    for name in alone:  # the row's conditions as declared (machine.py)
        assert _holds(name, f, c, ticks) == (name != condition), name
    assert _first_trigger(source, f, c, ticks) != row


def test_the_band_frames_are_inside_the_bands() -> None:
    t = Timers()
    for f in (ON_Z1, ON_Z2):
        z = C.decel_demand_mps2(f.brake_pedal) / 9.81
        assert abs(z - (C.z1 if f is ON_Z1 else C.z2)) < 0.5 * C.z_half_hyst
    assert not g.z_above_z1_band(ON_Z1, C, t) and not g.z_below_z1_band(ON_Z1, C, t)
    assert not g.z_above_z2_band(ON_Z2, C, t) and not g.z_below_z2_band(ON_Z2, C, t)
    assert pedal_for_z(C, Z_HIGH) > pedal_for_z(C, Z_MID) > pedal_for_z(C, Z_LOW)
