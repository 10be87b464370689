"""The hybrid-drive law (controller/control_laws.py, hybrid_drive): the engine on its operating
line for the demand, the P/M holding its speed through the ring.

With the clutches sequenced, the engine running and P/M capacity (``kdp`` > 0): the engine's
share of the carrier demand is ``te = demand / (1 + beta)`` (the planetary's torque split), the
ring carries ``beta * te``; the engine is held at the operating-line speed for ``te`` (never
below idle) by the throttle (``te`` less the inertia's P action on the speed error, over the
WOT torque) and by the P/M (``beta * te`` plus ``hybrid_gain`` times the speed error, over
``kdp``). On the operating line the two add up to the demand at the carrier. While the
clutches sequence, or without P/M capacity, a running engine only holds its speed (at least
idle) by the engine governor; a stopped engine gets nothing.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.calibration import set_by_path
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, hybrid_drive
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.starter import Starter
from controller.synchronisers import engine_governor

CAL = load_calibration("baseline")
C = CompiledCalibration.from_calibration(CAL)
KDP = 800.0


def _hybrid(
    we: float,
    demand_nm: float,
    kdp: float = KDP,
    sequenced: bool = True,
    running: bool = True,
    c: CompiledCalibration = C,
) -> Outputs:
    f = replace(FRAME, engine_running=running, engine_speed_radps=we, c1_locked=True)
    d = Derived()
    d.update(f, c)
    d.kdp, d.carrier_demand_nm = kdp, demand_nm
    o = Outputs()
    o.begin(0.0)
    seq = ClutchSequencer()
    seq.sequenced = sequenced
    hybrid_drive(f, c, d, o, seq, Starter(FaultPolicy(c)))
    return o


@pytest.mark.parametrize("demand_nm", [0.0, 500.0, 1800.0, 3000.0])
def test_on_the_operating_line_engine_and_ring_add_up_to_the_demand(demand_nm: float) -> None:
    te = demand_nm / (1.0 + C.beta)
    w_line = C.operating_speed_radps(te)
    assert w_line >= C.idle_radps
    o = _hybrid(w_line, demand_nm)
    assert o.fuel and o.throttle_sync is None and o.x_sync is None
    engine_nm = o.throttle * C.wot_nm_at(w_line)
    ring_nm = o.x * KDP
    assert engine_nm == pytest.approx(te, rel=1e-9, abs=1e-9)
    assert ring_nm == pytest.approx(C.beta * te, rel=1e-9, abs=1e-9)
    assert engine_nm + ring_nm == pytest.approx(demand_nm, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("err", [-20.0, -3.0, 4.0, 25.0])
@pytest.mark.parametrize("demand_nm", [300.0, 2000.0])
def test_speed_error_acts_on_throttle_and_pm(err: float, demand_nm: float) -> None:
    """Off the line the throttle loses ``J * bw * err`` of engine torque and the ring gains
    ``hybrid_gain * err`` (err = engine speed - line speed)."""
    te = demand_nm / (1.0 + C.beta)
    we = C.operating_speed_radps(te) + err
    o = _hybrid(we, demand_nm)
    wot = C.wot_nm_at(we)
    assert o.throttle * wot == pytest.approx(te - C.engine_inertia_kgm2 * C.engine_bw * err)
    assert o.x * KDP == pytest.approx(C.beta * te + C.hybrid_gain * err)


def test_the_line_speed_is_taken_at_the_engine_share_of_the_demand() -> None:
    """te = demand / (1 + beta): on the line speed of te the error is zero (the P/M asks
    exactly beta * te); at the line speed of the whole demand it is not."""
    demand_nm = 2500.0
    te = demand_nm / (1.0 + C.beta)
    w_te, w_all = C.operating_speed_radps(te), C.operating_speed_radps(demand_nm)
    assert w_all > w_te + 1.0
    assert _hybrid(w_te, demand_nm).x * KDP == pytest.approx(C.beta * te, rel=1e-12)
    assert _hybrid(w_all, demand_nm).x * KDP > C.beta * te + 1.0


def test_the_engine_is_held_above_idle_even_at_no_demand() -> None:
    """No demand: the line's lowest speed (not idle: the line starts above it here), so an
    engine at idle speed is pushed up (a negative error)."""
    w0 = C.operating_speed_radps(0.0)
    assert w0 > C.idle_radps + 1.0
    o = _hybrid(C.idle_radps, 0.0)
    err = C.idle_radps - w0
    assert o.x * KDP == pytest.approx(C.hybrid_gain * err)
    assert o.throttle * C.wot_nm_at(C.idle_radps) == pytest.approx(
        -C.engine_inertia_kgm2 * C.engine_bw * err
    )


def _flat_wot(nm: float) -> CompiledCalibration:
    n = len(CAL.vehicle.engine_speed_axis_rpm)
    return CompiledCalibration.from_calibration(
        set_by_path(CAL, "vehicle.engine_wot_torque_nm", [nm] * n)
    )


def test_no_engine_torque_no_throttle() -> None:
    """An engine map with 1 N m or less at the speed: no throttle (no division); above it
    the law's throttle again."""
    demand_nm = 3.6
    for nm in (0.0, 1.0):
        c = _flat_wot(nm)
        te = demand_nm / (1.0 + c.beta)
        o = _hybrid(c.operating_speed_radps(te), demand_nm, c=c)
        assert o.throttle == 0.0 and o.x * KDP == pytest.approx(c.beta * te), nm
    for nm in (math.nextafter(1.0, 2.0), 2.0):
        c = _flat_wot(nm)
        te = demand_nm / (1.0 + c.beta)
        o = _hybrid(c.operating_speed_radps(te), demand_nm, c=c)
        assert o.throttle == pytest.approx(te / nm, rel=1e-9), nm


@pytest.mark.parametrize("kdp", [1e-6, 0.5, 1.0, 1.5])
def test_any_pm_capacity_runs_the_law(kdp: float) -> None:
    te = 1000.0 / (1.0 + C.beta)
    o = _hybrid(C.operating_speed_radps(te), 1000.0, kdp=kdp)
    assert o.throttle_sync is None
    assert o.x == pytest.approx(C.beta * te / kdp, rel=1e-9)


@pytest.mark.parametrize(("kdp", "sequenced"), [(0.0, True), (KDP, False), (0.0, False)])
@pytest.mark.parametrize("we", [C.stall_radps, C.idle_radps, 1.5 * C.idle_radps])
def test_until_sequenced_or_without_capacity_the_engine_holds_its_speed(
    kdp: float, sequenced: bool, we: float
) -> None:
    o = _hybrid(we, 1500.0, kdp=kdp, sequenced=sequenced)
    assert o.fuel and o.x == 0.0 and o.throttle == 0.0
    target = C.idle_radps if we < C.idle_radps else we
    assert o.throttle_sync == pytest.approx(engine_governor(C, target, we), rel=1e-12)
    # above idle: the drag at its own speed (no speed error), not pulled down to idle
    if we > C.idle_radps:
        assert o.throttle_sync == pytest.approx(C.drag_nm_at(we) / C.wot_nm_at(we))


@pytest.mark.parametrize("sequenced", [True, False])
def test_a_stopped_engine_gets_nothing(sequenced: bool) -> None:
    o = _hybrid(0.0, 1500.0, sequenced=sequenced, running=False)
    assert not o.fuel and o.throttle == 0.0 and o.x == 0.0 and o.throttle_sync is None
