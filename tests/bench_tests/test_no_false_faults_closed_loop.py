"""Issue 12, mechanisms 1-5: short generated trips on the real plant, with no fault injected,
that latched a fault, chattered or rolled back at a7091dd. Each test states the mechanism it
proves; the trips are built from corner points here, not read from ../shared.

Properties checked per trip: no fault confirmed at all (``diag.fault_memory`` stays 0), no time
in LIMP_HOME, the trace held (RMS <= 1.5 km/h), and what the mechanism needs (mode changes,
engine-start requests, reverse speed)."""

from __future__ import annotations

import numpy as np
import pytest
from trip_helpers import run_trip, trip

from controller.modes import Fault, Mode

CREEP_5 = [(0, 0), (5, 0), (10, 5), (60, 5), (65, 0), (75, 0)]
CRUISE_50 = [(0, 0), (5, 0), (30, 50), (120, 50), (140, 0), (150, 0)]
HILL = [(0, 0), (5, 0), (20, 25), (40, 25), (50, 0), (60, 0), (75, 20), (85, 0), (95, 0)]


def _rms_kmh(log) -> float:  # type: ignore[no-untyped-def]
    v = log["sensor.vehicle_speed_mps"]
    target = log["driver.target_speed_mps"]
    return float(np.sqrt(np.mean((v - target) ** 2)) * 3.6)


def _assert_no_false_fault(log) -> None:  # type: ignore[no-untyped-def]
    faults = int(np.bitwise_or.reduce(log["diag.fault_codes"].astype(np.int64)))
    assert faults == 0, f"fault reacted: {Fault(faults)!r}"
    if "diag.fault_memory" in log.channels:
        memory = int(log["diag.fault_memory"].max())
        assert memory == 0, f"fault confirmed: {Fault(memory)!r}"
    assert not (log["diag.mode"] == Mode.LIMP_HOME).any()
    assert _rms_kmh(log) <= 1.5


def _mode_changes(log) -> int:  # type: ignore[no-untyped-def]
    return int(np.count_nonzero(np.diff(log["diag.mode"])))


def _start_requests(log) -> int:  # type: ignore[no-untyped-def]
    s = log["command.engine_start_request"].astype(int)
    return int(np.count_nonzero(np.diff(s) > 0))


def test_mechanism_1_crawl_engine_drive_with_a_crush_load_keeps_c1_reachable() -> None:
    """Hydraulic drive ends creeping at 5 km/h in 1st; a brake tap used to open C1 (low tier)
    and engine drive could never lock it again below idle speed: CLUTCH_C1_NO_LOCK."""
    log = run_trip(trip(CREEP_5), vehicle_overrides={"passenger_mass_kg": 6000.0})
    _assert_no_false_fault(log)


@pytest.mark.parametrize("pressure_bar", [None, 170.0])
def test_mechanism_1_creep_at_5_kmh_does_not_chatter(pressure_bar: float | None) -> None:
    """The same creep used to loop engine drive -> brake tap -> braking tier -> engine drive
    (the engine fired coupled below idle and its governor lurched the bus): over 200 mode
    changes in a minute. The bound: a handful of changes, at most two start requests."""
    p0 = None if pressure_bar is None else pressure_bar * 1e5
    log = run_trip(trip(CREEP_5), accumulator_pressure_pa=p0)
    _assert_no_false_fault(log)
    assert _mode_changes(log) <= 20
    assert _start_requests(log) <= 2


def test_mechanism_2_c0_synchronisation_overcomes_the_engine_drag() -> None:
    """Braking to a stop from a 50 km/h cruise: C0 had opened at a crawl (friction braking)
    and the high tier's C0 synchronisation by the P/M, proportional only, could not turn the
    engine against its drag: CLUTCH_C0_NO_LOCK."""
    log = run_trip(trip(CRUISE_50))
    _assert_no_false_fault(log)


def test_mechanism_3_no_cranking_against_the_coupled_bus() -> None:
    """Creeping at 5 km/h on 170 bar: the engine, off with C1 locked, was cranked while the
    launch control re-applied C0 (chatter at ~7 Hz): the starter drove the bus, the engine
    never fired, ENGINE_NO_FIRE. Now C0 stays open whenever the starter turns a coupled
    engine at a crawl."""
    log = run_trip(trip(CREEP_5), accumulator_pressure_pa=170e5)
    _assert_no_false_fault(log)
    cranking = log["command.engine_start_request"] & log["sensor.c1_locked"]
    assert not (log["command.c0_capacity_cmd"][cranking] > 0.0).any()


@pytest.mark.parametrize(("grade_pct", "pressure_bar"), [(8.0, 150.0), (8.0, None), (4.0, 150.0)])
def test_mechanism_5_hill_starts_do_not_roll_back(
    grade_pct: float, pressure_bar: float | None
) -> None:
    """Stops and starts on a grade: the standstill hold used to let go at the accelerator
    while the engine restarted with C0 open (on 8 % and 150 bar the bus then rolled back to
    -54 km/h in limp home). Now the hold stays until the drive torque takes over."""
    p0 = None if pressure_bar is None else pressure_bar * 1e5
    log = run_trip(trip(HILL, grade_pct=grade_pct), accumulator_pressure_pa=p0)
    _assert_no_false_fault(log)
    assert log["sensor.vehicle_speed_mps"].min() > -0.3 / 3.6  # no more than a creak back


@pytest.mark.slow
@pytest.mark.shared
def test_mechanism_5_manhattan_on_a_4_percent_grade_never_rolls_back() -> None:
    """The issue's case: Manhattan on +4 % rolled back in 74 ticks at a7091dd (hops that come
    to rest with the accelerator pressed while the engine restarts with C0 open)."""
    import math

    from bench_helpers import shared_cycle

    from bench.cycles import cycle_from_arrays, resolve_cycle

    c = resolve_cycle(str(shared_cycle("manhattan")), warn=False)
    grade = np.full(c.time_s.shape, math.atan(0.04))
    log = run_trip(cycle_from_arrays("manhattan+4%", c.time_s, c.speed_mps, grade))
    _assert_no_false_fault(log)
    assert int((log["sensor.vehicle_speed_mps"] < -0.05 / 3.6).sum()) == 0


def _stalls(log) -> int:  # type: ignore[no-untyped-def]
    """Engine stops while its fuel is still enabled."""
    running = log["sensor.engine_running"].astype(int)
    fuel = log["command.fuel_enable"].astype(int)
    return int(np.count_nonzero((np.diff(running) < 0) & (fuel[1:] > 0)))


def test_a_crush_loaded_launch_at_full_pedal_does_not_stall_the_engine() -> None:
    """Hops with full stops, crush load, low accumulator (the campaign's trip 0012): the C0
    slip asked more torque than the engine had at idle and lugged it to a stall on every
    launch (19 stalls). Now the slip torque stays within what the engine can give."""
    # the first hops of that trip (corner points, km/h)
    hops = [(0.0, 0.0), (8.8, 0.0), (13.5, 16.1), (17.8, 16.1), (21.2, 0.0), (25.9, 0.0),
            (33.3, 24.1), (35.5, 24.1), (42.8, 0.0), (46.1, 0.0), (54.2, 28.1), (56.7, 28.1),
            (64.0, 0.0), (70.0, 0.0)]  # fmt: skip
    log = run_trip(
        trip(hops), vehicle_overrides={"passenger_mass_kg": 5150.0}, accumulator_pressure_pa=147e5
    )
    _assert_no_false_fault(log)
    assert _stalls(log) == 0
