"""The DP optimum (bench.optimum): its component laws against the plant's, its closed-form
limits, grid convergence, monotonicity, the bound on the rule-based run, and ``hhb optimum``'s
refusals. Short cycles here; the full reference cycles in benchmarks/optimum_gap.py."""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bench.cli import optimum as optimum_cli
from bench.cycles import cbd_cycle, cycle_from_arrays, cycle_head, resample
from bench.optimum.dp import DpOptions, Optimiser, OptimumError, solve
from bench.optimum.model import QuasiStaticPlant
from bench.optimum.run import check_dt, rule_based_run
from plant.engine import build_engine
from plant.losses import losses_off
from plant.params import RPM_TO_RADPS, VehicleParams, load_vehicle
from plant.pump_motor import PumpMotorConst, torque_and_flow

DT = 0.5


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    return load_vehicle()


@pytest.fixture(scope="module")
def short_cbd():  # type: ignore[no-untyped-def]
    """Three CBD micro-trips (120 s): launch, cruise, braking, standstill."""
    return cycle_head(cbd_cycle(), 120.0)


def dp(params: VehicleParams, cycle, **options):  # type: ignore[no-untyped-def]
    tr = resample(cycle, DT)
    opt = Optimiser(params, tr.speed_mps, tr.grade_rad, DT, DpOptions(**options))
    return solve(opt, cycle.name), opt


def with_gas_volume(p: VehicleParams, volume_m3: float) -> VehicleParams:
    # model_copy skips validation: a vanishing volume is the closed-form limit, not a real part
    return p.model_copy(
        update={"accumulator": p.accumulator.model_copy(update={"gas_volume_m3": volume_m3})}
    )


# ------------------------------------------------------------------ component laws


def test_engine_tables_reproduce_the_plant_engine(params: VehicleParams) -> None:
    q = QuasiStaticPlant(params)
    engine = build_engine(params.engine, params.base_dir)
    rng = np.random.default_rng(1)
    w = rng.uniform(q.w_idle, q.w_engine_max, 300)
    t = np.array([rng.uniform(0.0, engine.wot_torque_nm(float(x))) for x in w])
    table = q.tables.fuel_gps(w[:, None], t[:, None])[:, 0]
    exact = np.array([engine.fuel_rate_gps(float(a), float(b)) for a, b in zip(w, t, strict=True)])
    assert np.max(np.abs(table - exact) / np.maximum(exact, 0.1)) < 2e-3
    # fuel cut at and below the drag curve
    drag = np.array([engine.drag_torque_nm(float(x)) for x in w])
    assert np.all(q.tables.fuel_gps(w[:, None], drag[:, None] - 1.0) == 0.0)


def test_pump_motor_laws_are_the_plant_laws(params: VehicleParams) -> None:
    """Without the line drop the vectorised forward law is plant.pump_motor's, and the inverse
    returns the displacement that gives the wanted torque (with the line drop too)."""
    q0 = QuasiStaticPlant(losses_off(params))
    c = PumpMotorConst.from_params(params.pump_motor)
    rng = np.random.default_rng(2)
    x = rng.uniform(-1.0, 1.0, 200)
    w = rng.uniform(-150.0, 250.0, 200)
    dp = rng.uniform(13e6, 33e6, 200)
    t, qf = q0.pm_forward(x, w, dp)
    ref = np.array([torque_and_flow(c, *a) for a in zip(x, w, dp, strict=True)])
    np.testing.assert_allclose(t, ref[:, 0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(qf, ref[:, 1], rtol=1e-12, atol=1e-15)
    q = QuasiStaticPlant(params)
    for plant in (q0, q):
        sel = np.abs(x) > 0.05
        t_w, _ = plant.pm_forward(x[sel], w[sel], dp[sel])
        x_back, ok = plant.pm_inverse(t_w, w[sel], dp[sel])
        assert ok.all()
        t_back, _ = plant.pm_forward(x_back, w[sel], dp[sel])
        # exact without the line drop; within the fixed point's error with it
        assert np.max(np.abs(t_back - t_w) / (np.abs(t_w) + 10.0)) < 2e-4


def test_isotherm_and_grid_bounds(params: VehicleParams) -> None:
    q = QuasiStaticPlant(params)
    for p in (14e6, 20e6, 34e6):
        assert q.pressure_at(q.volume_at(p)) == pytest.approx(p, rel=1e-9)
    # real gas: less volume change than the ideal isotherm over the working range
    ideal_ratio = 34.0 / 14.0
    assert q.v_at_pmin / q.v_at_pmax < ideal_ratio
    tr = resample(cycle_head(cbd_cycle(), 20.0), DT)
    opt = Optimiser(params, tr.speed_mps, tr.grade_rad, DT, DpOptions())
    assert opt.v_grid[0] >= q.v_at_pmax - 1e-12 and opt.v_grid[-1] <= q.v_at_pmin + 1e-12
    assert np.min(np.abs(opt.v_grid - opt.v0)) < 1e-12  # the initial state is a node


# ------------------------------------------------------------------ closed-form limits


def _engine_only_costs(params: VehicleParams, cycle) -> tuple[np.ndarray, np.ndarray, float]:  # type: ignore[no-untyped-def]
    """Per step: the engine-on fuel in the best gear and the engine-off store cost (inf where
    the bus cannot be driven with the engine off), from the physics written out again here:
    road load, driveline efficiency by power direction, spin drag, launch slip at idle, the
    belt-driven auxiliaries, the store's price. Also the restart fuel."""
    v, d, e, a, lo = (
        params.vehicle,
        params.driveline,
        params.engine,
        params.auxiliaries,
        params.losses,
    )
    engine = build_engine(e, params.base_dir)
    tr = resample(cycle, DT)
    r = v.tyre_radius_m
    m = v.test_mass_kg
    i0 = d.final_drive_ratio
    j_veh = m * r * r + v.wheel_inertia_kgm2 + d.propshaft_inertia_kgm2 * i0 * i0
    pl = params.planetary
    j_carrier = (
        pl.carrier_inertia_kgm2 + pl.planet_count * pl.planet_mass_kg * pl.planet_radius_m**2
    )
    j_locked = j_carrier + e.inertia_kgm2 + pl.sun_inertia_kgm2 + pl.ring_inertia_kgm2
    j_locked += params.pump_motor.inertia_kgm2
    eta = d.gearbox_efficiency * d.final_drive_efficiency
    w_idle = e.idle_speed_rpm * RPM_TO_RADPS
    w_max = e.max_speed_rpm * RPM_TO_RADPS
    w_ref = lo.spin_reference_speed_rpm * RPM_TO_RADPS
    p_aux = a.engine_driven_power_w + a.electric_pneumatic_power_w
    store_price = e.min_bsfc_gpkwh / 3.6e6 / (a.charge_efficiency * a.discharge_efficiency)
    on, off = [], []
    for k in range(tr.n_ticks - 1):
        v0, v1 = tr.speed_mps[k], tr.speed_mps[k + 1]
        vm = 0.5 * (v0 + v1)
        acc = (v1 - v0) / DT
        f = 0.5 * v.air_density_kgpm3 * v.drag_coefficient * v.frontal_area_m2 * vm * vm
        if vm > 1e-6:
            f += m * v.gravity_mps2 * v.rolling_resistance_coefficient
        t_w = f * r + j_veh * acc / r
        off.append(a.electric_pneumatic_power_w * DT * store_price if t_w <= 0.0 else math.inf)
        if vm <= 1e-9:
            on.append(engine.fuel_rate_gps(w_idle, p_aux / w_idle) * DT)
            off[-1] = a.electric_pneumatic_power_w * DT * store_price
            continue
        best = math.inf
        for g in d.gear_ratios:
            i = g * i0
            ww = vm / r
            t = (
                t_w
                + (
                    lo.gearbox_spin_torque_nm / w_ref * i * i
                    + lo.final_drive_spin_torque_nm / w_ref * i0 * i0
                )
                * ww
            )
            t_c = t / (i * eta) if t >= 0.0 else t * eta / i
            w_c = ww * i
            if w_c > w_max:
                continue
            if w_c < w_idle:
                w_e, t_e = w_idle, max(t_c + j_carrier * acc / r * i, 0.0) + p_aux / w_idle
            else:
                w_e, t_e = w_c, t_c + j_locked * acc / r * i + p_aux / w_c
            if t_e > engine.wot_torque_nm(w_e):
                continue
            t_e = max(t_e, engine.drag_torque_nm(w_e))
            best = min(best, engine.fuel_rate_gps(w_e, t_e) * DT)
        on.append(best)
    return np.array(on), np.array(off), lo.restart_fuel_g


def test_hydraulics_disabled_is_the_quasi_static_conventional_bus(
    params: VehicleParams, short_cbd
) -> None:  # type: ignore[no-untyped-def]
    on, _, _ = _engine_only_costs(params, short_cbd)
    result, _ = dp(params, short_cbd, hydraulics=False, engine_stop=False)
    assert result.fuel_g == pytest.approx(float(on.sum()), rel=1e-6)
    assert result.aux_store_correction_g == 0.0
    assert set(result.trajectory.config) <= {"engine", "standstill_idle"}


def test_zero_volume_accumulator_is_the_start_stop_conventional_bus(
    params: VehicleParams, short_cbd
) -> None:  # type: ignore[no-untyped-def]
    """A vanishing gas volume leaves the P/M nothing to do: the DP is then the best engine
    on/off schedule of the conventional bus, found here by an independent two-state recursion."""
    on, off, restart = _engine_only_costs(params, short_cbd)
    j_off = j_on = 0.0
    for k in range(on.size - 1, -1, -1):
        j_off, j_on = (
            min(off[k] + j_off, on[k] + j_on + restart),
            min(off[k] + j_off, on[k] + j_on),
        )
    result, _ = dp(with_gas_volume(params, 1e-7), short_cbd)
    assert result.objective_g == pytest.approx(j_off, rel=1e-6)
    assert set(result.trajectory.config) <= {
        "engine",
        "standstill_idle",
        "standstill_off",
        "friction",
    }
    # and it is cheaper than the conventional bus, dearer than the hybrid
    hybrid, _ = dp(params, short_cbd)
    assert hybrid.objective_g < j_off < float(on.sum())


# ------------------------------------------------------------------ convergence, monotonicity


def test_grid_convergence_halving_the_default_grid(params: VehicleParams, short_cbd) -> None:  # type: ignore[no-untyped-def]
    full, _ = dp(params, short_cbd)
    half, _ = dp(params, short_cbd, grid=(full.options.grid + 1) // 2)
    assert abs(half.objective_g / full.objective_g - 1.0) < 0.005


def test_larger_accumulator_never_costs_fuel(params: VehicleParams, short_cbd) -> None:  # type: ignore[no-untyped-def]
    fuels = [dp(with_gas_volume(params, v), short_cbd)[0].objective_g for v in (0.05, 0.1, 0.2)]
    # the grid's resolution (convergence above) is the tolerance
    assert all(b <= a * 1.001 for a, b in itertools.pairwise(fuels))
    assert fuels[-1] < fuels[0]


def test_schedule_respects_the_limits_and_ends_charge_sustaining(
    params: VehicleParams, short_cbd
) -> None:  # type: ignore[no-untyped-def]
    result, opt = dp(params, short_cbd)
    tr = result.trajectory
    q = opt.plant
    assert np.all(tr.pressure_pa <= params.accumulator.p_max_pa * 1.001)
    assert np.all(tr.pressure_pa >= params.accumulator.p_min_pa * 0.999)
    assert result.v_end_m3 <= result.v_start_m3 + 1e-9  # at least as charged as at the start
    assert result.accumulator_correction_g <= 1e-9
    on = tr.engine_on
    for w, t in zip(tr.engine_speed_radps[on], tr.engine_torque_nm[on], strict=True):
        assert q.w_idle - 1e-9 <= w <= q.w_engine_max
        assert t <= q.wot_nm(float(w)) + 1e-6
    assert np.all(np.abs(tr.pm_speed_radps) <= 1.1 * q.pm.max_speed_radps)
    # the schedule's fuel adds up to the recursion's value within the grid's interpolation
    # error (the forward pass re-optimises at the exact state: never above it)
    spent = result.fuel_g + result.aux_store_correction_g
    assert result.objective_g * 0.995 < spent <= result.objective_g * (1 + 1e-9)


def test_dp_is_below_the_rule_based_run(params: VehicleParams, short_cbd) -> None:  # type: ignore[no-untyped-def]
    result, _ = dp(params, short_cbd)
    rb, _ = rule_based_run(short_cbd, "baseline", "zk6126hg")
    rho = params.engine.fuel_density_g_per_l
    dp_l100 = result.fuel_g_corrected / rho * 100.0 / result.distance_km
    assert dp_l100 < rb["fuel_l_per_100km_corrected"]


# ------------------------------------------------------------------ refusals


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hhb")
    sub = parser.add_subparsers(dest="command", required=True)
    optimum_cli.add_commands(sub)
    args = parser.parse_args(["optimum", *argv])
    code: int = args.handler(args)
    return code


def _csv(path: Path, t: list[float], kmh: list[float]) -> Path:
    rows = "\n".join(f"{a},{b}" for a, b in zip(t, kmh, strict=True))
    path.write_text(f"time_s,speed_kmh\n{rows}\n", encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--grid", "5"], "--grid 5: too coarse"),
        (["--dt-s", "0.3"], "--dt-s 0.3: the cycle"),
        (["--dt-s", "0"], "--dt-s 0: allowed"),
        (["--vehicle", "nosuch"], "nosuch"),
    ],
)
def test_malformed_arguments_refused_and_nothing_written(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cycle = _csv(tmp_path / "trip.csv", [0, 1, 2, 3, 4, 5, 6], [0, 5, 10, 15, 10, 5, 0])
    before = sorted(p.name for p in tmp_path.iterdir())
    code = run_cli(["--cycle", str(cycle), "--out", str(tmp_path / "out"), *argv])
    assert code == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_cycle_the_engine_cannot_follow_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 0 -> 60 km/h in 2 s: 8.3 m/s^2, about 1.7 MW at the wheels at the end
    cycle = _csv(tmp_path / "rocket.csv", [0, 1, 2, 3, 4], [0, 30, 60, 60, 60])
    code = run_cli(["--cycle", str(cycle), "--out", str(tmp_path / "out"), "--no-rule-based"])
    assert code == 2
    err = capsys.readouterr().err
    assert "cannot be followed: at t = " in err
    assert "allowed 5 %" in err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rocket.csv"]


def test_step_on_the_cycle_samples() -> None:
    t = np.arange(0.0, 11.0)
    c = cycle_from_arrays("one-second", t, np.minimum(t, 5.0), source="test")
    for ok in (0.25, 0.5, 1.0, 2.0):
        check_dt(c, ok)
    for bad in (0.3, 1.5, 0.7):
        with pytest.raises(OptimumError, match="whole multiple or a whole fraction"):
            check_dt(c, bad)
    check_dt(cbd_cycle(), 0.3)  # breakpoints, no sample step


def test_optimum_json_fields(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cycle = _csv(
        tmp_path / "trip.csv",
        list(range(0, 41)),
        [0.0] * 3
        + [3.0 * k for k in range(1, 11)]
        + [30.0] * 12
        + [30.0 - 2.0 * k for k in range(1, 16)]
        + [0.0],
    )
    out = tmp_path / "out"
    assert run_cli(["--cycle", str(cycle), "--out", str(out), "--grid", "51"]) == 0
    s = json.loads((out / "optimum.json").read_text(encoding="utf-8"))
    for key in ("fuel_l_per_100km", "fuel_g", "end_state", "run_time_s", "trajectories"):
        assert key in s
    tr = s["trajectories"]
    n = len(tr["time_s"])
    assert n == 80
    for key in (
        "mode",
        "gear",
        "pm_torque_nm",
        "engine_speed_radps",
        "engine_torque_nm",
        "accumulator_pressure_pa",
    ):
        assert len(tr[key]) == n
    assert s["end_state"]["accumulator_pressure_pa"] >= s["end_state"][
        "accumulator_pressure_start_pa"
    ] * (1 - 1e-9)
    assert s["fuel_l_per_100km"] < s["rule_based"]["fuel_l_per_100km_corrected"]
    assert "DP" in capsys.readouterr().out


def test_follower_replays_the_schedule_in_the_closed_loop(params: VehicleParams, short_cbd) -> None:  # type: ignore[no-untyped-def]
    """The DP's schedule through the real plant and driver: the trace is held, the engine is
    started about as often as the schedule says, and the closed loop cannot beat the bound."""
    from bench.optimum.follower import replay

    result, _ = dp(params, short_cbd)
    m, log = replay(result, short_cbd)
    assert m["trace_rms_kmh"] < 2.0
    assert abs(m["engine_starts"] - result.restarts) <= 2
    rho = params.engine.fuel_density_g_per_l
    dp_l100 = result.fuel_g_corrected / rho * 100.0 / result.distance_km
    assert m["fuel_l_per_100km_corrected"] > dp_l100
    # the follower drove the DP's configurations: hydraulic drive with the engine at rest
    held = np.asarray(log["sensor.c1_locked"]) == 0
    assert held.mean() > 0.05
