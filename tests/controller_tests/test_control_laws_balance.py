"""The braking and drive laws (controller/control_laws.py) split the demand exactly.

Properties held for every P/M torque capacity ``kdp`` > 0, down to a fraction of a newton
metre (an accumulator next to empty): the regenerative laws' P/M ring torque, engine drag and
friction add up to the driver's braking demand at the wheels; the P/M pumps (never motors)
and never beyond full displacement; the hydraulic drive law asks the P/M for the carrier
demand plus the engine's drag. With ``kdp`` = 0 nothing is asked of the P/M.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import (
    Outputs,
    hydraulic_drive,
    regen_c1_locked,
    regen_c1_open,
    standstill_hydraulic_start,
)
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.starter import Starter

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
KDPS = [0.5, 1.0, 50.0, 1e3, 1e6]


def _derived(kdp: float, brake_nm: float = 0.0, demand_nm: float = 0.0) -> Derived:
    d = Derived()
    d.update(FRAME, C)
    d.kdp, d.brake_nm, d.carrier_demand_nm = kdp, brake_nm, demand_nm
    return d


def _law(law, d: Derived, **frame: object) -> Outputs:  # type: ignore[no-untyped-def]
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    o = Outputs()
    o.begin(d.brake_nm)
    seq = ClutchSequencer()
    assert seq.sequenced
    law(f, C, d, o, seq, Starter(FaultPolicy(C)))
    return o


@pytest.mark.parametrize("kdp", KDPS)
def test_high_tier_pm_drag_and_friction_add_up_to_the_demand(kdp: float) -> None:
    brake_nm = 3000.0
    d = _derived(kdp, brake_nm=brake_nm)
    o = _law(regen_c1_locked, d)
    assert -1.0 <= o.x < 0.0  # pumping, within full displacement
    ring_nm = -o.x * kdp
    drag = C.drag_nm_at(FRAME.engine_speed_radps)
    wheel = (ring_nm + drag) * d.ratio / C.eta_driveline + o.friction
    assert wheel == pytest.approx(brake_nm, rel=1e-12)
    if kdp <= 1.0:
        assert o.x == -1.0  # the little there is, all of it


@pytest.mark.parametrize("kdp", KDPS)
def test_low_middle_tier_pm_and_friction_add_up_to_the_demand(kdp: float) -> None:
    brake_nm = 3000.0
    d = _derived(kdp, brake_nm=brake_nm)
    o = _law(regen_c1_open, d)
    assert -1.0 <= o.x < 0.0
    ring_nm = -o.x * kdp
    wheel = ring_nm * (1.0 + C.beta) / C.beta * d.ratio / C.eta_driveline + o.friction
    assert wheel == pytest.approx(brake_nm, rel=1e-12)


@pytest.mark.parametrize("law", [regen_c1_locked, regen_c1_open])
def test_regen_without_pm_capacity_is_friction_only(law) -> None:  # type: ignore[no-untyped-def]
    d = _derived(0.0, brake_nm=3000.0)
    o = _law(law, d)
    assert o.x == 0.0 and o.friction == 3000.0


@pytest.mark.parametrize("kdp", KDPS)
def test_hydraulic_drive_asks_for_demand_plus_drag(kdp: float) -> None:
    demand = 400.0
    d = _derived(kdp, demand_nm=demand)
    o = _law(hydraulic_drive, d)
    # the demand and the dragged engine's torque at the ring (its drag and, at idle speed,
    # the accessories' belt torque), plus the P/M's own Coulomb friction, a constant
    # displacement (pm_loss_feedforward, issue 12 campaign trip 0002)
    we = FRAME.engine_speed_radps
    expected = (demand + C.drag_nm_at(we) + C.accessory_w / we) / kdp + C.pm_loss_x
    assert C.pm_loss_x > 0.0 and we >= C.idle_radps and d.accel_radps2 == 0.0
    assert o.x == pytest.approx(expected, rel=1e-12)
    assert _law(hydraulic_drive, _derived(0.0, demand_nm=demand)).x == 0.0
    assert _law(hydraulic_drive, _derived(kdp, demand_nm=0.0)).x == 0.0


def test_hydraulic_drive_feeds_forward_the_accessories_and_the_coupled_inertia() -> None:
    """The loads of what the P/M turns besides the wheels (campaign trip-12-0149): the
    accessories only from idle speed on for an unfuelled engine, and the inertia of engine,
    coupler and P/M rotor while the gearbox input speeds up, never while it slows down."""
    kdp, demand = 1000.0, 400.0
    below = math.nextafter(C.idle_radps, 0.0)
    drag = C.drag_nm_at(below)
    d = _derived(kdp, demand_nm=demand)
    o = _law(hydraulic_drive, d, engine_running=False, engine_speed_radps=below)
    assert o.x == pytest.approx((demand + drag) / kdp + C.pm_loss_x, rel=1e-12)
    o = _law(hydraulic_drive, d, engine_running=True, engine_speed_radps=below)
    assert o.x == pytest.approx(
        (demand + drag + C.accessory_w / C.idle_radps) / kdp + C.pm_loss_x, rel=1e-12
    )
    # the gearbox input speeding up: the filtered derivative of v / r x ratio
    d = Derived()
    d.update(FRAME, C)
    d.update(replace(FRAME, vehicle_speed_mps=FRAME.vehicle_speed_mps + 0.01), C)
    assert d.accel_radps2 > 0.0
    d.kdp, d.carrier_demand_nm = kdp, demand
    o = _law(hydraulic_drive, d, engine_running=False, engine_speed_radps=below)
    inertia = C.hd_inertia_kgm2 * d.accel_radps2
    assert C.hd_inertia_kgm2 > C.engine_inertia_kgm2
    assert o.x == pytest.approx((demand + drag + inertia) / kdp + C.pm_loss_x, rel=1e-12)
    d.update(FRAME, C)  # slowing down again
    assert d.accel_radps2 < 0.0
    d.kdp, d.carrier_demand_nm = kdp, demand
    o = _law(hydraulic_drive, d, engine_running=False, engine_speed_radps=below)
    assert o.x == pytest.approx((demand + drag) / kdp + C.pm_loss_x, rel=1e-12)
    # a gear change restarts the estimate
    d.update(replace(FRAME, gear=3), C)
    assert d.accel_radps2 == 0.0


def test_pm_cranks_with_the_crank_torque_only_below_idle() -> None:
    kdp = 500.0
    d = _derived(kdp)
    below = math.nextafter(C.idle_radps, 0.0)
    o = _law(standstill_hydraulic_start, d, engine_running=False, engine_speed_radps=below)
    assert o.x == pytest.approx(C.crank_ring_nm / kdp, rel=1e-12)
    assert o.friction >= C.hold_nm
    o = _law(standstill_hydraulic_start, d, engine_running=False, engine_speed_radps=C.idle_radps)
    assert o.x == 0.0  # up to idle: no more cranking torque
    # fuel from the firing speed on
    o = _law(standstill_hydraulic_start, d, engine_running=False, engine_speed_radps=C.firing_radps)
    assert o.fuel
    # no capacity (an empty accumulator): no division, nothing asked
    o = _law(
        standstill_hydraulic_start, _derived(0.0), engine_running=False, engine_speed_radps=0.0
    )
    assert o.x == 0.0


@pytest.mark.parametrize("law", [regen_c1_locked, regen_c1_open])
def test_regen_in_neutral_is_friction_only(law) -> None:  # type: ignore[no-untyped-def]
    d = _derived(1e3, brake_nm=3000.0)
    d.ratio = 0.0
    o = _law(law, d)
    assert o.x == 0.0 and o.friction == 3000.0


@pytest.mark.parametrize("law", [regen_c1_locked, regen_c1_open])
def test_regen_through_an_overdrive_ratio_below_one(law) -> None:  # type: ignore[no-untyped-def]
    """Calibrations may have an overall ratio below 1 (gear ratios from 0.3, final drive from
    1): the laws regenerate there too, with the same balance."""
    d = _derived(1e3, brake_nm=3000.0)
    d.ratio = 0.6
    o = _law(law, d)
    assert o.x < 0.0 and o.friction < 3000.0


def test_standstill_law_holds_the_bus_only_with_the_accelerator_released() -> None:
    from controller.control_laws import standstill

    d = _derived(1e3, brake_nm=100.0)
    o = _law(standstill, d, vehicle_speed_mps=0.0, accel_pedal=0.0)
    assert o.friction == max(100.0, C.hold_nm)
    d.accel_on = True
    o = Outputs()
    o.begin(d.brake_nm)
    seq = ClutchSequencer()
    standstill(replace(FRAME, accel_pedal=1.0), C, d, o, seq, Starter(FaultPolicy(C)))
    assert o.friction == 100.0  # the pedal's brake only: the launch takes over
