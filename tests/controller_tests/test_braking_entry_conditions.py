"""Each condition of each braking-entry row (controller/machine.py) is needed on its own.

For each row (brake_high_tier, brake_high_tier_c1_kept, brake_middle_tier, brake_low_tier)
out of engine drive: a frame on which the row fires, and for each of its conditions a frame (or
a calibration) on which that condition alone is false, every other condition of the row still
holds and no earlier row takes over: the row must not fire there. A row whose table entry lost
that condition would fire on it. The conditions are checked with the guard functions
themselves, so each case is what it says.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest
from test_output_guards import FRAME

from controller import Mode, SupervisoryController, load_calibration
from controller import guards as g
from controller.compiled import CompiledCalibration
from controller.guards import Timers
from controller.scenario import pedal_for_z
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
GEAR = FRAME.gear


def _v(w_radps: float, gear: int = GEAR, c: CompiledCalibration = C) -> float:
    """Vehicle speed for a gearbox input speed in that gear."""
    return w_radps * c.wheel_radius_m / c.overall_ratio(gear)


W_FAST = 1.2 * C.c1_open_min_radps  # relockable (and above the relock speed)
W_SLOW = 0.5 * (C.c1_relock_radps + C.c1_open_min_radps)  # not relockable, above relock
W_CRAWL = 0.5 * C.c1_relock_radps  # below the relock speed
Z_LOW = 0.5 * C.z1
Z_MID = 0.5 * (C.z1 + C.z2)
Z_HIGH = C.z2 + 0.01
P_FULL = 2.0 * C.p_pumping_off_pa - C.p_max_pa  # regeneration's entry pressure: no room
RUNNING = {"engine_running": True, "engine_speed_radps": C.idle_radps}
STOPPED = {"engine_running": False, "engine_speed_radps": 0.0}
NO_REACTION = replace(C, min_regen_ring_nm=2000.0)
HARD_TO_PRESS = replace(C, brake_on=0.99)  # the pedal below the brake-on threshold
TAP = replace(C, regen_stop_horizon_s=0.0)  # no braking counts as one to rest


def _frame(z: float, w: float, gear: int = GEAR, **kw: Any) -> SensorFrame:
    base = replace(FRAME, gear=gear, brake_pedal=pedal_for_z(C, z), vehicle_speed_mps=_v(w, gear))
    return replace(base, **{**RUNNING, **kw})


def _top_gear_ring_limited() -> tuple[SensorFrame, CompiledCalibration]:
    """Top gear, relockable, with the P/M's speed limit below the C1-open ring speed."""
    n = C.n_gears
    f = _frame(Z_MID, W_FAST, gear=n)
    ring = W_FAST * (1.0 + C.beta) / C.beta
    c = replace(C, pm_max_speed_radps=0.5 * ring / C.pm_speed_margin)
    return f, c


TOP_F, TOP_C = _top_gear_ring_limited()

# row -> (frame, calibration on which it fires), {condition: (frame, calibration) with that
# condition alone false}
CASES: dict[str, tuple[tuple[SensorFrame, Any], dict[str, tuple[SensorFrame, Any]]]] = {
    "brake_high_tier": (
        (_frame(Z_HIGH, W_FAST), C),
        {
            "brake_pressed": (_frame(Z_HIGH, W_FAST), HARD_TO_PRESS),
            "regen_possible": (_frame(Z_HIGH, W_FAST, accumulator_pressure_pa=P_FULL), C),
            "regen_spares_engine": (_frame(Z_HIGH, W_CRAWL), TAP),
            "high_tier_wanted": (_frame(Z_MID, W_FAST), C),
        },
    ),
    "brake_high_tier_c1_kept": (
        (_frame(Z_LOW, W_SLOW), C),
        {
            "brake_pressed": (_frame(Z_LOW, W_SLOW), HARD_TO_PRESS),
            "regen_possible": (_frame(Z_LOW, W_SLOW, accumulator_pressure_pa=P_FULL), C),
            "regen_spares_engine": (_frame(Z_LOW, W_CRAWL), TAP),
            "c1_not_relockable": (_frame(Z_LOW, W_FAST), C),
        },
    ),
    "brake_middle_tier": (
        (_frame(Z_MID, W_FAST), C),
        {
            "brake_pressed": (_frame(Z_MID, W_FAST), HARD_TO_PRESS),
            "regen_possible": (_frame(Z_MID, W_FAST, accumulator_pressure_pa=P_FULL), C),
            "c1_relockable": (_frame(Z_MID, W_CRAWL), C),
            "sun_reaction_available": (_frame(Z_MID, W_FAST), NO_REACTION),
            "ring_speed_allows_c1_open": (TOP_F, TOP_C),
            "z_reaches_z1": (_frame(Z_LOW, W_FAST), C),
        },
    ),
    "brake_low_tier": (
        (_frame(Z_LOW, W_FAST), C),
        {
            "brake_pressed": (_frame(Z_LOW, W_FAST), HARD_TO_PRESS),
            "regen_possible": (_frame(Z_LOW, W_FAST, accumulator_pressure_pa=P_FULL), C),
            "c1_relockable": (_frame(Z_LOW, W_CRAWL), C),
            "sun_reaction_available": (_frame(Z_LOW, W_FAST), NO_REACTION),
            "ring_speed_allows_c1_open": (replace(TOP_F, brake_pedal=pedal_for_z(C, Z_LOW)), TOP_C),
        },
    ),
}


def _first_trigger(mode: Mode, f: SensorFrame, c: CompiledCalibration) -> str | None:
    ctl = SupervisoryController(c)
    ctl._machine.set_state(mode)
    ctl.timers.ticks_in_mode = 10 * max(c.mode_dwell_ticks, c.tier_dwell_ticks)
    fired: list[str] = []
    ctl.add_transition_listener(lambda trigger, source, dest: fired.append(trigger))
    ctl.step(f)
    return fired[0] if fired else None


def _holds(name: str, f: SensorFrame, c: CompiledCalibration) -> bool:
    guard = getattr(g, name)
    return bool(guard(f, c, Timers()))


@pytest.mark.parametrize("row", list(CASES))
def test_row_fires_on_its_frame(row: str) -> None:
    (f, c), alone = CASES[row]
    assert all(_holds(name, f, c) for name in alone)
    assert _first_trigger(Mode.ENGINE_DRIVE, f, c) == row


@pytest.mark.parametrize(
    ("row", "condition"),
    [(row, cond) for row, (_, alone) in CASES.items() for cond in alone],
)
def test_each_condition_is_needed_alone(row: str, condition: str) -> None:
    f, c = CASES[row][1][condition]
    for name in CASES[row][1]:  # the row's conditions as declared (machine.py)
        assert _holds(name, f, c) == (name != condition), name
    assert _first_trigger(Mode.ENGINE_DRIVE, f, c) != row
