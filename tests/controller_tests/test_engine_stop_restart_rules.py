"""The rules that keep the engine from stopping only to be restarted a moment later (issue 12,
the campaign's engine-starts property; docs/campaign.md, Findings), each held to the tick:

| rule | where | campaign trip |
|---|---|---|
| overrun fuel hold: a running engine stays fuelled (zero throttle) for ``overrun_fuel_hold_s`` of braking, above ``overrun_fuel_min_speed_rpm`` | ``controller.fuel_hold.OverrunHold`` | 0058 |
| no hydraulic-drive entry from a C0 launch (C0 slipping) | ``guards.c0_locked`` on ``engine_to_hydraulic`` | 0224 |
| braking hands a still-running engine to engine drive, not to hydraulic drive | ``guards.engine_not_running`` on ``brake_released_hydraulic`` | 0404 |
| a started engine runs ``engine_min_run_s`` before engine drive stops it for hydraulic drive | ``guards.engine_ran_long_enough`` on ``engine_to_hydraulic`` | 0325, 0404 |
| engine drive stops the engine for hydraulic drive only when the accumulator carries the present power for ``takeover_min_stretch_s`` | ``guards.hydraulic_stretch_worth_a_stop`` on ``engine_to_hydraulic`` | 0312, 0404 |
| no hydraulic launch from rest that hydraulic drive would end at once | ``guards.hydraulic_drive_can_carry`` on ``hydraulic_launch`` | 0413, 0222 |
"""

from __future__ import annotations

import dataclasses

import pytest

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.fuel_hold import OverrunHold
from controller.machine import guard_table
from controller.modes import Mode
from controller.signals import SensorFrame

CAL = CompiledCalibration.from_calibration(load_calibration("baseline"))
RPM = 3.141592653589793 / 30.0
KMH = 1.0 / 3.6

# engine drive at 20 km/h in 2nd, engine running and coupled (C0, C1 locked), charged accumulator
# (230 bar: enough for the pedal's power for takeover_min_stretch_s)
W_20_2ND = 20.0 * KMH / CAL.wheel_radius_m * CAL.overall_ratio(2)
DRIVING = SensorFrame(
    accel_pedal=0.2,
    brake_pedal=0.0,
    vehicle_speed_mps=20.0 * KMH,
    engine_speed_radps=W_20_2ND,
    pm_speed_radps=0.0,
    ring_speed_radps=W_20_2ND,
    carrier_speed_radps=W_20_2ND,
    accumulator_pressure_pa=CAL.p_launch_pa + 60e5,
    accumulator_gas_temperature_k=300.0,
    c0_pressure_pa=20e5,
    c1_pressure_pa=20e5,
    c2_pressure_pa=0.0,
    c0_locked=True,
    c1_locked=True,
    c2_locked=False,
    engine_running=True,
    gear=2,
    key_on=True,
)


def test_the_calibration_sets_the_rules() -> None:
    """The baseline has them on (a test below would pass vacuously at 0 ticks)."""
    assert CAL.overrun_hold_ticks == 200  # 2.0 s at 10 ms
    assert CAL.overrun_min_radps == pytest.approx(800.0 * RPM)
    assert CAL.engine_min_run_ticks == 500  # 5.0 s
    assert CAL.takeover_min_stretch_s == 4.0


# --- overrun fuel hold ---------------------------------------------------------------------------


def _braking(w_rpm: float = 1500.0, running: bool = True) -> SensorFrame:
    return dataclasses.replace(
        DRIVING, accel_pedal=0.0, brake_pedal=0.1, engine_speed_radps=w_rpm * RPM,
        engine_running=running,
    )  # fmt: skip


def test_overrun_hold_lasts_its_ticks_from_the_first_tick_of_braking() -> None:
    hold = OverrunHold()
    f = _braking()
    n = CAL.overrun_hold_ticks
    held = [hold.step(True, True, f, CAL) for _ in range(n + 5)]
    assert all(held[:n])  # ticks 0 .. n-1 of braking
    assert not any(held[n:])  # the fuel is cut on tick n, and stays cut


def test_overrun_hold_spans_tier_changes_and_friction_braking() -> None:
    """Braking begins in friction braking (its law keeps a running engine fuelled itself), the
    regeneration tiers follow: the hold counts from the start of braking, not of the tier."""
    hold = OverrunHold()
    f = _braking()
    n = CAL.overrun_hold_ticks
    assert not any(hold.step(True, False, f, CAL) for _ in range(50))
    held = [hold.step(True, True, f, CAL) for _ in range(n)]
    assert all(held[: n - 50]) and not any(held[n - 50 :])


def test_overrun_hold_starts_afresh_after_braking() -> None:
    hold = OverrunHold()
    f = _braking()
    for _ in range(CAL.overrun_hold_ticks + 10):
        hold.step(True, True, f, CAL)
    assert not hold.step(True, True, f, CAL)
    assert not hold.step(False, False, f, CAL)  # driving again: nothing held
    assert hold.step(True, True, f, CAL)  # a new braking: held from its first tick


@pytest.mark.parametrize(
    ("w_rpm", "running", "held"),
    [(800.0, True, True), (799.0, True, False), (1500.0, False, False)],
)
def test_overrun_hold_only_for_a_running_engine_above_its_speed_floor(
    w_rpm: float, running: bool, held: bool
) -> None:
    """Near idle the governor would inject fuel and push against the braking; a stopped
    engine is not refuelled (that would be a start)."""
    assert OverrunHold().step(True, True, _braking(w_rpm, running), CAL) is held


# --- hydraulic drive entry from engine drive -------------------------------------------------------


def _row(trigger: str, mode: Mode) -> tuple[g.Guard, ...]:
    for conds, name, _dest in guard_table()[mode]:
        if name == trigger:
            return conds
    raise AssertionError(f"{trigger} is not a row of {mode.name}")


def _fires(f: SensorFrame, run_ticks: int = 10_000) -> bool:
    t = g.Timers()
    t.ticks_in_mode = 10_000
    t.engine_run_ticks = run_ticks
    return all(guard(f, CAL, t) for guard in _row("engine_to_hydraulic", Mode.ENGINE_DRIVE))


def test_engine_to_hydraulic_fires_in_gear_with_c0_locked() -> None:
    """The reference case of the ones below: every guard of the row holds."""
    assert _fires(DRIVING)


def test_no_hydraulic_drive_entry_from_a_c0_launch() -> None:
    """Creeping at 3 km/h in 1st on a C0 launch (engine at launch speed, C0 slipping)."""
    w_gbin = 3.0 * KMH / CAL.wheel_radius_m * CAL.overall_ratio(1)
    creep = dataclasses.replace(
        DRIVING, vehicle_speed_mps=3.0 * KMH, gear=1, accel_pedal=0.14, c0_locked=False,
        c0_pressure_pa=1e5, engine_speed_radps=CAL.launch_radps,
        carrier_speed_radps=CAL.launch_radps, ring_speed_radps=CAL.launch_radps,
    )  # fmt: skip
    assert abs(creep.carrier_speed_radps - w_gbin) > 50.0 * CAL.slip_tol_radps / 60.0
    assert not _fires(creep)
    assert _fires(dataclasses.replace(creep, c0_locked=True))


def test_braking_hands_a_running_engine_to_engine_drive_not_hydraulic_drive() -> None:
    """Brake released within the overrun hold (engine still running): engine drive, whose
    way to hydraulic drive checks the demand and the engine's run time; with the engine
    stopped, hydraulic drive as before."""
    released = dataclasses.replace(DRIVING, accel_pedal=0.0, c2_locked=True)
    t = g.Timers()
    t.ticks_in_mode = 10_000
    rows = [name for conds, name, _ in guard_table()[Mode.FRICTION_BRAKING]
            if all(guard(released, CAL, t) for guard in conds)]  # fmt: skip
    assert rows[0] == "brake_released_engine", rows
    stopped = dataclasses.replace(released, engine_running=False)
    rows = [name for conds, name, _ in guard_table()[Mode.FRICTION_BRAKING]
            if all(guard(stopped, CAL, t) for guard in conds)]  # fmt: skip
    assert rows[0] == "brake_released_hydraulic", rows


# The module docstring's table is wider than the line limit on purpose.
# ruff: noqa: E501


# --- stopping a running engine for hydraulic drive ---------------------------------------------


def test_engine_to_hydraulic_waits_for_the_engine_min_run_time() -> None:
    """0325, 0404: a dynamic start, the driver eases off 0.3-0.6 s later, and engine drive had
    stopped the engine again; now only once it has run engine_min_run_s."""
    n = CAL.engine_min_run_ticks
    assert not _fires(DRIVING, run_ticks=n - 1)
    assert _fires(DRIVING, run_ticks=n)


def test_the_engine_run_counter_counts_running_ticks_without_a_break() -> None:
    from controller import SupervisoryController

    ctl = SupervisoryController(load_calibration("baseline"))
    ctl.reset()
    for _ in range(3):
        ctl.step(DRIVING)
    assert ctl.timers.engine_run_ticks == 3
    ctl.step(dataclasses.replace(DRIVING, engine_running=False))
    assert ctl.timers.engine_run_ticks == 0
    ctl.step(DRIVING)
    assert ctl.timers.engine_run_ticks == 1


def _stretch(f: SensorFrame) -> bool:
    return g.hydraulic_stretch_worth_a_stop(f, CAL, g.Timers())


def test_hydraulic_stretch_needs_the_energy_for_the_present_power() -> None:
    """20 km/h in 2nd, 10 bar above the launch pressure: a light pedal may hand over, one that
    the accumulator carries for less than takeover_min_stretch_s may not; the same pedal with
    more pressure may; in neutral (mid-shift) the pedal's wheel power counts all the same."""
    light = dataclasses.replace(
        DRIVING, accel_pedal=0.05, accumulator_pressure_pa=CAL.p_launch_pa + 10e5
    )
    firm = dataclasses.replace(light, accel_pedal=0.3)
    assert _stretch(light) and not _stretch(firm)
    assert g.hydraulic_demand_ok(firm, CAL, g.Timers())  # the demand line alone would let it
    assert _stretch(dataclasses.replace(firm, accumulator_pressure_pa=CAL.p_max_pa))
    assert not _stretch(dataclasses.replace(firm, gear=0))
    assert not _stretch(dataclasses.replace(light, accumulator_pressure_pa=CAL.p_launch_exit_pa))
    assert _stretch(firm) is False and g.hydraulic_stretch_worth_a_stop(
        firm, dataclasses.replace(CAL, takeover_min_stretch_s=0.0), g.Timers()
    )


def test_no_hydraulic_launch_that_hydraulic_drive_would_end_at_once() -> None:
    """0413, 0222: crush load on +7.5 %, 180 bar, pedal floored at rest: the launch could not
    hold the bus, fell back to standstill and launched again every 0.3 s, rolling back."""
    rest = dataclasses.replace(
        DRIVING, vehicle_speed_mps=0.0, gear=1, engine_running=False, engine_speed_radps=0.0,
        carrier_speed_radps=0.0, ring_speed_radps=0.0, accumulator_pressure_pa=180e5,
    )  # fmt: skip
    t = g.Timers()
    t.ticks_in_mode = 10_000
    rows = guard_table()[Mode.STANDSTILL]

    def first(f: SensorFrame) -> str:
        return next(name for conds, name, _ in rows if all(gd(f, CAL, t) for gd in conds))

    assert first(dataclasses.replace(rest, accel_pedal=0.4)) == "hydraulic_launch"
    floored = dataclasses.replace(rest, accel_pedal=1.0)
    assert g.hydraulic_drive_should_end(floored, CAL, t)
    assert first(floored) != "hydraulic_launch"
