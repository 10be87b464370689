"""Engine: parametric model, map loader, acceptance 6 (Cat 3126E), start / stall / governor."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from plant_helpers import CAT_DIR, CAT_FUEL, CAT_WOT, cat_map_vehicle_file, run, vehicle_with

from plant import Plant, PlantInputs, load_vehicle
from plant.engine import EngineMapError, MapEngine, ParametricEngine, load_engine_map
from plant.params import RPM_TO_RADPS

needs_shared = pytest.mark.skipif(
    not (CAT_WOT.is_file() and CAT_FUEL.is_file()),
    reason=f"reference engine map not found in {CAT_DIR} (../shared is absent)",
)


def _bsfc(engine: ParametricEngine | MapEngine, rpm: float, t: float) -> float:
    w = rpm * RPM_TO_RADPS
    return engine.fuel_rate_gps(w, t) / (t * w) * 3.6e6


def test_parametric_default_meets_its_specification() -> None:
    p = vehicle_with().engine
    e = ParametricEngine.from_params(p)
    rpm = np.linspace(p.idle_speed_rpm, p.max_speed_rpm, 1801)
    w = rpm * RPM_TO_RADPS
    t = np.array([e.wot_torque_nm(x) for x in w])
    power = t * w
    assert t.max() == pytest.approx(p.peak_torque_nm, rel=1e-9)
    assert e.wot_torque_nm(p.peak_torque_speed_rpm * RPM_TO_RADPS) == pytest.approx(1020.0)
    assert power.max() == pytest.approx(p.rated_power_w, rel=2e-3)
    assert rpm[int(np.argmax(power))] == pytest.approx(p.rated_speed_rpm, abs=20.0)
    assert e.wot_torque_nm(p.max_speed_rpm * RPM_TO_RADPS) == 0.0
    # Motoring drag -(60 + 0.05 rpm), fuel cut at and below it.
    assert e.drag_torque_nm(2000 * RPM_TO_RADPS) == pytest.approx(-160.0)
    assert e.fuel_rate_gps(150.0, e.drag_torque_nm(150.0)) == 0.0
    # Best BSFC over the WOT-bounded map is the specified 200 g/kWh, at high load.
    best = min(
        _bsfc(e, r, tq)
        for r in rpm[::20]
        for tq in np.linspace(0.25, 1.0, 16) * e.wot_torque_nm(r * RPM_TO_RADPS)
        if tq > 0.0
    )
    assert best == pytest.approx(p.min_bsfc_gpkwh, rel=0.02)
    # BSFC rises at part load (Willans line with friction).
    assert _bsfc(e, 1500, 250.0) > 1.15 * _bsfc(e, 1500, 1000.0)


@pytest.mark.shared
@needs_shared
def test_parametric_model_reproduces_cat_3126e_map() -> None:
    """Acceptance 6: from 205.7 kW @ 2180, 1085 Nm @ 1440, 203 g/kWh -> BSFC within 8 % median,
    15 % at the 90th percentile, over the map points above 25 % of WOT torque."""
    e = ParametricEngine.from_published(
        rated_power_w=205.7e3,
        rated_speed_rpm=2180.0,
        peak_torque_nm=1085.0,
        peak_torque_speed_rpm=1440.0,
        min_bsfc_gpkwh=203.0,
    )
    with CAT_WOT.open(newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    wot_rpm = [float(r[0]) for r in rows]
    wot_nm = [float(r[1]) for r in rows]
    with CAT_FUEL.open(newline="") as fh:
        table = list(csv.reader(fh))
    torques = [float(x) for x in table[0][1:]]
    errors = []
    for row in table[1:]:
        rpm = float(row[0])
        t_wot = float(np.interp(rpm, wot_rpm, wot_nm))
        for tq, fuel in zip(torques, (float(x) for x in row[1:]), strict=True):
            if 0.25 * t_wot < tq <= t_wot:
                w = rpm * RPM_TO_RADPS
                errors.append(abs(e.fuel_rate_gps(w, tq) / fuel - 1.0))
    assert len(errors) > 1000
    assert float(np.median(errors)) <= 0.08
    assert float(np.percentile(errors, 90)) <= 0.15


@pytest.mark.shared
@needs_shared
def test_cat_map_loads_and_reproduces_its_nodes() -> None:
    e = load_engine_map(CAT_WOT, CAT_FUEL)
    with CAT_FUEL.open(newline="") as fh:
        table = list(csv.reader(fh))
    torques = [float(x) for x in table[0][1:]]
    for row in table[1::17]:
        rpm = float(row[0])
        for j in range(5, len(torques), 11):
            expected = float(row[j + 1])
            assert e.fuel_rate_gps(rpm * RPM_TO_RADPS, torques[j]) == pytest.approx(
                expected, rel=2e-3, abs=1e-3
            )
    assert e.wot_torque_nm(1440.0 * RPM_TO_RADPS) == pytest.approx(1085.0, rel=0.01)
    assert e.drag_torque_nm(2000.0 * RPM_TO_RADPS) < 0.0


@pytest.mark.shared
@needs_shared
def test_map_engine_selected_from_parameter_file(tmp_path: Path) -> None:
    plant = Plant(load_vehicle(cat_map_vehicle_file(tmp_path)))
    assert isinstance(plant.engine, MapEngine)
    plant.reset(engine_running=True)
    m = run(plant, PlantInputs(fuel_enable=True), 2.0)
    assert m.engine_running
    assert plant.truth().engine_fuel_rate_gps > 0.0


def _write_map(tmp_path: Path, fuel_rows: list[str], wot_rows: list[str]) -> tuple[Path, Path]:
    wot = tmp_path / "wot.csv"
    wot.write_text(
        "speed_rpm,max_torque_Nm,closed_throttle_torque_Nm\n" + "\n".join(wot_rows) + "\n",
        encoding="utf-8",
    )
    fuel = tmp_path / "fuel.csv"
    fuel.write_text("\n".join(fuel_rows) + "\n", encoding="utf-8")
    return wot, fuel


def test_map_loader_on_a_synthetic_map(tmp_path: Path) -> None:
    # Non-uniform grids, a bilinear field: the uniform resampling must reproduce it exactly.
    speeds = [600.0, 1000.0, 1300.0, 2400.0]
    torques = [10.0, 300.0, 1000.0]
    fuel_rows = ["speed_rpm\\torque_Nm," + ",".join(str(t) for t in torques)]
    for s in speeds:
        fuel_rows.append(f"{s}," + ",".join(str(1e-4 * s + 5e-3 * t) for t in torques))
    wot_rows = ["600,700,-80", "1500,1000,-130", "2400,600,-200"]
    e = load_engine_map(*_write_map(tmp_path, fuel_rows, wot_rows))
    for rpm in (650.0, 1111.0, 2000.0):
        for t in (50.0, 500.0, 900.0):
            assert e.fuel_rate_gps(rpm * RPM_TO_RADPS, t) == pytest.approx(
                1e-4 * rpm + 5e-3 * t, rel=1e-9
            )
    w = 1050.0 * RPM_TO_RADPS
    assert e.wot_torque_nm(w) == pytest.approx(850.0)
    assert e.drag_torque_nm(w) == pytest.approx(-105.0)
    # Between the drag curve and the lowest map torque the fuel falls linearly to zero.
    assert e.fuel_rate_gps(w, -105.0) == 0.0
    mid = 0.5 * (-105.0 + 10.0)
    assert e.fuel_rate_gps(w, mid) == pytest.approx(0.5 * (1e-4 * 1050.0 + 5e-3 * 10.0))


def test_map_loader_errors_name_file_and_row(tmp_path: Path) -> None:
    good_fuel = ["speed_rpm\\torque_Nm,10,100", "600,0.1,0.5", "2000,0.3,1.5"]
    wot, fuel = _write_map(tmp_path, good_fuel, ["600,700,-80", "2000,x,-100"])
    with pytest.raises(EngineMapError, match=r"wot\.csv: row 3, column 2: 'x' is not a number"):
        load_engine_map(wot, fuel)
    wot, fuel = _write_map(tmp_path, good_fuel, ["600,700,80", "2000,900,-100"])
    with pytest.raises(EngineMapError, match=r"closed_throttle_torque_Nm = 80\.0"):
        load_engine_map(wot, fuel)
    bad_fuel = ["speed_rpm\\torque_Nm,10,100", "600,0.1,-0.5", "2000,0.3,1.5"]
    wot, fuel = _write_map(tmp_path, bad_fuel, ["600,700,-80", "2000,900,-100"])
    with pytest.raises(EngineMapError, match=r"fuel\.csv: row 2, column 3"):
        load_engine_map(wot, fuel)
    dec = ["speed_rpm\\torque_Nm,10,100", "2000,0.1,0.5", "600,0.3,1.5"]
    wot, fuel = _write_map(tmp_path, dec, ["600,700,-80", "2000,900,-100"])
    with pytest.raises(EngineMapError, match="strictly increasing"):
        load_engine_map(wot, fuel)


def test_start_sequence_idle_governor_fuel_cut_and_stop() -> None:
    params = vehicle_with()
    plant = Plant(params)
    plant.reset(gear=0)
    idle = params.engine.idle_speed_rpm * RPM_TO_RADPS
    firing = params.engine.firing_speed_rpm * RPM_TO_RADPS
    # Cranking without fuel: turns, never fires.
    m = run(plant, PlantInputs(starter_on=True, gear_request=0), 1.5)
    assert not m.engine_running and 0.5 * firing < m.engine_speed_radps
    # With fuel the engine fires above the firing speed and the governor holds idle.
    speeds = []
    m = run(
        plant,
        PlantInputs(starter_on=True, fuel_enable=True, gear_request=0),
        1.0,
        probe=lambda p, mm: speeds.append((mm.engine_speed_radps, mm.engine_running)),
    )
    fired = [s for s, r in speeds if r]
    assert fired and min(fired) >= firing * 0.97
    m = run(plant, PlantInputs(fuel_enable=True, gear_request=0), 3.0)
    assert m.engine_running
    assert m.engine_speed_radps == pytest.approx(idle, rel=0.03)
    assert plant.truth().engine_fuel_rate_gps > 0.0
    # Throttle revs it; releasing the throttle above idle cuts the fuel (overrun).
    run(plant, PlantInputs(fuel_enable=True, throttle=0.3, gear_request=0), 1.0)
    m = plant.step(PlantInputs(fuel_enable=True, throttle=0.0, gear_request=0), 0.01)
    t = plant.truth()
    assert m.engine_speed_radps > 1.2 * idle
    assert t.engine_fuel_rate_gps == 0.0 and t.engine_torque_nm < 0.0
    # Fuel off: it runs down and the breakaway torque holds it at rest.
    m = run(plant, PlantInputs(gear_request=0), 5.0)
    assert not m.engine_running and abs(m.engine_speed_radps) < 1e-9
    assert plant.truth().engine_fuel_rate_gps == 0.0


def test_engine_stalls_when_pulled_below_stall_speed() -> None:
    params = vehicle_with()
    plant = Plant(params)
    plant.reset(engine_running=True)
    run(plant, PlantInputs(fuel_enable=True, c1_cmd=1.0), 1.0)
    # Slam the launch clutch shut at rest in first gear: the engine is dragged down and stalls.
    m = run(plant, PlantInputs(fuel_enable=True, c1_cmd=1.0, c0_cmd=1.0), 3.0)
    assert not m.engine_running
    assert m.engine_speed_radps < params.engine.stall_speed_rpm * RPM_TO_RADPS


def test_stopped_engine_breakaway_holds_the_ring_reaction() -> None:
    """Hydraulic launch: the stopped engine reacts T_r / beta while that stays below breakaway."""
    params = vehicle_with()
    plant = Plant(params)
    plant.reset(accumulator_pressure_pa=24e6)
    m = run(plant, PlantInputs(c0_cmd=1.0, c2_cmd=1.0, displacement_cmd=0.3), 2.0)
    t = plant.truth()
    assert m.vehicle_speed_mps > 0.3 and abs(m.engine_speed_radps) < 1e-9
    reaction = abs(t.sun_torque_nm)
    # T_s = T_r / beta up to the inertia of the accelerating gear set (a few per cent here).
    assert reaction == pytest.approx(abs(t.ring_torque_nm) / params.planetary.beta, rel=0.1)
    assert reaction < params.engine.breakaway_torque_nm
    # Too much ring torque: the reaction exceeds breakaway and the engine is spun backwards.
    m = run(plant, PlantInputs(c0_cmd=1.0, c2_cmd=1.0, displacement_cmd=1.0), 1.0)
    assert m.engine_speed_radps < -1.0
    assert math.isfinite(plant.truth().energy_residual_j)
