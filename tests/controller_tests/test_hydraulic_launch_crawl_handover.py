"""A hydraulic launch from rest on a hill that ends before the stop speed (campaign trip-12-0222:
178 bar on +7.6 % with 3.5 t of passengers, the P/M 10 kN m at the wheels, hydraulic drive
ended at 0.99 km/h as the pedal rose; engine drive found the engine off below the stop speed
(engine_stalled), the bus rolled back to rest and the P/M cranked the engine at standstill, the
engine launched 1.1 s later): while the launch still gains launch_gain_min_mps2 below the stop
speed hydraulic drive goes on (guards.crawl_handover_due), and at the stop speed engine drive's
crawl bridge keeps the P/M driving while the engine starts."""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import Mode, SupervisoryController, load_calibration
from controller import guards as g
from controller.compiled import CompiledCalibration
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
P_DRAINED = C.p_launch_exit_pa - 2e5  # hydraulic drive should end on the pressure alone


def _crawl(v_mps: float, p_pa: float = P_DRAINED) -> SensorFrame:
    w = v_mps * C.overall_ratio(1) / C.wheel_radius_m
    return replace(
        FRAME,
        accel_pedal=1.0,
        gear=1,
        vehicle_speed_mps=v_mps,
        carrier_speed_radps=w,
        engine_speed_radps=w,
        pm_speed_radps=w,
        ring_speed_radps=w,
        accumulator_pressure_pa=p_pa,
        c0_locked=True,
        c1_locked=True,
        c2_locked=True,
        engine_running=False,
    )


def _timers(accel_mps2: float) -> g.Timers:
    t = g.Timers()
    t.ticks_in_mode = 10 * C.mode_dwell_ticks
    t.vehicle_accel_mps2 = accel_mps2
    return t


def test_crawl_handover_due_edges() -> None:
    below = _crawl(0.9 * C.stop_mps)
    gain = C.launch_gain_min_mps2
    assert not g.crawl_handover_due(below, C, _timers(gain))
    assert g.crawl_handover_due(below, C, _timers(0.99 * gain))  # not gaining: stalls or rolls
    assert g.crawl_handover_due(below, C, _timers(-1.0))
    # from the stop speed up engine drive's bridge takes the launch over
    assert g.crawl_handover_due(_crawl(C.stop_mps), C, _timers(10.0 * gain))


def _run(speeds: list[float]) -> list[str]:
    """Hydraulic drive just entered (a launch), over these speeds, the accumulator drained."""
    ctl = SupervisoryController(C)
    ctl._machine.set_state(Mode.HYDRAULIC_DRIVE)
    ctl.timers.ticks_in_mode = 0
    fired: list[str] = []
    ctl.add_transition_listener(lambda trigger, source, dest: fired.append(trigger))
    for v in speeds:
        ctl.step(_crawl(v))
    return fired


def test_a_launch_gaining_speed_below_the_stop_speed_stays_in_hydraulic_drive() -> None:
    dt = 0.01
    a = 0.4  # m/s^2, as the P/M gave in 0222
    v0 = 0.05 * C.stop_mps
    speeds = [v0 + a * dt * i for i in range(int((C.stop_mps - v0) / (a * dt)) - 1)]
    assert speeds[-1] < C.stop_mps
    assert len(speeds) > 2 * C.mode_dwell_ticks
    fired = _run(speeds)
    assert "hydraulic_drive_ends_at_crawl" not in fired, fired
    assert "engine_stalled" not in fired


def test_a_launch_that_does_not_gain_speed_ends_hydraulic_drive() -> None:
    fired = _run([0.5 * C.stop_mps] * (2 * C.mode_dwell_ticks))
    assert fired and fired[0] == "hydraulic_drive_ends_at_crawl", fired
