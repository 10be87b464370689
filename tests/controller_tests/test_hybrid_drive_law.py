"""The hybrid-drive law (controller/control_laws.py, hybrid_drive): the engine on its operating
line for the demand, the P/M holding its speed through the ring.

With C1 open, C2 locked and commanded, the engine running and P/M capacity (``kdp`` > 0): the
engine's share of the carrier demand is ``te = demand / (1 + beta)`` (the planetary's torque
split), the ring carries ``beta * te``; the engine is held at the operating-line speed for
``te`` (never below idle) by the throttle (``te`` plus the accessories' belt torque, less the
inertia's P action on the speed error, over the WOT torque) and by the P/M (``beta * te`` plus
``hybrid_gain`` times the speed error over ``kdp``, plus its friction feed-forward while the
ring turns forwards). Leaving (``Outputs.hybrid_leaving``), the speed target is the carrier's,
where C1 locks again. With C1 and C2 both locked (entering before C1 lets go, leaving once it
has locked) the law gives the same split without the speed terms; with C1 locked and C2 not
yet, the engine drives alone; with neither, a running engine holds its speed (at least idle)
by the engine governor; a stopped engine gets nothing.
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
    c2: bool = True,
    c1: bool = False,
    running: bool = True,
    leaving: bool = False,
    c: CompiledCalibration = C,
    **frame: object,
) -> Outputs:
    f = replace(
        FRAME,
        engine_running=running,
        engine_speed_radps=we,
        c1_locked=c1,
        c2_locked=c2,
        c0_locked=True,
        **frame,
    )
    d = Derived()
    d.update(f, c)
    d.kdp, d.carrier_demand_nm = kdp, demand_nm
    o = Outputs()
    o.begin(0.0)
    o.hybrid_leaving = leaving
    seq = ClutchSequencer()
    seq.cmd = [1.0, 1.0 if c1 else 0.0, 1.0 if c2 else 0.0]
    hybrid_drive(f, c, d, o, seq, Starter(FaultPolicy(c)))
    return o


def _belt(we: float) -> float:
    return C.accessory_nm_at(we, True)


@pytest.mark.parametrize("demand_nm", [0.0, 500.0, 1800.0, 3000.0])
def test_on_the_operating_line_engine_and_ring_share_the_demand(demand_nm: float) -> None:
    te = demand_nm / (1.0 + C.beta)
    w_line = C.operating_speed_radps(te)
    assert w_line >= C.idle_radps
    o = _hybrid(w_line, demand_nm)
    assert o.fuel and o.throttle_sync is None and o.x_sync is None
    engine_nm = o.throttle * C.wot_nm_at(w_line)
    ring_nm = o.x * KDP
    assert engine_nm == pytest.approx(te + _belt(w_line), rel=1e-9, abs=1e-9)
    # the ring turns forwards in FRAME: the P/M's friction feed-forward on top
    assert ring_nm == pytest.approx(C.beta * te + C.pm_loss_x * KDP, rel=1e-9, abs=1e-9)


def test_no_friction_feed_forward_while_the_ring_turns_backwards() -> None:
    """At low carrier speed the ring may turn backwards (the P/M pumps while the engine
    drives): its friction then helps, nothing is fed forward."""
    te = 1000.0 / (1.0 + C.beta)
    o = _hybrid(C.operating_speed_radps(te), 1000.0, ring_speed_radps=-5.0)
    assert o.x * KDP == pytest.approx(C.beta * te)


@pytest.mark.parametrize("err", [-20.0, -3.0, 4.0, 25.0])
@pytest.mark.parametrize("demand_nm", [300.0, 2000.0])
def test_speed_error_acts_on_throttle_and_pm(err: float, demand_nm: float) -> None:
    """Off the line the throttle loses ``J * bw * err`` of engine torque and the ring gains
    ``hybrid_gain * err`` (err = engine speed - line speed)."""
    te = demand_nm / (1.0 + C.beta)
    we = C.operating_speed_radps(te) + err
    o = _hybrid(we, demand_nm)
    wot = C.wot_nm_at(we)
    assert o.throttle * wot == pytest.approx(
        te + _belt(we) - C.engine_inertia_kgm2 * C.engine_bw * err
    )
    assert o.x * KDP == pytest.approx(C.beta * te + C.hybrid_gain * err + C.pm_loss_x * KDP)


@pytest.mark.parametrize("err", [-30.0, 0.0, 12.0])
def test_leaving_the_engine_is_governed_to_the_carrier_speed(err: float) -> None:
    """Leaving, the speed error is taken against the carrier speed (C1 locks there again)."""
    demand_nm = 1500.0
    te = demand_nm / (1.0 + C.beta)
    wc = 140.0
    we = wc + err
    o = _hybrid(we, demand_nm, leaving=True, carrier_speed_radps=wc)
    assert o.throttle * C.wot_nm_at(we) == pytest.approx(
        te + _belt(we) - C.engine_inertia_kgm2 * C.engine_bw * err
    )
    assert o.x * KDP == pytest.approx(C.beta * te + C.hybrid_gain * err + C.pm_loss_x * KDP)


@pytest.mark.parametrize("leaving", [False, True])
def test_with_c1_and_c2_locked_the_split_c1_open_keeps(leaving: bool) -> None:
    """Entering before C1 lets go, or leaving once it has locked: no speed terms, the same
    split, so that C1 carries next to nothing when it is released."""
    demand_nm = 1200.0
    te = demand_nm / (1.0 + C.beta)
    we = 150.0
    o = _hybrid(we, demand_nm, c1=True, leaving=leaving)
    assert o.throttle * C.wot_nm_at(we) == pytest.approx(te + _belt(we))
    assert o.x * KDP == pytest.approx(C.beta * te + C.pm_loss_x * KDP)


def test_entering_before_c2_locks_the_engine_drives_alone() -> None:
    demand_nm = 700.0
    we = 150.0
    o = _hybrid(we, demand_nm, c1=True, c2=False)
    assert o.x == 0.0 and o.throttle_sync is None
    assert o.throttle * C.wot_nm_at(we) == pytest.approx(demand_nm)


def test_the_line_speed_is_taken_at_the_engine_share_of_the_demand() -> None:
    """te = demand / (1 + beta): on the line speed of te the error is zero (the P/M asks
    exactly beta * te); at the line speed of the whole demand it is not."""
    demand_nm = 2500.0
    te = demand_nm / (1.0 + C.beta)
    w_te, w_all = C.operating_speed_radps(te), C.operating_speed_radps(demand_nm)
    assert w_all > w_te + 1.0
    ff = C.pm_loss_x * KDP
    assert _hybrid(w_te, demand_nm).x * KDP == pytest.approx(C.beta * te + ff, rel=1e-12)
    assert _hybrid(w_all, demand_nm).x * KDP > C.beta * te + ff + 1.0


def test_the_engine_is_held_above_idle_even_at_no_demand() -> None:
    """No demand: the line's lowest speed (not idle: the line starts above it here), so an
    engine at idle speed is pushed up (a negative error)."""
    w0 = C.operating_speed_radps(0.0)
    assert w0 > C.idle_radps + 1.0
    o = _hybrid(C.idle_radps, 0.0)
    err = C.idle_radps - w0
    assert o.x * KDP == pytest.approx(C.hybrid_gain * err + C.pm_loss_x * KDP)
    assert o.throttle * C.wot_nm_at(C.idle_radps) == pytest.approx(
        _belt(C.idle_radps) - C.engine_inertia_kgm2 * C.engine_bw * err
    )


def _flat_wot(nm: float) -> CompiledCalibration:
    n = len(CAL.vehicle.engine_speed_axis_rpm)
    return CompiledCalibration.from_calibration(
        set_by_path(CAL, "vehicle.engine_wot_torque_nm", [nm] * n)
    )


def test_no_engine_torque_nothing_commanded() -> None:
    """An engine map with 1 N m or less at the speed: nothing commanded (no division); above
    it the law's throttle again."""
    demand_nm = 3.6
    for nm in (0.0, 1.0):
        c = _flat_wot(nm)
        te = demand_nm / (1.0 + c.beta)
        o = _hybrid(c.operating_speed_radps(te), demand_nm, c=c)
        assert o.throttle == 0.0 and o.x == 0.0, nm
    for nm in (math.nextafter(1.0, 2.0), 2.0):
        c = _flat_wot(nm)
        te = demand_nm / (1.0 + c.beta)
        w = c.operating_speed_radps(te)
        o = _hybrid(w, demand_nm, c=c)
        assert o.throttle == pytest.approx((te + c.accessory_nm_at(w, True)) / nm, rel=1e-9)


@pytest.mark.parametrize("kdp", [1e-6, 0.5, 1.0, 1.5])
def test_any_pm_capacity_runs_the_law(kdp: float) -> None:
    te = 1000.0 / (1.0 + C.beta)
    o = _hybrid(C.operating_speed_radps(te), 1000.0, kdp=kdp)
    assert o.throttle_sync is None
    assert o.x == pytest.approx(C.beta * te / kdp + C.pm_loss_x, rel=1e-9)


@pytest.mark.parametrize(("kdp", "c2"), [(0.0, True), (KDP, False), (0.0, False)])
@pytest.mark.parametrize("we", [C.stall_radps, C.idle_radps, 1.5 * C.idle_radps])
def test_c1_open_without_the_pm_the_engine_holds_its_speed(kdp: float, c2: bool, we: float) -> None:
    o = _hybrid(we, 1500.0, kdp=kdp, c2=c2)
    assert o.fuel and o.x == 0.0 and o.throttle == 0.0
    target = C.idle_radps if we < C.idle_radps else we
    assert o.throttle_sync == pytest.approx(engine_governor(C, target, we), rel=1e-12)
    # above idle: the drag at its own speed (no speed error), not pulled down to idle
    if we > C.idle_radps:
        assert o.throttle_sync == pytest.approx(C.drag_nm_at(we) / C.wot_nm_at(we))


@pytest.mark.parametrize(("c1", "c2"), [(False, True), (True, True), (True, False)])
def test_a_stopped_engine_gets_nothing(c1: bool, c2: bool) -> None:
    o = _hybrid(0.0, 1500.0, c1=c1, c2=c2, running=False)
    assert not o.fuel and o.throttle == 0.0 and o.x == 0.0 and o.throttle_sync is None
