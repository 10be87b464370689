"""The compiled plant (plant.fast.FastPlant) against the pure-Python reference (plant.Plant).

Bit-identical is the contract (issue 14, item 3): the kernel performs the reference's
operations in the reference's order, so every measurement and every truth value must be the
same double, over every mode mix the seeded random command sequences reach (clutches slipping,
locking and breaking away, shifts through neutral, relief, engine starts and stalls, grades),
with a map engine too, and after the same bad input.
"""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path

import numpy as np
import pytest
from plant_helpers import CAT_DIR, CAT_FUEL, CAT_WOT, cat_map_vehicle_file, vehicle_with
from test_plant_random_inputs import _random_inputs

from plant import Plant, PlantInputs, VehicleParams, load_vehicle
from plant import kernel as kn
from plant.engine import MapEngine
from plant.fast import FastPlant
from plant.scenarios import MANOEUVRE_DURATION_S, manoeuvre_inputs


def _state(p: Plant) -> tuple[object, ...]:
    """Everything the reference's public interface tells about the state."""
    return (
        p.speeds,
        p.lock_mask,
        p.engaged_gear,
        p.engine_running,
        p.governor_integral_nm,
        p.displacement_fraction,
        p.friction_brake_torque_nm,
        p.clutch_kinetic_capacities_nm,
        p.aux_store_energy_j,
        p.kinetic_energy_j(),
        p.stored_energy_j(),
        p.truth(),
    )


def _compare_random(params: VehicleParams, seed: int, blocks: int) -> None:
    rng = random.Random(seed)
    ref, fast = Plant(params), FastPlant(params)
    reset = {
        "vehicle_speed_mps": rng.uniform(0.0, 15.0),
        "gear": rng.randint(0, 5),
        "engine_running": rng.random() < 0.5,
        "accumulator_pressure_pa": rng.uniform(13e6, 34e6),
    }
    assert ref.reset(**reset) == fast.reset(**reset)
    out = np.empty((1, len(ref.truth_row())))
    for block in range(blocks):
        inputs = _random_inputs(rng)
        for tick in range(rng.randint(10, 300)):
            where = f"seed {seed}, block {block}, tick {tick}"
            assert ref.step(inputs, 0.01) == fast.step(inputs, 0.01), where
            row = ref.truth_row()
            assert row == fast.truth_row(), where
            fast.truth_into(out, 0)
            assert tuple(out[0].tolist()) == row, where
    assert _state(ref) == _state(fast)


@pytest.mark.parametrize("seed", range(6))
def test_fast_plant_bit_identical_on_random_command_sequences(seed: int) -> None:
    _compare_random(vehicle_with(), seed, blocks=12)


def test_fast_plant_bit_identical_on_the_scripted_manoeuvre() -> None:
    ref, fast = Plant(load_vehicle()), FastPlant(load_vehicle())
    for k in range(round(MANOEUVRE_DURATION_S / 0.01)):
        inputs = manoeuvre_inputs(k * 0.01)
        assert ref.step(inputs, 0.01) == fast.step(inputs, 0.01), k
        assert ref.truth_row() == fast.truth_row(), k
    assert _state(ref) == _state(fast)


def test_fast_plant_substeps_and_a_changing_step_agree() -> None:
    params = vehicle_with({"numerics": {"substeps": 3}})
    ref, fast = Plant(params), FastPlant(params)
    for k in range(3000):
        inputs = manoeuvre_inputs(k * 0.01)
        dt = 0.01 if k % 7 else 0.02  # the lag coefficients are recomputed on a new step
        assert ref.step(inputs, dt) == fast.step(inputs, dt), k
    assert _state(ref) == _state(fast)


@pytest.mark.shared
@pytest.mark.skipif(
    not (CAT_WOT.is_file() and CAT_FUEL.is_file()),
    reason=f"reference engine map not found in {CAT_DIR} (../shared is absent)",
)
def test_fast_plant_bit_identical_with_a_map_engine(tmp_path: Path) -> None:
    params = load_vehicle(cat_map_vehicle_file(tmp_path))
    assert isinstance(FastPlant(params).engine, MapEngine)
    for seed in range(3):
        _compare_random(params, seed, blocks=8)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"throttle": float("nan")}, "throttle = nan"),
        ({"grade_rad": float("inf")}, "grade_rad = inf"),
        ({"gear_request": 9}, "gear_request = 9"),
    ],
)
def test_fast_plant_refuses_bad_input_as_the_reference_does(
    bad: dict[str, float], message: str
) -> None:
    ref, fast = Plant(load_vehicle()), FastPlant(load_vehicle())
    good = PlantInputs(throttle=0.3, fuel_enable=True, c0_cmd=1.0, gear_request=1)
    for p in (ref, fast):
        p.reset(engine_running=True)
        for _ in range(50):
            p.step(good, 0.01)
    wrong = dataclasses.replace(good, **bad)
    errors = []
    for p in (ref, fast):
        with pytest.raises(ValueError, match=message) as info:
            p.step(wrong, 0.01)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    with pytest.raises(ValueError, match="dt_s = 0"):
        fast.step(good, 0.0)
    # nothing was half-stepped: both go on identically
    for _ in range(50):
        assert ref.step(good, 0.01) == fast.step(good, 0.01)
    assert _state(ref) == _state(fast)


def _row_step(
    step: object, refused: object, k: int, inputs: PlantInputs, dt_s: float
) -> tuple[object, ...]:
    """One FastPlant.row_stepper step as the bench's loop makes it (the refusal included)."""
    args = (k, *dataclasses.astuple(inputs), dt_s)
    try:
        return step(*args)  # type: ignore[operator, no-any-return]
    except ValueError:
        refused(*args)  # type: ignore[operator]
        raise


@pytest.mark.parametrize("seed", range(3))
def test_row_stepper_logs_the_reference_step_into_its_rows(seed: int) -> None:
    # row k: the truth record and measurements at tick k, then the inputs of the step from k
    rng = random.Random(100 + seed)
    ref, fast = Plant(vehicle_with()), FastPlant(vehicle_with())
    m0 = ref.reset(engine_running=True, accumulator_pressure_pa=25e6)
    assert fast.reset(engine_running=True, accumulator_pressure_pa=25e6) == m0
    n = 600
    log = np.zeros((n + 1, kn.N_LOG))
    step, refused = fast.row_stepper(log)
    fast.state_into(log, 0)
    m = dataclasses.astuple(m0)
    inputs = _random_inputs(rng)
    for k in range(n):
        if k % 50 == 0:
            inputs = _random_inputs(rng)
        row = log[k].tolist()
        assert row[: kn.N_TRUTH] == list(ref.truth_row()), (seed, k)
        assert row[kn.LOG_MEAS : kn.LOG_INPUTS] == [float(x) for x in m], (seed, k)
        m_ref = dataclasses.astuple(ref.step(inputs, 0.01))
        m = _row_step(step, refused, k, inputs, 0.01)
        assert m == m_ref, (seed, k)
        assert log[k, kn.LOG_INPUTS :].tolist() == [float(x) for x in dataclasses.astuple(inputs)]
    assert _state(ref) == _state(fast)


def test_row_stepper_refuses_bad_input_as_the_reference_does() -> None:
    ref, fast = Plant(load_vehicle()), FastPlant(load_vehicle())
    good = PlantInputs(throttle=0.3, fuel_enable=True, c0_cmd=1.0, gear_request=1)
    for p in (ref, fast):
        p.reset(engine_running=True)
    log = np.zeros((3, kn.N_LOG))
    step, refused = fast.row_stepper(log)
    wrong = dataclasses.replace(good, throttle=float("nan"))
    with pytest.raises(ValueError) as expected:
        ref.step(wrong, 0.01)
    with pytest.raises(ValueError) as got:
        _row_step(step, refused, 0, wrong, 0.01)
    assert str(got.value) == str(expected.value)
    assert not log.any()  # refused before anything was written
    # nothing was half-stepped: both go on identically
    for _ in range(20):
        assert dataclasses.astuple(ref.step(good, 0.01)) == _row_step(step, refused, 0, good, 0.01)
    assert _state(ref) == _state(fast)
