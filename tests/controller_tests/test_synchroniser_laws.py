"""The synchronisers' laws (controller/synchronisers.py) against their closed forms.

- ``pm_loaded``: displacement = inertia * pm_bw * (target - now) / kdp, within [-1, 1];
- ``engine_governor``: throttle = (I_e * engine_bw * (target - we) + drag(we)) / wot(we) within
  [0, 1], none when the engine has (next to) no full-load torque at that speed (<= 1 N m);
- C1 by the P/M through the locked C2: ``pm_loaded`` on the ring with the sun's inertia
  reflected (I_pm + beta^2 I_e) minus the feed-forward of the ring torque that holds the sun
  against its drag (``T_r = -beta T_drag``, PHYSICS.md section 3);
- C0 by the P/M through the locked coupler: ``pm_loaded`` on the whole coupler plus the engine's
  drag feed-forward towards the target (``+ff`` when the gearbox input is faster, else ``-ff``);
- ``pm_free`` (C2 open): lag-predicted speed (one ``pm_displacement_lag_s`` ahead from the
  measured acceleration, none on its first tick), PI with the integral clamped to
  ``sync_max_displacement``, the P/M's friction feed-forward (``pm_loss_feedforward``, signed by
  the target when the target is more than 1 rad/s from zero), all within
  ``sync_max_displacement``; its integral and prediction start afresh whenever C2 stops being
  synchronised.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.derived import Derived
from controller.modes import Clutch
from controller.synchronisers import Synchronisers, engine_governor, pm_loaded

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
KDP = C.pm_max_ring_nm(FRAME.accumulator_pressure_pa)  # about 900 N m
C0, C1, C2 = [True, False, False], [False, True, False], [False, False, True]


def _step(
    s: Synchronisers,
    syncing: list[bool],
    c: CompiledCalibration = C,
    c2_target: Clutch = Clutch.ON,
    kdp: float | None = None,
    engine_wanted: bool = False,
    **frame: object,
) -> tuple[Outputs, Derived]:
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, c)
    if kdp is not None:
        d.kdp = kdp
    o = Outputs()
    o.engine_wanted = engine_wanted
    s.step(c, f, d, o, syncing, c2_target)
    return o, d


def _once(syncing: list[bool], **kw: object) -> tuple[Outputs, Derived]:
    return _step(Synchronisers(), syncing, **kw)  # type: ignore[arg-type]


def _close(a: float | None, b: float) -> bool:
    return a is not None and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


# --- pm_loaded, engine_governor ------------------------------------------------------------


def test_pm_loaded_closed_form_and_both_saturations() -> None:
    x = pm_loaded(C, 60.0, 50.0, 800.0, 2.0)
    assert _close(x, 2.0 * C.pm_bw * 10.0 / 800.0) and 0.0 < x < 1.0
    assert _close(pm_loaded(C, 50.0, 60.0, 800.0, 2.0), -x)
    assert pm_loaded(C, 1.0e4, 0.0, 100.0, 2.0) == 1.0
    assert pm_loaded(C, -1.0e4, 0.0, 100.0, 2.0) == -1.0


def test_engine_governor_closed_form_between_the_limits() -> None:
    we = 1.5 * C.idle_radps
    target = we + 5.0
    tq = C.engine_inertia_kgm2 * C.engine_bw * 5.0 + C.drag_nm_at(we)
    throttle = engine_governor(C, target, we)
    assert _close(throttle, tq / C.wot_nm_at(we)) and 0.0 < throttle < 1.0


@pytest.mark.parametrize(
    ("wot_nm", "gives_throttle"),
    [(0.5, False), (1.0, False), (math.nextafter(1.0, 2.0), True), (1.5, True), (3.0, True)],
)
def test_engine_governor_needs_more_than_1_nm_of_full_load_torque(
    wot_nm: float, gives_throttle: bool
) -> None:
    c = replace(C, wot_nm=(wot_nm,) * len(C.wot_nm))
    # far below the target: the governor asks for all there is
    throttle = engine_governor(c, c.idle_radps, 0.5 * c.idle_radps)
    assert throttle == (1.0 if gives_throttle else 0.0)


# --- C1 -----------------------------------------------------------------------------------

C1_PM = {"c1_locked": False, "c2_locked": True, "engine_running": False}


def test_c1_by_the_engine_needs_it_running_and_wanted() -> None:
    # C2 open: only the engine could synchronise C1
    kw = {**C1_PM, "c2_locked": False}
    for running, wanted in ((True, False), (False, True), (False, False)):
        o, _ = _once(C1, engine_wanted=wanted, **{**kw, "engine_running": running})
        assert o.throttle_sync is None and o.x_sync is None, (running, wanted)
    o, _ = _once(C1, engine_wanted=True, **{**kw, "engine_running": True})
    assert o.throttle_sync == engine_governor(
        C, FRAME.carrier_speed_radps, FRAME.engine_speed_radps
    )
    # running but not wanted, C2 locked: the P/M does it
    o, _ = _once(C1, engine_wanted=False, **{**C1_PM, "engine_running": True})
    assert o.throttle_sync is None and o.x_sync is not None


def test_c1_by_the_pm_closed_form_with_the_sun_drag_feed_forward() -> None:
    we, wc, wr = C.idle_radps, 100.0, 97.0
    o, d = _once(C1, engine_speed_radps=we, carrier_speed_radps=wc, ring_speed_radps=wr, **C1_PM)
    inertia = C.pm_inertia_kgm2 + C.beta**2 * C.engine_inertia_kgm2
    expected = inertia * C.pm_bw * (wc - wr) / d.kdp - C.beta * C.drag_nm_at(we) / d.kdp
    assert -1.0 < expected < 1.0 and expected != 0.0
    assert _close(o.x_sync, expected)
    assert o.throttle_sync is None


def test_c1_by_the_pm_saturates_at_full_displacement_both_ways() -> None:
    # far below the carrier: the proportional part saturates at +1, the sun's drag comes off it
    o, d = _once(C1, carrier_speed_radps=300.0, ring_speed_radps=0.0, **C1_PM)
    assert _close(o.x_sync, 1.0 - C.beta * C.drag_nm_at(FRAME.engine_speed_radps) / d.kdp)
    # far above: -1 and the drag's feed-forward beyond it, clamped to full displacement
    o, _ = _once(C1, carrier_speed_radps=0.0, ring_speed_radps=300.0, **C1_PM)
    assert o.x_sync == -1.0


def test_c1_by_the_pm_at_a_small_but_positive_capacity() -> None:
    o, _ = _once(C1, kdp=0.5, **C1_PM)
    assert o.x_sync is not None and abs(o.x_sync) == 1.0  # saturated, but there


# --- C0 -----------------------------------------------------------------------------------

C0_PM = {"c1_locked": True, "c2_locked": True, "engine_running": False, "engine_speed_radps": 0.0}


def _c0_expected(d: Derived, wc: float, we: float) -> float:
    ff = C.drag_nm_at(we) / d.kdp
    inertia = C.pm_inertia_kgm2 + C.engine_inertia_kgm2
    # and the integral's first tick (a fresh synchroniser)
    xi = C.pm_ki * (d.w_gbin - wc) * C.dt_s
    return inertia * C.pm_bw * (d.w_gbin - wc) / d.kdp + (ff if d.w_gbin > wc else -ff) + xi


def test_c0_by_the_pm_closed_form_with_the_drag_towards_the_target() -> None:
    _, d = _once(C0, **C0_PM)
    w_gbin = d.w_gbin
    for wc in (w_gbin - 3.0, w_gbin + 3.0):
        o, d = _once(C0, carrier_speed_radps=wc, **C0_PM)
        expected = _c0_expected(d, wc, 0.0)
        assert -1.0 < expected < 1.0
        assert _close(o.x_sync, expected), wc
        assert o.x_sync is not None and (o.x_sync > 0.0) == (wc < w_gbin)


def test_c0_by_the_pm_integrates_a_steady_slip_and_starts_afresh() -> None:
    """A load the feed-forward does not know (the auxiliaries' belt torque: trip-12-0216 settled
    100 rpm short under the P law alone): the integral grows by pm_ki x slip x dt a tick, up to
    sync_max_displacement, and is gone once C0 is no longer being synchronised."""
    s = Synchronisers()
    _, d = _once(C0, **C0_PM)
    wc = d.w_gbin - 10.0
    x = []
    for _ in range(3):
        o, _ = _step(s, C0, carrier_speed_radps=wc, **C0_PM)
        x.append(o.x_sync)
    step = C.pm_ki * 10.0 * C.dt_s
    assert step > 0.0
    assert _close(x[1] - x[0], step) and _close(x[2] - x[1], step)
    for _ in range(int(2 * C.sync_x_max / step) + 10):
        _step(s, C0, carrier_speed_radps=wc, **C0_PM)
    assert s.c0_i == C.sync_x_max
    _step(s, [False, False, False], carrier_speed_radps=wc, **C0_PM)
    assert s.c0_i == 0.0 and not s.c0_i_active
    o, _ = _step(s, C0, carrier_speed_radps=wc, **C0_PM)
    assert _close(o.x_sync, x[0])


def test_c0_by_the_pm_feed_forward_sign_at_and_beside_the_target() -> None:
    _, d = _once(C0, **C0_PM)
    w_gbin = d.w_gbin
    ff = C.drag_nm_at(0.0) / d.kdp
    # the carrier exactly at the gearbox input speed: not below it, the feed-forward is -ff
    o, _ = _once(C0, carrier_speed_radps=w_gbin, **C0_PM)
    assert o.x_sync == -ff
    # one floating-point step below it: +ff (the P part is next to nothing)
    o, _ = _once(C0, carrier_speed_radps=math.nextafter(w_gbin, 0.0), **C0_PM)
    assert _close(o.x_sync, ff)


def test_c0_by_the_pm_saturates_at_full_displacement_both_ways() -> None:
    o, _ = _once(C0, carrier_speed_radps=-40.0, **C0_PM)
    assert o.x_sync == 1.0
    o, _ = _once(C0, carrier_speed_radps=300.0, **C0_PM)
    assert o.x_sync == -1.0


def test_c0_by_the_pm_at_a_small_but_positive_capacity() -> None:
    o, _ = _once(C0, kdp=0.5, **C0_PM)
    assert o.x_sync is not None and abs(o.x_sync) == 1.0


def test_c0_by_the_engine_governs_to_the_gearbox_input_speed() -> None:
    kw = {**C0_PM, "engine_running": True, "engine_speed_radps": C.idle_radps}
    o, d = _once(C0, engine_wanted=True, **kw)
    assert o.x_sync is None
    assert o.throttle_sync == engine_governor(C, d.w_gbin, C.idle_radps)
    # C1 open: neither the engine nor the P/M reaches C0
    o, _ = _once(C0, engine_wanted=True, **{**kw, "c1_locked": False})
    assert o.x_sync is None and o.throttle_sync is None


def test_c0_synchronised_in_an_overall_ratio_below_one() -> None:
    # gear ratios down to 0.3 and a final drive of 1 are valid: an overall ratio of 0.5
    c = replace(C, gear_ratios=(0.5,) * len(C.gear_ratios), final_drive=1.0)
    o, d = _once(C0, c=c, **C0_PM)
    assert d.ratio == 0.5
    assert o.x_sync is not None


def test_c1_before_c0() -> None:
    o, _ = _once([True, True, False], **C1_PM)
    o1, _ = _once(C1, **C1_PM)
    assert o.x_sync == o1.x_sync


# --- pm_free (C2 open) --------------------------------------------------------------------

C2_FREE = {"c2_locked": False, "ring_speed_radps": 50.0, "pm_speed_radps": 40.0}


def _first_tick(wr: float, wpm: float, kdp: float = KDP) -> float:
    err = wr - wpm
    xi = min(max(C.pm_ki * err * C.dt_s, -C.sync_x_max), C.sync_x_max)
    ff = C.pm_loss_x if wr > 1.0 else (-C.pm_loss_x if wr < -1.0 else 0.0)
    x = C.pm_inertia_kgm2 * C.pm_bw * err / kdp + xi + ff
    return min(max(x, -C.sync_x_max), C.sync_x_max)


def test_pm_free_first_tick_closed_form() -> None:
    for wr, wpm in ((50.0, 40.0), (-50.0, -40.0), (40.0, 50.0)):
        expected = _first_tick(wr, wpm)
        assert abs(expected) < C.sync_x_max
        o, _ = _once(C2, ring_speed_radps=wr, pm_speed_radps=wpm, c2_locked=False)
        assert _close(o.x_sync, expected), (wr, wpm)


def test_pm_free_second_tick_predicts_one_lag_ahead_and_integrates() -> None:
    s = Synchronisers()
    wr, w1, w2 = 50.0, 40.0, 41.0
    _step(s, C2, ring_speed_radps=wr, pm_speed_radps=w1, c2_locked=False)
    xi1 = C.pm_ki * (wr - w1) * C.dt_s
    o, _ = _step(s, C2, ring_speed_radps=wr, pm_speed_radps=w2, c2_locked=False)
    accel = (w2 - w1) / C.dt_s
    err = wr - (w2 + accel * C.pm_lag_s)
    xi = xi1 + C.pm_ki * err * C.dt_s
    expected = C.pm_inertia_kgm2 * C.pm_bw * err / KDP + xi + C.pm_loss_x
    assert err < 0.0 < wr - w2  # the prediction sees the overshoot coming
    assert abs(expected) < C.sync_x_max
    assert _close(o.x_sync, expected)


def test_pm_free_integral_clamped_both_ways_and_unwinds_at_once() -> None:
    for sign in (1.0, -1.0):
        s = Synchronisers()
        kw = {"c2_locked": False, "ring_speed_radps": sign * 300.0, "pm_speed_radps": 0.0}
        n = math.ceil(C.sync_x_max / (C.pm_ki * 300.0 * C.dt_s)) + 5
        for _ in range(n):
            o, _ = _step(s, C2, **kw)  # type: ignore[arg-type]
            assert o.x_sync is not None and abs(o.x_sync) <= C.sync_x_max
        assert o.x_sync == sign * C.sync_x_max
        assert s.pm_i == sign * C.sync_x_max  # not beyond: anti-windup
        # the error reverses: the integral comes off its clamp on the next tick
        _step(s, C2, c2_locked=False, ring_speed_radps=-sign * 300.0, pm_speed_radps=0.0)
        assert abs(s.pm_i) < C.sync_x_max


@pytest.mark.parametrize(
    ("w_target", "ff_sign"),
    [
        (0.0, 0.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (math.nextafter(1.0, 2.0), 1.0),
        (math.nextafter(-1.0, -2.0), -1.0),
        (50.0, 1.0),
        (-50.0, -1.0),
    ],
)
def test_pm_free_friction_feed_forward_beyond_1_radps(w_target: float, ff_sign: float) -> None:
    # the shaft at its target: no P and no I part, the feed-forward alone
    o, _ = _once(C2, c2_locked=False, ring_speed_radps=w_target, pm_speed_radps=w_target)
    assert o.x_sync == ff_sign * C.pm_loss_x


def test_pm_free_without_capacity_commands_nothing() -> None:
    o, _ = _once(C2, kdp=0.0, **C2_FREE)
    assert o.x_sync == 0.0
    o, _ = _once(C2, kdp=0.5, **C2_FREE)
    assert o.x_sync == C.sync_x_max


def test_pm_free_starts_afresh_after_c2_stops_syncing() -> None:
    s = Synchronisers()
    for _ in range(20):
        _step(s, C2, **C2_FREE)  # type: ignore[arg-type]
    assert s.pm_i > 0.0
    # C2 no longer synchronised for a tick (the P/M shaft meanwhile elsewhere)
    o, _ = _step(s, [False, False, False], c2_locked=False, pm_speed_radps=10.0)
    assert o.x_sync is None and o.throttle_sync is None
    # synchronised again: no integral and no acceleration carried over
    o, _ = _step(s, C2, **C2_FREE)  # type: ignore[arg-type]
    fresh, _ = _once(C2, **C2_FREE)
    assert o.x_sync == fresh.x_sync == _first_tick(50.0, 40.0)
    # and after a key cycle
    for _ in range(20):
        _step(s, C2, **C2_FREE)  # type: ignore[arg-type]
    s.reset()
    o, _ = _step(s, C2, **{**C2_FREE, "pm_speed_radps": 30.0})  # type: ignore[arg-type]
    assert _close(o.x_sync, _first_tick(50.0, 30.0))
