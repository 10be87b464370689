"""Priority of the transition table (controller/machine.py): where two transitions out of one
mode can both hold, the earlier row fires, and the transition listener reports it.

"For each state the first transition (in list order) whose conditions all hold fires." Each
case puts the controller in a mode (as ``reset`` does for OFF), with the mode's dwell long
passed, and gives it one frame on which both rows' guards hold; the trigger reported to
``add_transition_listener`` and the mode reached must be the earlier row's. Two rows with the
same destination still differ in what the transition coverage (``transitions_fired``) and the
scenario files' ``transitions`` expectations see.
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
from controller.machine import guard_table
from controller.scenario import pedal_for_z
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
GEAR = FRAME.gear


def _v_for_gearbox_input(w_radps: float) -> float:
    return w_radps * C.wheel_radius_m / C.overall_ratio(GEAR)


def _first_transition(
    mode: Mode, f: SensorFrame, c: CompiledCalibration = C
) -> tuple[str, Mode] | None:
    ctl = SupervisoryController(c)
    ctl._machine.set_state(mode)
    ctl.timers.ticks_in_mode = 10 * max(c.mode_dwell_ticks, c.tier_dwell_ticks)
    fired: list[tuple[str, Mode]] = []
    ctl.add_transition_listener(lambda trigger, source, dest: fired.append((trigger, dest)))
    ctl.step(f)
    return fired[0] if fired else None


def _both_hold(mode: Mode, f: SensorFrame, c: CompiledCalibration, a: str, b: str) -> None:
    """Both rows' guards hold on f (the case is a real conflict between them)."""
    t = Timers()
    t.ticks_in_mode = 10 * max(c.mode_dwell_ticks, c.tier_dwell_ticks)
    rows = {trigger: conds for conds, trigger, _ in guard_table()[mode]}
    for trigger in (a, b):
        assert all(guard(f, c, t) for guard in rows[trigger]), trigger


# braking at a crawl in a C1-open tier: the gearbox input below the relock speed, moving
CRAWL_W = 0.5 * C.c1_relock_radps
HARD = pedal_for_z(C, C.z2 + 2.0 * C.z_half_hyst + 0.01)  # above the z2 band
ENGINE_OFF: dict[str, Any] = {"engine_running": False, "engine_speed_radps": 0.0}

CASES = [
    (
        "the engine fired as the crank pressure went: the restart is done, not aborted",
        Mode.STANDSTILL_HYDRAULIC_START,
        replace(
            FRAME,
            vehicle_speed_mps=0.0,
            engine_running=True,
            accumulator_pressure_pa=C.p_motoring_off_pa - 5e5,
        ),
        C,
        ("restart_done", Mode.STANDSTILL),
        "restart_aborted",
    ),
    (
        "hard braking too slow to relock C1: the high tier for z, not for keeping C1",
        Mode.ENGINE_DRIVE,
        replace(
            FRAME,
            brake_pedal=HARD,
            vehicle_speed_mps=_v_for_gearbox_input(0.5 * (C.c1_relock_radps + C.c1_open_min_radps)),
            **ENGINE_OFF,
        ),
        C,
        ("brake_high_tier", Mode.BRAKING_HIGH),
        "brake_high_tier_c1_kept",
    ),
    (
        "at a crawl in the low tier with the sun reaction lost: friction, not C1 relocked",
        Mode.BRAKING_LOW,
        replace(
            FRAME, brake_pedal=pedal_for_z(C, C.z1), vehicle_speed_mps=_v_for_gearbox_input(CRAWL_W)
        ),
        replace(C, min_regen_ring_nm=2000.0),
        ("sun_reaction_lost", Mode.FRICTION_BRAKING),
        "c1_relock_before_crawl",
    ),
    (
        "at a crawl in the low tier braking harder: C1 relocked before the crawl",
        Mode.BRAKING_LOW,
        replace(FRAME, brake_pedal=HARD, vehicle_speed_mps=_v_for_gearbox_input(CRAWL_W)),
        C,
        ("c1_relock_before_crawl", Mode.BRAKING_HIGH),
        "tier_up_to_high",
    ),
    (
        "from the low tier above the z2 band: straight to the high tier",
        Mode.BRAKING_LOW,
        replace(
            FRAME,
            brake_pedal=HARD,
            vehicle_speed_mps=_v_for_gearbox_input(1.2 * C.c1_open_min_radps),
        ),
        C,
        ("tier_up_to_high", Mode.BRAKING_HIGH),
        "tier_up_to_middle",
    ),
    (
        "brake released, slow, charged, engine off: hydraulic drive before a dynamic start",
        Mode.FRICTION_BRAKING,
        replace(
            FRAME,
            vehicle_speed_mps=0.7 * C.hd_enter_max_mps,
            accumulator_pressure_pa=C.p_launch_pa + 1e6,
            c1_locked=True,
            c0_locked=True,
            **ENGINE_OFF,
        ),
        C,
        ("brake_released_hydraulic", Mode.HYDRAULIC_DRIVE),
        "brake_released_dynamic_start",
    ),
    (
        "brake released too fast for hydraulic drive, engine off: a dynamic start",
        Mode.FRICTION_BRAKING,
        replace(
            FRAME,
            vehicle_speed_mps=1.2 * C.hd_enter_max_mps,
            accumulator_pressure_pa=C.p_launch_pa + 1e6,
            c1_locked=True,
            c0_locked=True,
            **ENGINE_OFF,
        ),
        C,
        ("brake_released_dynamic_start", Mode.DYNAMIC_HYDRAULIC_START),
        "brake_released_engine",
    ),
]


@pytest.mark.parametrize(
    ("mode", "frame", "cal", "expected", "later"),
    [case[1:] for case in CASES],
    ids=[case[0] for case in CASES],
)
def test_earlier_row_wins(
    mode: Mode,
    frame: SensorFrame,
    cal: CompiledCalibration,
    expected: tuple[str, Mode],
    later: str,
) -> None:
    _both_hold(mode, frame, cal, expected[0], later)
    assert _first_transition(mode, frame, cal) == expected


def test_the_cases_are_what_they_say() -> None:
    t = Timers()
    crawl = CASES[2][2]
    assert g.c1_relock_due(crawl, C, t) and g.sun_reaction_available(crawl, C, t)
    assert g.sun_reaction_lost(crawl, CASES[2][3], t)
    hard = CASES[1][2]
    assert g.high_tier_wanted(hard, C, t) and g.c1_not_relockable(hard, C, t)
    assert g.regen_spares_engine(hard, C, t)
