"""The fault monitor's range checks at each channel's edges, against the documented ranges.

The table below is the specification, written independently of ``controller.faults.VALID_RANGES``
(the SensorFrame docstring's ranges, widened by the noise band): a value at a valid edge never
latches SENSOR_OUT_OF_RANGE, one just beyond it latches after the range debounce, a value
between the nominal and the valid edge reaches the control laws clamped to the nominal range,
and a channel missing from the first frame on reads as its safe default.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from controller.calibration import load_calibration
from controller.compiled import CompiledCalibration
from controller.faults import FaultMonitor
from controller.modes import Fault
from controller.signals import SensorFrame

# channel: valid low, valid high, nominal low, nominal high, default before the first sample
SPEC = {
    "accel_pedal": (-0.02, 1.02, 0.0, 1.0, 0.0),
    "brake_pedal": (-0.02, 1.02, 0.0, 1.0, 0.0),
    "vehicle_speed_mps": (-0.5, 40.0, 0.0, 40.0, 0.0),
    "engine_speed_radps": (-20.0, 320.0, 0.0, 320.0, 0.0),
    "pm_speed_radps": (-450.0, 450.0, -450.0, 450.0, 0.0),
    "ring_speed_radps": (-450.0, 450.0, -450.0, 450.0, 0.0),
    "carrier_speed_radps": (-50.0, 320.0, -50.0, 320.0, 0.0),
    "accumulator_pressure_pa": (-0.2e6, 45.0e6, 0.0, 45.0e6, 0.0),
    "accumulator_gas_temperature_k": (200.0, 450.0, 200.0, 450.0, 300.0),
    "c0_pressure_pa": (-0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
    "c1_pressure_pa": (-0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
    "c2_pressure_pa": (-0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
}
CAL = CompiledCalibration.from_calibration(load_calibration("baseline"))
NOMINAL = SensorFrame(
    accel_pedal=0.0,
    brake_pedal=0.0,
    vehicle_speed_mps=0.0,
    engine_speed_radps=0.0,
    pm_speed_radps=0.0,
    ring_speed_radps=0.0,
    carrier_speed_radps=0.0,
    accumulator_pressure_pa=20e6,
    accumulator_gas_temperature_k=300.0,
    c0_pressure_pa=0.0,
    c1_pressure_pa=0.0,
    c2_pressure_pa=0.0,
    c0_locked=False,
    c1_locked=False,
    c2_locked=False,
    engine_running=False,
    gear=1,
    key_on=True,
)
RANGE = int(Fault.SENSOR_OUT_OF_RANGE)


def _run(frame: SensorFrame, ticks: int, cal: CompiledCalibration = CAL) -> tuple[int, SensorFrame]:
    """The faults confirmed on any of ``ticks`` ticks of ``frame`` held (the monitor only
    detects; the fault-reaction policy decides what a confirmation does), and the last frame
    it passed on."""
    mon = FaultMonitor(cal)
    out = frame
    confirmed = 0
    for _ in range(ticks):
        out = mon.step(frame, 0.0)
        confirmed |= mon.confirmed
    return confirmed, out


def _held(name: str, value: float, ticks: int) -> tuple[int, SensorFrame]:
    """:func:`_run` with ``name`` held at ``value`` on the nominal frame."""
    return _run(dataclasses.replace(NOMINAL, **{name: value}), ticks)


def _beyond(x: float, direction: float) -> float:
    return x + direction * max(1e-9, abs(x) * 1e-9)


@pytest.mark.parametrize("name", sorted(SPEC))
def test_range_edges(name: str) -> None:
    lo, hi, _, _, _ = SPEC[name]
    long = 5 * CAL.range_ticks
    for edge in (lo, hi):
        confirmed, _ = _held(name, edge, long)
        assert not confirmed & RANGE, f"{name} = {edge!r} (at the valid edge) confirmed"
    for edge, direction in ((lo, -1.0), (hi, 1.0)):
        value = _beyond(edge, direction)
        confirmed, _ = _held(name, value, CAL.range_ticks - 1)
        assert not confirmed & RANGE, f"{name} = {value!r} confirmed before the debounce"
        confirmed, _ = _held(name, value, CAL.range_ticks)
        assert confirmed & RANGE, f"{name} = {value!r} (beyond the valid edge) not confirmed"


@pytest.mark.parametrize("name", sorted(SPEC))
def test_values_beyond_nominal_reach_the_control_laws_clamped(name: str) -> None:
    lo, hi, nlo, nhi, _ = SPEC[name]
    for inside, nominal in ((lo, nlo), (hi, nhi)):
        _, out = _held(name, inside, 1)
        assert getattr(out, name) == nominal, f"{name} = {inside!r} gave {getattr(out, name)!r}"


@pytest.mark.parametrize("name", sorted(SPEC))
def test_a_channel_missing_from_the_start_reads_as_its_default(name: str) -> None:
    default = SPEC[name][4]
    confirmed, out = _held(name, math.nan, 1)
    assert getattr(out, name) == default
    assert not confirmed  # one tick: within the missing debounce


@pytest.mark.parametrize("gear", [-1, CAL.n_gears + 1])
def test_a_gear_outside_neutral_to_top_is_out_of_range(gear: int) -> None:
    confirmed, out = _held("gear", gear, CAL.range_ticks - 1)
    assert not confirmed & RANGE
    confirmed, out = _held("gear", gear, CAL.range_ticks)
    assert confirmed & RANGE
    assert out.gear == 0  # the last valid gear (none yet: neutral)
    confirmed, _ = _held("gear", CAL.n_gears, 5 * CAL.range_ticks)
    assert not confirmed


IMPLAUSIBLE = int(Fault.SENSOR_IMPLAUSIBLE)
FROZEN = int(Fault.SENSOR_FROZEN)


def test_no_rate_check_across_a_sample_out_of_range() -> None:
    # 330 rad/s is beyond the engine's valid range (320): unknown, clamped; the next sample,
    # 200 rad/s lower, is no evidence of an implausible rate (the clamped value is not a reading)
    mon = FaultMonitor(CAL)
    mon.step(dataclasses.replace(NOMINAL, engine_speed_radps=100.0), 0.0)
    mon.step(dataclasses.replace(NOMINAL, engine_speed_radps=330.0), 0.0)
    mon.step(dataclasses.replace(NOMINAL, engine_speed_radps=130.0), 0.0)
    assert not mon.pending & IMPLAUSIBLE
    # while a real jump of the same size between readings is
    mon.step(dataclasses.replace(NOMINAL, engine_speed_radps=310.0), 0.0)
    assert mon.pending & IMPLAUSIBLE


def _frozen_confirmed(accel: float, brake: float, n: int) -> int:
    frame = dataclasses.replace(
        NOMINAL, vehicle_speed_mps=5.0, accel_pedal=accel, brake_pedal=brake
    )
    return _run(frame, n)[0]


# A stuck speed signal is confirmed only with a moving witness (the carrier, C0 locked): held by
# tests/controller_tests/test_fault_reaction.py. A steady speed with nothing showing it moving,
# whatever the pedals, is a steady speed (issue 12: a cruise at the engine's speed limit on a grade
# read bit-identical for a second and was taken for frozen).
@pytest.mark.parametrize(("accel", "brake"), [(0.5, 0.0), (0.0, 0.5), (0.099, 0.0), (0.0, 0.0)])
def test_a_steady_speed_without_a_moving_witness_is_not_frozen(accel: float, brake: float) -> None:
    assert not _frozen_confirmed(accel, brake, 3 * CAL.frozen_ticks) & FROZEN


def test_a_steady_near_zero_speed_with_a_steady_witness_is_not_frozen() -> None:
    """From the very first sample (frozen_min_speed_kmh = 0): a speed reading steady near
    zero, the carrier (C0 locked) implying a steady higher speed. The witness does not move, so
    there is no evidence of a frozen signal; the window starts on the first sample with the
    witness's own value, not at zero."""
    cal = load_calibration("baseline")
    cal = cal.model_copy(
        update={"faults": cal.faults.model_copy(update={"frozen_min_speed_kmh": 0.0})}
    )
    c = CompiledCalibration.from_calibration(cal)
    v = 0.5 * c.frozen_tol_mps
    witness_v = 2.0 * c.frozen_evidence_mps + 1.0
    frame = dataclasses.replace(
        NOMINAL,
        vehicle_speed_mps=v,
        c0_locked=True,
        carrier_speed_radps=witness_v / c.wheel_radius_m * c.overall_ratio(NOMINAL.gear),
    )
    confirmed, _ = _run(frame, 3 * c.frozen_ticks, c)
    assert not confirmed & FROZEN
