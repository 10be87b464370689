"""bench.regen_ceiling: the closed-form P/M inversion against the plant's unit, and the ceilings
against what the closed loop actually recovered."""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np
import pytest

from bench import cycles
from bench import simulate as sim
from bench.metrics import braking_ticks
from bench.regen_ceiling import (
    RegenCeilings,
    _power_tables,
    pumping_power_w,
    regen_ceilings,
    room_j,
)
from plant.params import VehicleParams, load_vehicle
from plant.pump_motor import PumpMotorConst, displacement_limit, torque_and_flow

PARAMS = load_vehicle()
PM = PumpMotorConst.from_params(PARAMS.pump_motor)
P_RES = PARAMS.accumulator.reservoir_pa


@pytest.mark.parametrize(
    ("x", "w", "dp"),
    list(
        itertools.product([-1.0, -0.6, -0.25, -0.05], [0.5, 20.0, 150.0, 290.0], [5e6, 2e7, 3.2e7])
    ),
)
def test_pumping_power_is_the_plant_units_power_at_that_torque(
    x: float, w: float, dp: float
) -> None:
    """Asking for the torque the plant's unit takes at displacement x gives that unit's p Q_in."""
    xmax = displacement_limit(PM, w)
    x = max(x, -xmax)
    t, q = torque_and_flow(PM, x, w, dp)
    p = dp + P_RES
    got = pumping_power_w(PM, np.array([-t]), np.array([w]), np.array([p]), P_RES)[0]
    assert got == pytest.approx(max(-q * p, 0.0), rel=1e-9, abs=1e-6)


def test_more_torque_than_the_unit_takes_is_cut_at_full_displacement() -> None:
    w, dp = 120.0, 2.5e7
    t, q = torque_and_flow(PM, -1.0, w, dp)
    p = dp + P_RES
    got = pumping_power_w(PM, np.array([10.0 * -t]), np.array([w]), np.array([p]), P_RES)[0]
    assert got == pytest.approx(-q * p, rel=1e-12)


def test_no_pumping_for_less_torque_than_the_units_own_friction_or_without_pressure() -> None:
    w, dp = 120.0, 2.5e7
    friction = PM.k_visc * w + PM.k_coul * dp
    got = pumping_power_w(
        PM,
        np.array([0.5 * friction, 500.0]),
        np.array([w, w]),
        np.array([dp + P_RES, P_RES]),
        P_RES,
    )
    assert got.tolist() == [0.0, 0.0]


@cache
def _short_cbd_run() -> sim.RunOutcome:
    c = cycles.cbd_cycle()
    keep = c.time_s <= 120.0  # three micro-trips
    short = cycles.cycle_from_arrays("cbd-3", c.time_s[keep], c.speed_mps[keep])
    setup = sim.prepare(short, calibration="baseline", baseline=False)
    return sim.run_one(setup, setup.calibration, "hybrid", "baseline")


@cache
def _gentle_stop_run() -> sim.RunOutcome:
    """Launch to 35 km/h, cruise, and a 0.65 m/s^2 stop: braking the P/M takes whole."""
    t = np.array([0.0, 7.0, 22.0, 40.0, 55.0, 62.0])
    v = np.array([0.0, 0.0, 35.0, 35.0, 0.0, 0.0]) / 3.6
    setup = sim.prepare(
        cycles.cycle_from_arrays("stop", t, v), calibration="baseline", baseline=False
    )
    return sim.run_one(setup, setup.calibration, "hybrid", "baseline")


def _ceilings(params: VehicleParams = PARAMS) -> RegenCeilings:
    run = _short_cbd_run()
    m = run.metrics
    return regen_ceilings(run.loop.log, params, m.braking_energy_wheel_mj, m.regen_recovery_pct)


def test_the_ceilings_bound_what_the_closed_loop_recovered() -> None:
    r = _ceilings()
    assert r.events >= 3
    assert 0.0 < r.simulated_pct <= r.per_tick_pct < 100.0
    assert r.run_gear_pct <= r.per_tick_pct
    assert r.per_event_pct <= r.per_tick_pct + 1e-9


def test_a_stronger_breakaway_torque_never_lowers_the_ceilings() -> None:
    """The C1-open configuration reacts up to beta x breakaway on the ring: more of it can only
    let more braking through the P/M."""
    strong = PARAMS.model_copy(
        update={"engine": PARAMS.engine.model_copy(update={"breakaway_torque_nm": 600.0})}
    )
    base, more = _ceilings(), _ceilings(strong)
    assert more.per_tick_pct >= base.per_tick_pct
    assert more.per_event_pct >= base.per_event_pct
    assert more.per_tick_pct > base.per_tick_pct  # it binds on this cycle's braking


def test_accumulator_room_shrinks_with_pressure_and_grows_with_slower_filling() -> None:
    """Work to reach p_max: none from p_max, less from higher pressure, and more when the fill
    is slow enough for the gas to lose heat to the wall (tau 40 s) on the way."""
    p_max = PARAMS.accumulator.p_max_pa
    assert room_j(PARAMS, p_max, 300.0, 10.0) == 0.0
    rooms = [room_j(PARAMS, p, 300.0, 10.0) for p in (150e5, 200e5, 250e5, 300e5)]
    assert all(a > b > 0.0 for a, b in itertools.pairwise(rooms))
    assert room_j(PARAMS, 200e5, 300.0, 60.0) > room_j(PARAMS, 200e5, 300.0, 1.0)


def test_where_the_run_brakes_as_the_locked_configuration_assumes_both_agree() -> None:
    """On high-tier ticks with no friction braking, the P/M neither saturated nor moving fast,
    the ceiling's C1-locked power in the run's gear is what the plant's accumulator received:
    the same physics (driveline, coupler inertia, drag, auxiliaries, P/M losses) both ways."""
    run = _gentle_stop_run()
    log = run.loop.log
    braking = braking_ticks(log)
    braking[-1] = False
    ticks = np.flatnonzero(braking)
    locked, _, _ = _power_tables(log, PARAMS, ticks)
    high = [k for k, n in log.channels["diag.mode"].value_names.items() if n == "BRAKING_HIGH"]
    x = log["truth.pm_displacement_fraction"]
    dxdt = np.gradient(x, log.dt_s)[ticks]
    gear = log["sensor.gear"].astype(np.int64)[ticks]
    sel = (
        np.isin(log["diag.mode"].astype(np.int64)[ticks], high)
        & (log["truth.friction_brake_torque_nm"][ticks] <= 0.0)
        & (gear > 0)
        & (np.abs(x[ticks]) > 0.1)
        & (np.abs(x[ticks]) < 0.95)
        & (np.abs(dxdt) < 0.2)
    )
    assert sel.sum() >= 100
    ceiling_w = locked[np.flatnonzero(sel), gear[sel] - 1]
    plant_w = log["truth.accumulator_power_in_w"][ticks][sel]
    assert ceiling_w.sum() == pytest.approx(plant_w.sum(), rel=0.02)
