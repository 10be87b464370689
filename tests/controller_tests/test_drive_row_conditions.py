"""Each condition of the driving rows (controller/machine.py) is needed on its own.

As test_braking_entry_conditions, for the rows that end braking (brake_released_hydraulic,
brake_released_dynamic_start, brake_released_engine), end hydraulic drive
(hydraulic_drive_ends, hydraulic_drive_ends_at_crawl), enter and leave hybrid drive and hand
engine drive over to hydraulic drive (engine_to_hydraulic): a frame on which the row fires out
of its source, and for each condition a frame (or one tick short of the mode dwell) on which
it alone is false, the others shown to hold: the row must not fire there.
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
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
LONG = 10 * C.mode_dwell_ticks
SHORT = C.mode_dwell_ticks - 1  # one tick short of the mode dwell
GEAR = FRAME.gear


def _v(w_radps: float) -> float:
    return w_radps * C.wheel_radius_m / C.overall_ratio(GEAR)


W_COUPLED = 1.5 * C.idle_radps  # the engine may run coupled at this gearbox input speed
W_CRAWL = 0.5 * C.idle_radps  # it may not (without lugging demand)
ENGINE_OFF: dict[str, Any] = {"engine_running": False, "engine_speed_radps": 0.0}
ENGINE_IDLE: dict[str, Any] = {"engine_running": True, "engine_speed_radps": C.idle_radps}
HALF_BRAKE = 0.5 * (C.brake_off + C.brake_on)  # neither released nor pressed
P_LOW = C.p_crank_pa + 5e5  # enough to crank, not for a launch
P_HIGH = C.p_launch_pa + 1e6
P_DRAINED = C.p_launch_exit_pa - 2e5  # below the hydraulic drive's exit pressure


def _rolling(w: float, p: float, **kw: object) -> SensorFrame:
    """Coasting in gear, C0 and C1 locked, the carrier at the gearbox input speed."""
    base = replace(
        FRAME,
        vehicle_speed_mps=_v(w),
        carrier_speed_radps=w,
        accumulator_pressure_pa=p,
        c0_locked=True,
        c1_locked=True,
        **ENGINE_OFF,
    )
    return replace(base, **kw)  # type: ignore[arg-type]


# hybrid drive's window: engine running, pressure high, mid-window speed, some pedal
HYBRID = replace(
    FRAME,
    accel_pedal=0.5,
    accumulator_pressure_pa=0.5 * (C.p_hybrid_enter_pa + C.p_max_pa),
    vehicle_speed_mps=16.0 / 3.6,
    gear=2,
    c0_locked=True,
    c1_locked=True,
    **ENGINE_IDLE,
)
# engine drive, slow, charged, small demand: may hand over to hydraulic drive
HANDOVER = replace(
    FRAME,
    accel_pedal=0.1,
    vehicle_speed_mps=0.5 * C.hd_enter_max_mps,
    accumulator_pressure_pa=P_HIGH,
    c0_locked=True,
    c1_locked=True,
    **ENGINE_IDLE,
)
FAST = 1.2 * C.hd_enter_max_mps  # too fast to enter hydraulic drive

Case = tuple[SensorFrame, int]
CASES: dict[str, tuple[Mode, Case, dict[str, Case]]] = {
    "brake_released_hydraulic": (
        Mode.FRICTION_BRAKING,
        (_rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=0.5 * C.hd_enter_max_mps), LONG),
        {
            "dwell_elapsed": (
                _rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=0.5 * C.hd_enter_max_mps),
                SHORT,
            ),
            "brake_released": (
                _rolling(
                    W_COUPLED,
                    P_HIGH,
                    vehicle_speed_mps=0.5 * C.hd_enter_max_mps,
                    brake_pedal=HALF_BRAKE,
                ),
                LONG,
            ),
            "engine_not_running": (
                _rolling(
                    W_COUPLED, P_HIGH, vehicle_speed_mps=0.5 * C.hd_enter_max_mps, **ENGINE_IDLE
                ),
                LONG,
            ),
            "hydraulic_launch_ready": (_rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST), LONG),
        },
    ),
    "brake_released_dynamic_start": (
        Mode.FRICTION_BRAKING,
        (_rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST), LONG),
        {
            "dwell_elapsed": (_rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST), SHORT),
            "brake_released": (
                _rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST, brake_pedal=HALF_BRAKE),
                LONG,
            ),
            "dynamic_start_possible": (
                _rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST, **ENGINE_IDLE),
                LONG,
            ),
            "engine_can_run_coupled": (_rolling(W_CRAWL, P_LOW), LONG),
        },
    ),
    "brake_released_engine": (
        Mode.FRICTION_BRAKING,
        (_rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST, **ENGINE_IDLE), LONG),
        {
            "dwell_elapsed": (
                _rolling(W_COUPLED, P_HIGH, vehicle_speed_mps=FAST, **ENGINE_IDLE),
                SHORT,
            ),
            "brake_released": (
                _rolling(
                    W_COUPLED, P_HIGH, vehicle_speed_mps=FAST, brake_pedal=HALF_BRAKE, **ENGINE_IDLE
                ),
                LONG,
            ),
        },
    ),
    "hydraulic_drive_ends": (
        Mode.HYDRAULIC_DRIVE,
        (_rolling(W_COUPLED, P_DRAINED), LONG),
        {
            "dwell_elapsed": (_rolling(W_COUPLED, P_DRAINED), SHORT),
            "hydraulic_drive_should_end": (_rolling(W_COUPLED, P_HIGH), LONG),
            # nothing turns the engine to firing speed (the coupler reported at rest)
            "engine_can_fire": (_rolling(W_COUPLED, P_DRAINED, carrier_speed_radps=0.0), LONG),
            "engine_can_run_coupled": (
                _rolling(W_CRAWL, P_DRAINED, carrier_speed_radps=C.firing_radps),
                LONG,
            ),
        },
    ),
    "hydraulic_drive_ends_at_crawl": (
        Mode.HYDRAULIC_DRIVE,
        (_rolling(W_CRAWL, P_DRAINED), LONG),
        {
            "dwell_elapsed": (_rolling(W_CRAWL, P_DRAINED), SHORT),
            "hydraulic_drive_should_end": (_rolling(W_CRAWL, P_HIGH), LONG),
            # still moving, may run coupled, not yet turned to firing speed: stays in
            # hydraulic drive (neither way out)
            "dynamic_start_out_of_reach": (
                _rolling(W_COUPLED, P_DRAINED, carrier_speed_radps=0.0),
                LONG,
            ),
        },
    ),
    "hybrid_enter": (
        Mode.ENGINE_DRIVE,
        (HYBRID, LONG),
        {
            "dwell_elapsed": (HYBRID, SHORT),
            "hybrid_window_entered": (
                replace(HYBRID, accumulator_pressure_pa=C.p_hybrid_enter_pa - 1e5),
                LONG,
            ),
        },
    ),
    "hybrid_exit": (
        Mode.HYBRID_DRIVE,
        (replace(HYBRID, accumulator_pressure_pa=C.p_hybrid_exit_pa - 1e5), LONG),
        {
            "hybrid_dwell_elapsed": (
                replace(HYBRID, accumulator_pressure_pa=C.p_hybrid_exit_pa - 1e5),
                C.hybrid_dwell_ticks - 1,
            ),
            "hybrid_window_left": (HYBRID, LONG),
            # the window has ended, C1 not yet locked again (the P/M governs the engine to it)
            "c1_locked": (
                replace(HYBRID, accumulator_pressure_pa=C.p_hybrid_exit_pa - 1e5, c1_locked=False),
                LONG,
            ),
        },
    ),
    "hybrid_exit_unsynchronised": (
        Mode.HYBRID_DRIVE,
        # below the motoring cutoff with C1 open: at once, no dwell
        (replace(HYBRID, accumulator_pressure_pa=C.p_motoring_off_pa - 1e5, c1_locked=False), 0),
        {
            "hybrid_relock_out_of_reach": (
                replace(HYBRID, accumulator_pressure_pa=C.p_hybrid_exit_pa - 1e5, c1_locked=False),
                0,
            ),
        },
    ),
    "engine_to_hydraulic": (
        Mode.ENGINE_DRIVE,
        (HANDOVER, LONG),
        {
            "dwell_elapsed": (HANDOVER, SHORT),
            "accel_pressed": (replace(HANDOVER, accel_pedal=0.5 * C.accel_on), LONG),
            # just under the launch pressure with a light pedal: the stretch would be long enough
            "hydraulic_launch_ready": (
                replace(HANDOVER, accel_pedal=0.03, accumulator_pressure_pa=C.p_launch_pa - 1e5),
                LONG,
            ),
            # full: the floored pedal asks more than 0.8 of the P/M, not more than it stores
            "hydraulic_demand_ok": (
                replace(HANDOVER, accel_pedal=1.0, accumulator_pressure_pa=C.p_max_pa),
                LONG,
            ),
            "hydraulic_stretch_worth_a_stop": (replace(HANDOVER, accel_pedal=0.3), LONG),
            "engine_ran_long_enough": (HANDOVER, LONG),
            "c0_locked": (replace(HANDOVER, c0_locked=False), LONG),
        },
    ),
}


RUN = 10 * C.engine_min_run_ticks  # the engine's run time since it started (ticks)
JUST_STARTED = C.engine_min_run_ticks // 2


def _first_trigger(mode: Mode, f: SensorFrame, ticks: int, run: int = RUN) -> str | None:
    ctl = SupervisoryController(C)
    ctl._machine.set_state(mode)
    ctl.timers.ticks_in_mode = ticks
    ctl.timers.engine_run_ticks = run - 1 if f.engine_running else 0  # the tick counts itself
    fired: list[str] = []
    ctl.add_transition_listener(lambda trigger, source, dest: fired.append(trigger))
    ctl.step(f)
    return fired[0] if fired else None


def _holds(name: str, f: SensorFrame, ticks: int, run: int = RUN) -> bool:
    t = Timers()
    t.ticks_in_mode = ticks
    t.engine_run_ticks = run if f.engine_running else 0
    return bool(getattr(g, name)(f, C, t))


@pytest.mark.parametrize("row", list(CASES))
def test_row_fires_on_its_frame(row: str) -> None:
    source, (f, ticks), alone = CASES[row]
    assert all(_holds(name, f, ticks) for name in alone)
    assert _first_trigger(source, f, ticks) == row


@pytest.mark.parametrize(
    ("row", "condition"),
    [(row, cond) for row, (_, _, alone) in CASES.items() for cond in alone],
)
def test_each_condition_is_needed_alone(row: str, condition: str) -> None:
    source, _, alone = CASES[row]
    f, ticks = alone[condition]
    run = JUST_STARTED if condition == "engine_ran_long_enough" else RUN
    for name in alone:  # the row's conditions as declared (machine.py)
        assert _holds(name, f, ticks, run) == (name != condition), name
    assert _first_trigger(source, f, ticks, run) != row
