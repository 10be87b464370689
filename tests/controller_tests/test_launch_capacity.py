"""Launch control of C0 (controller/launch.py, c0_launch): each condition of each branch on its
own, each edge to the floating-point step, and the slipping clutch's capacity and throttle for
known inputs.

While C0 slips its capacity is the demand (``launch_gain`` x carrier demand) but never more than
0.9 x the engine's WOT torque scaled by how far the engine is above its stall speed towards the
launch speed (0 at stall, 1 from the launch speed up), as a fraction of ``c0_capacity_nm`` within
[0.02, 1]; the throttle carries that clutch torque, the inertia's P action towards the launch
speed and the drag, over the WOT torque, within [0, 1] (none asked of an engine map with no
torque). Commands are exact: 0.0 open, 1.0 locked.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.calibration import set_by_path
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.launch import c0_launch
from controller.signals import SensorFrame

CAL = load_calibration("baseline")
C = CompiledCalibration.from_calibration(CAL)
W_CRUISE = 1.5 * C.idle_radps
OPEN = (0.0, None)
LOCK = (1.0, None)


def _up(v: float) -> float:
    return math.nextafter(v, math.inf)


def _down(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _launch(
    *,
    w_gbin: float,
    demand_nm: float = 0.0,
    accel_on: bool = False,
    ratio: float | None = None,
    prev: float = 0.0,
    engine_active: bool = True,
    releasing: bool = False,
    c: CompiledCalibration = C,
    **frame: object,
) -> tuple[float, float | None]:
    """c0_launch with the derived quantities set directly (gearbox speed, demand, ratio)."""
    f: SensorFrame = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, c)
    d.w_gbin, d.carrier_demand_nm, d.accel_on = w_gbin, demand_nm, accel_on
    if ratio is not None:
        d.ratio = ratio
    return c0_launch(c, f, d, prev, engine_active, releasing)


def _tol_edges(w: float) -> tuple[float, float, float, float]:
    """w +- the slip tolerance (w is chosen so that both differences come out at exactly the
    tolerance) and the next floating-point step beyond each."""
    tol = C.slip_tol_radps
    hi, lo = w + tol, w - tol
    assert abs(hi - w) == tol and abs(lo - w) == tol
    return hi, lo, _up(hi), _down(lo)


# --- a stopped engine coupled through C1 ---------------------------------------------------------

DEAD = {"c1_locked": True, "engine_running": False, "c0_locked": True, "engine_speed_radps": 0.0}


def test_dead_engine_coupled_below_firing_speed_lets_go_even_under_demand() -> None:
    big = C.coupled_min_nm  # enough to run coupled below idle
    for w in (0.0, _down(C.firing_radps)):
        assert _launch(w_gbin=w, demand_nm=big, accel_on=True, prev=1.0, **DEAD) == OPEN, w
    # from the coupled firing floor up (coupled_fire_min_speed_rpm, 550 rpm: no stopped engine
    # is fired coupled below it, since the crawl handover; before, from the firing speed),
    # with the demand it may run coupled at: the launch logic goes on (an open C0 slips under
    # launch control; a locked one still opens below 1.02 x stall)
    slipping = {**DEAD, "c0_locked": False}
    for w in (C.coupled_fire_radps, 1.2 * C.coupled_fire_radps):
        r = _launch(w_gbin=w, demand_nm=big, accel_on=True, **slipping)
        assert r[1] is not None and r[0] >= 0.02, w
    for w in (_down(C.coupled_fire_radps), C.firing_radps):
        assert _launch(w_gbin=w, demand_nm=big, accel_on=True, **slipping) == OPEN, w
    assert _launch(w_gbin=C.firing_radps, demand_nm=big, accel_on=True, **DEAD) == OPEN
    assert _launch(w_gbin=W_CRUISE, accel_on=True, prev=1.0, **DEAD) == LOCK


def test_dead_engine_coupled_where_it_may_not_run_coupled_lets_go() -> None:
    w = C.idle_radps - 2.0 * C.slip_tol_radps  # above firing, below what it may run at
    assert w > C.firing_radps and not C.engine_runs_coupled(w, 0.0)
    assert _launch(w_gbin=w, prev=1.0, **DEAD) == OPEN
    assert _launch(w_gbin=w, prev=1.0, engine_active=False, **DEAD) == OPEN
    # the same speed with the demand to lug it there: kept
    assert _launch(w_gbin=w, demand_nm=C.coupled_min_nm, accel_on=True, prev=1.0, **DEAD) == LOCK


def test_dead_engine_rule_needs_each_condition() -> None:
    slow = 0.5 * C.firing_radps
    # C1 open: not coupled, C0 locked stays locked
    assert _launch(w_gbin=slow, **{**DEAD, "c1_locked": False}) == LOCK
    # running: not dead; locked C0 below idle, accelerator released: opens (another rule),
    # but locks (in sync, unfuelled) when the engine is not active
    assert _launch(w_gbin=slow, engine_active=False, **{**DEAD, "engine_running": True}) == LOCK


# --- engine not connected (C1 open or the engine neither fuelled nor to be started) -------------

DECOUPLED = {"c1_locked": False, "engine_running": True}


@pytest.mark.parametrize("ratio", [0.35, 0.6, 1.0])
def test_decoupled_locks_in_sync_at_any_forward_ratio(ratio: float) -> None:
    w = 40.0
    r = _launch(w_gbin=w, ratio=ratio, c0_locked=False, carrier_speed_radps=w, **DECOUPLED)
    assert r == LOCK
    r = _launch(
        w_gbin=w,
        ratio=ratio,
        c0_locked=False,
        carrier_speed_radps=w + 3 * C.slip_tol_radps,
        **DECOUPLED,
    )
    assert r == OPEN


def test_decoupled_slip_tolerance_both_sides() -> None:
    w = 40.0
    hi, lo, beyond_hi, beyond_lo = _tol_edges(w)
    for carrier in (hi, lo, w):
        r = _launch(w_gbin=w, c0_locked=False, carrier_speed_radps=carrier, **DECOUPLED)
        assert r == LOCK, carrier
    for carrier in (beyond_hi, beyond_lo):
        r = _launch(w_gbin=w, c0_locked=False, carrier_speed_radps=carrier, **DECOUPLED)
        assert r == OPEN, carrier


def test_decoupled_neutral_in_sync_does_not_lock() -> None:
    r = _launch(w_gbin=0.0, ratio=0.0, c0_locked=False, carrier_speed_radps=0.0, **DECOUPLED)
    assert r == OPEN
    r = _launch(w_gbin=0.0, ratio=0.0, c0_locked=True, carrier_speed_radps=0.0, **DECOUPLED)
    assert r == LOCK


def test_decoupled_release_holds_back_only_a_new_lock() -> None:
    w = 40.0
    kw = {**DECOUPLED, "carrier_speed_radps": w}
    assert _launch(w_gbin=w, releasing=True, c0_locked=False, **kw) == OPEN
    assert _launch(w_gbin=w, releasing=True, c0_locked=True, **kw) == LOCK
    assert _launch(w_gbin=w, releasing=False, c0_locked=False, **kw) == LOCK


def test_inactive_engine_through_c1_is_not_launched() -> None:
    """Unfuelled and not to be started: C0 just locks in sync, whatever the accelerator."""
    w = 40.0
    kw = {"c1_locked": True, "engine_running": True, "carrier_speed_radps": w}
    r = _launch(w_gbin=w, engine_active=False, accel_on=True, demand_nm=500.0, **kw)
    assert r == LOCK
    # active: launch control (slips, a throttle)
    r = _launch(w_gbin=w, accel_on=True, demand_nm=500.0, engine_speed_radps=C.launch_radps, **kw)
    assert r[1] is not None


# --- a shift in progress (no ratio) ---------------------------------------------------------

COUPLED = {"c1_locked": True, "engine_running": True}


@pytest.mark.parametrize("ratio", [0.35, 1.0])
def test_small_forward_ratios_are_no_shift(ratio: float) -> None:
    """A forward ratio at or below 1 is a gear, not a shift: the slipping clutch is launched
    (capacity from the demand), not held at its last command."""
    r = _launch(
        w_gbin=10.0,
        ratio=ratio,
        prev=0.5,
        accel_on=True,
        demand_nm=400.0,
        engine_speed_radps=C.launch_radps,
        c0_locked=False,
        **COUPLED,
    )
    assert r[1] is not None and r[0] == pytest.approx(400.0 / C.c0_capacity_nm)


def test_shift_holds_even_a_small_last_command() -> None:
    for prev in (1e-3, 0.5, 1.0):
        r = _launch(w_gbin=0.0, ratio=0.0, prev=prev, engine_speed_radps=C.idle_radps, **COUPLED)
        assert r == (prev, None)
    # dragged down during the shift: open, also from a small command
    low = _down(1.1 * C.stall_radps)
    r = _launch(w_gbin=0.0, ratio=0.0, prev=1e-3, engine_speed_radps=low, **COUPLED)
    assert r == OPEN
    edge = 1.1 * C.stall_radps
    r = _launch(w_gbin=0.0, ratio=0.0, prev=1e-3, engine_speed_radps=edge, **COUPLED)
    assert r == (1e-3, None)
    # a stopped engine is not dragged down: the command is held
    r = _launch(
        w_gbin=0.0,
        ratio=0.0,
        prev=0.5,
        engine_speed_radps=low,
        engine_active=True,
        c1_locked=False,
        engine_running=False,
    )
    assert r == OPEN  # decoupled in neutral: open
    r = _launch(
        w_gbin=W_CRUISE,
        ratio=0.0,
        prev=0.5,
        engine_speed_radps=low,
        c1_locked=True,
        engine_running=False,
    )
    assert r == (0.5, None)


# --- C0 locked, engine connected ------------------------------------------------------------------

LOCKED = {"c1_locked": True, "engine_running": True, "c0_locked": True}


def test_locked_opens_before_a_running_engine_stalls_only() -> None:
    low = _down(1.05 * C.stall_radps)
    kw = {**LOCKED, "engine_speed_radps": low}
    assert _launch(w_gbin=W_CRUISE, accel_on=True, demand_nm=500.0, **kw) == OPEN
    edge = {**LOCKED, "engine_speed_radps": 1.05 * C.stall_radps}
    assert _launch(w_gbin=W_CRUISE, accel_on=True, demand_nm=500.0, **edge) == LOCK
    # an engine not (yet) running reading that low is not being dragged down: kept
    kw = {**kw, "engine_running": False}
    assert _launch(w_gbin=W_CRUISE, accel_on=True, demand_nm=500.0, **kw) == LOCK


def test_locked_coasting_below_idle_opens_only_with_the_accelerator_released() -> None:
    w = _down(C.idle_radps)
    kw = {**LOCKED, "engine_speed_radps": w}
    assert _launch(w_gbin=w, accel_on=False, **kw) == OPEN
    assert _launch(w_gbin=w, accel_on=True, demand_nm=50.0, **kw) == LOCK  # may run coupled
    for w in (C.idle_radps, _up(C.idle_radps)):
        assert _launch(w_gbin=w, accel_on=False, **{**LOCKED, "engine_speed_radps": w}) == LOCK


def test_locked_below_idle_with_too_little_demand_opens() -> None:
    w = C.idle_radps - 2.0 * C.slip_tol_radps
    kw = {**LOCKED, "engine_speed_radps": w}
    assert _launch(w_gbin=w, accel_on=True, demand_nm=_down(C.coupled_min_nm), **kw) == OPEN
    assert _launch(w_gbin=w, accel_on=True, demand_nm=C.coupled_min_nm, **kw) == LOCK
    # a stopped engine that may not run there: the dead-engine rule (open)
    assert _launch(w_gbin=w, accel_on=True, **{**kw, "engine_running": False}) == OPEN


def test_locked_lugging_not_below_1_02_x_stall() -> None:
    big = C.coupled_min_nm
    edge = 1.02 * C.stall_radps
    for w in (_down(edge), C.stall_radps):
        kw = {**LOCKED, "engine_speed_radps": 1.1 * C.stall_radps}
        assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw) == OPEN, w
    for w in (edge, _up(edge)):
        kw = {**LOCKED, "engine_speed_radps": 1.1 * C.stall_radps}
        assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw) == LOCK, w


# --- slipping -------------------------------------------------------------------------------

SLIP = {"c1_locked": True, "engine_running": True, "c0_locked": False}
W_LAUNCH = 0.3 * C.idle_radps


def test_slipping_lets_go_while_a_clutch_is_released() -> None:
    kw = {**SLIP, "engine_speed_radps": C.launch_radps, "accel_pedal": 0.5}
    assert _launch(w_gbin=W_LAUNCH, accel_on=True, demand_nm=500.0, releasing=True, **kw) == OPEN
    assert _launch(w_gbin=W_LAUNCH, accel_on=True, demand_nm=500.0, **kw)[1] is not None


def test_slipping_held_down_to_accel_off_only_when_already_applied() -> None:
    mid = 0.5 * (C.accel_on + C.accel_off)
    kw = {**SLIP, "engine_speed_radps": C.launch_radps, "accel_pedal": mid}
    for prev in (1e-3, 0.5, 1.0):
        assert _launch(w_gbin=W_LAUNCH, prev=prev, demand_nm=50.0, **kw)[1] is not None, prev
    assert _launch(w_gbin=W_LAUNCH, prev=0.0, demand_nm=50.0, **kw) == OPEN
    kw["accel_pedal"] = C.accel_off
    assert _launch(w_gbin=W_LAUNCH, prev=0.5, demand_nm=50.0, **kw)[1] is not None
    kw["accel_pedal"] = _down(C.accel_off)
    assert _launch(w_gbin=W_LAUNCH, prev=0.5, demand_nm=50.0, **kw) == OPEN
    # pressed (accel_on): slips from an open clutch
    assert _launch(w_gbin=W_LAUNCH, prev=0.0, accel_on=True, demand_nm=50.0, **kw)[1] is not None


def test_slipping_locks_in_sync_to_the_tolerance_both_sides() -> None:
    w = 56.0  # above stall; lugging there takes the coupled minimum demand
    hi, lo, beyond_hi, beyond_lo = _tol_edges(w)
    big = C.coupled_min_nm
    for we in (hi, lo, w):
        kw = {**SLIP, "engine_speed_radps": we}
        assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw) == LOCK, we
    for we in (beyond_hi, beyond_lo):
        kw = {**SLIP, "engine_speed_radps": we}
        assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw)[1] is not None, we


def test_slipping_locks_only_from_the_stall_speed_and_where_it_may_run_coupled() -> None:
    big = C.coupled_min_nm
    for w in (C.stall_radps, _up(C.stall_radps)):
        kw = {**SLIP, "engine_speed_radps": w}
        assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw) == LOCK, w
    w = _down(C.stall_radps)
    kw = {**SLIP, "engine_speed_radps": w}
    assert _launch(w_gbin=w, accel_on=True, demand_nm=big, **kw)[1] is not None
    # in sync above stall but too little demand to run coupled below idle: slips on
    w = C.idle_radps - 2.0 * C.slip_tol_radps
    kw = {**SLIP, "engine_speed_radps": w}
    assert _launch(w_gbin=w, accel_on=True, demand_nm=_down(big), **kw)[1] is not None


def _expected(we: float, demand_nm: float, c: CompiledCalibration = C) -> tuple[float, float]:
    """The documented launch capacity and throttle (module docstring)."""
    wot = c.wot_nm_at(we)
    lug = min(1.0, max(0.0, (we - c.stall_radps) / (c.launch_radps - c.stall_radps)))
    clutch_nm = min(c.launch_gain * demand_nm, 0.9 * wot * lug)
    cap = min(1.0, max(0.02, clutch_nm / c.c0_capacity_nm))
    tq = (
        cap * c.c0_capacity_nm
        + c.engine_inertia_kgm2 * c.engine_bw * (c.launch_radps - we)
        + c.drag_nm_at(we)
    )
    return cap, (min(1.0, max(0.0, tq / wot)) if wot > 1.0 else 0.0)


FRACTIONS = [-0.5, 0.0, 0.25, 0.5, 0.9, 1.0, 1.4]
DEMANDS = [10.0, 200.0, 700.0, 3000.0, 6000.0]


@pytest.mark.parametrize("fraction", FRACTIONS)
@pytest.mark.parametrize("demand_nm", DEMANDS)
def test_slip_capacity_and_throttle_for_known_inputs(fraction: float, demand_nm: float) -> None:
    """fraction: where the engine is between its stall (0) and launch (1) speeds."""
    we = C.stall_radps + fraction * (C.launch_radps - C.stall_radps)
    cap, thr = _launch(
        w_gbin=W_LAUNCH, accel_on=True, demand_nm=demand_nm, engine_speed_radps=we, **SLIP
    )
    exp_cap, exp_thr = _expected(we, demand_nm)
    assert cap == pytest.approx(exp_cap, rel=1e-12)
    assert thr == pytest.approx(exp_thr, rel=1e-12, abs=1e-15)


def test_slip_capacity_limits() -> None:
    we = C.launch_radps
    wot = C.wot_nm_at(we)
    # a small demand: the demand itself
    cap, _ = _launch(w_gbin=W_LAUNCH, accel_on=True, demand_nm=400.0, engine_speed_radps=we, **SLIP)
    assert cap == pytest.approx(400.0 / C.c0_capacity_nm, rel=1e-12)
    # a large one: 0.9 x WOT at the launch speed and above
    for w in (we, we + 10.0):
        cap, _ = _launch(
            w_gbin=W_LAUNCH, accel_on=True, demand_nm=5000.0, engine_speed_radps=w, **SLIP
        )
        assert cap == pytest.approx(0.9 * C.wot_nm_at(w) / C.c0_capacity_nm, rel=1e-12)
    assert 0.9 * wot < C.c0_capacity_nm
    # at or below stall speed: the least capacity
    for w in (C.stall_radps, C.stall_radps - 5.0):
        cap, thr = _launch(
            w_gbin=W_LAUNCH, accel_on=True, demand_nm=5000.0, engine_speed_radps=w, **SLIP
        )
        assert cap == 0.02
        assert thr == pytest.approx(_expected(w, 5000.0)[1], rel=1e-12)
        assert thr > 0.9  # far below the launch speed: (nearly) full throttle


def test_slip_capacity_never_beyond_full() -> None:
    """A big engine on a small clutch: the capacity stops at 1."""
    c = CompiledCalibration.from_calibration(set_by_path(CAL, "vehicle.c0_capacity_nm", 200.0))
    cap, _ = _launch(
        c=c,
        w_gbin=W_LAUNCH,
        accel_on=True,
        demand_nm=5000.0,
        engine_speed_radps=c.launch_radps,
        **SLIP,
    )
    assert cap == 1.0


def test_slip_throttle_closes_above_the_launch_speed() -> None:
    we = C.launch_radps + 60.0
    _, thr = _launch(w_gbin=W_LAUNCH, accel_on=True, demand_nm=10.0, engine_speed_radps=we, **SLIP)
    assert thr == 0.0


def _flat_wot(nm: float) -> CompiledCalibration:
    n = len(CAL.vehicle.engine_speed_axis_rpm)
    return CompiledCalibration.from_calibration(
        set_by_path(CAL, "vehicle.engine_wot_torque_nm", [nm] * n)
    )


def test_slip_throttle_without_engine_torque_is_zero() -> None:
    """At the launch speed the clutch torque and the drag need throttle: none from an engine
    map with 1 N m or less there, the law's throttle above it."""
    for nm in (0.0, 1.0):
        c = _flat_wot(nm)
        we = c.launch_radps
        _, thr = _launch(
            c=c, w_gbin=W_LAUNCH, accel_on=True, demand_nm=10.0, engine_speed_radps=we, **SLIP
        )
        assert thr == 0.0, nm
    for nm in (_up(1.0), 1.5, 2.0):
        c = _flat_wot(nm)
        we = c.launch_radps
        _, thr = _launch(
            c=c, w_gbin=W_LAUNCH, accel_on=True, demand_nm=10.0, engine_speed_radps=we, **SLIP
        )
        assert thr == _expected(we, 10.0, c)[1] == 1.0, nm
