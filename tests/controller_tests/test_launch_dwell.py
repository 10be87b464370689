"""``guards.launch_dwell_elapsed`` (engine_launch's dwell) at its edges, and the supervisor's
``Timers.ticks_at_rest``: the dwell counts the time at rest, a restart at rest (the P/M crank)
and its hand-over back to STANDSTILL included. Scenario
``guards/engine_launch_right_after_a_restart_at_rest.toml`` runs it through the supervisor
(it fails where the standstill counted its dwell again from the restart's hand-over)."""

from __future__ import annotations

import math
from dataclasses import replace

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.guards import Timers
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
F = SensorFrame(
    accel_pedal=0.5, brake_pedal=0.0, vehicle_speed_mps=0.0, engine_speed_radps=73.3,
    pm_speed_radps=0.0, ring_speed_radps=0.0, carrier_speed_radps=0.0,
    accumulator_pressure_pa=165e5, accumulator_gas_temperature_k=300.0, c0_pressure_pa=0.0,
    c1_pressure_pa=2e6, c2_pressure_pa=0.0, c0_locked=False, c1_locked=True, c2_locked=False,
    engine_running=True, gear=1, key_on=True,
)  # fmt: skip


def _t(in_mode: int, at_rest: int, engine_run: int = 0) -> Timers:
    t = Timers()
    t.ticks_in_mode, t.ticks_at_rest, t.engine_run_ticks = in_mode, at_rest, engine_run
    return t


def test_the_dwell_counts_the_time_at_rest() -> None:
    assert C.mode_dwell_ticks > 0
    assert not g.launch_dwell_elapsed(F, C, _t(C.mode_dwell_ticks - 1, C.mode_dwell_ticks - 1))
    assert g.launch_dwell_elapsed(F, C, _t(C.mode_dwell_ticks, C.mode_dwell_ticks))


def test_a_restart_at_rest_hands_over_without_a_second_dwell() -> None:
    # STANDSTILL just entered from the restart (ticks_in_mode 0), the crank a dwell long
    assert g.launch_dwell_elapsed(F, C, _t(0, C.mode_dwell_ticks, 2))
    assert not g.launch_dwell_elapsed(F, C, _t(0, C.mode_dwell_ticks - 1, 2))


def test_not_before_c2_is_released() -> None:
    """The crank held C2; the engine launch applies C0 at once: C2 released first (its
    pressure at the release pressure, the sequencer's test), or the standstill's own dwell."""
    t = _t(0, C.mode_dwell_ticks, 2)
    assert g.launch_dwell_elapsed(replace(F, c2_pressure_pa=C.release_pa), C, t)
    up = replace(F, c2_pressure_pa=math.nextafter(C.release_pa, 1e9))
    assert not g.launch_dwell_elapsed(up, C, t)
    # a C2 that does not release (a stuck sensor) does not strand the bus: the dwell
    long = _t(C.mode_dwell_ticks, C.mode_dwell_ticks + 100, 2)
    assert g.launch_dwell_elapsed(replace(F, c2_pressure_pa=2e6, c2_locked=True), C, long)


def test_the_supervisor_counts_the_time_at_rest_through_a_restart() -> None:
    """Key on at 165 bar with the engine off and the pedal pressed: STANDSTILL, the P/M crank
    (STANDSTILL_HYDRAULIC_START), and back; the time at rest runs on through both hand-overs
    and is 0 again once the bus drives."""
    from controller import Mode, SupervisoryController
    from controller.scenario import IdealActuators

    ctl = SupervisoryController(C)
    act = IdealActuators(C)
    held: dict[str, object] = {"key_on": True, "accumulator_pressure_pa": 165e5}
    seen = []
    for tick in range(200):
        if tick == 40:
            held["accel_pedal"] = 0.4
        cmd, diag = ctl.step(act.frame(held))
        act.answer(cmd, diag)
        seen.append((Mode(diag.mode), ctl.timers.ticks_in_mode, ctl.timers.ticks_at_rest))
    modes = [m for m, _, _ in seen]
    assert Mode.STANDSTILL_HYDRAULIC_START in modes and Mode.ENGINE_DRIVE in modes
    first_rest = next(i for i, m in enumerate(modes) if m is Mode.STANDSTILL)
    drive = modes.index(Mode.ENGINE_DRIVE)
    for i in range(first_rest, drive):
        assert seen[i][2] == i - first_rest  # no break at either hand-over
    assert seen[drive][2] == 0
