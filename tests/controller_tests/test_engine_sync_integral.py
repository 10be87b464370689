"""The engine synchroniser's integral action (``Synchronisers.engine_pi``, campaign trip-12-0427).

The engine closes C1's slip (and C0's) by governing its speed to the other side's. Its law is
the drag feed-forward plus P action (``engine_governor``); the feed-forward knows only the
engine's own friction, and a load it does not know (the accessories: 40-75 N m on the bench)
leaves a steady error of load / (I_e engine_bw): 75 N m / 7.2 N m s = 10 rad/s against a
6.3 rad/s slip tolerance. C1 never locked in engine drive and CLUTCH_C1_NO_LOCK latched after
three timeouts. The integral removes that error; these tests hold it on a one-shaft engine
model with such a load, its anti-windup and its reset.
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.derived import Derived
from controller.modes import Clutch
from controller.synchronisers import Synchronisers, engine_governor

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
C1_BY_ENGINE = [False, True, False]
NOT_SYNCING = [False, False, False]
CARRIER_RADPS = 125.0  # 1,194 rpm, as in trip-12-0427 at 27 km/h in 3rd


def _tick(s: Synchronisers, we: float, syncing: list[bool] = C1_BY_ENGINE) -> float | None:
    f = replace(
        FRAME,
        engine_speed_radps=we,
        carrier_speed_radps=CARRIER_RADPS,
        c1_locked=False,
        c2_locked=False,
        engine_running=True,
    )
    d = Derived()
    d.update(f, C)
    o = Outputs()
    o.engine_wanted = True
    s.step(C, f, d, o, syncing, Clutch.OFF)
    return o.throttle_sync


def _synchronise(load_nm: float, ticks: int) -> list[float]:
    """Slip (engine - carrier, rad/s) tick by tick on I_e dw/dt = throttle wot - drag - load."""
    s = Synchronisers()
    we = CARRIER_RADPS + 15.0  # the engine above the carrier, as it comes in
    slips = []
    for _ in range(ticks):
        throttle = _tick(s, we)
        assert throttle is not None
        torque = throttle * C.wot_nm_at(we) - C.drag_nm_at(we) - load_nm
        we += torque / C.engine_inertia_kgm2 * C.dt_s
        slips.append(we - CARRIER_RADPS)
    return slips


@pytest.mark.parametrize("load_nm", [0.0, 40.0, 75.0, -40.0])
def test_the_slip_closes_within_the_lock_timeout_against_an_unknown_load(load_nm: float) -> None:
    slips = _synchronise(load_nm, C.lock_timeout_ticks)
    # within the slip tolerance well before the timeout, and it stays there
    settled = slips[C.lock_timeout_ticks // 2 :]
    assert max(abs(s) for s in settled) < C.slip_tol_radps, (load_nm, settled[:3], settled[-1])
    assert abs(slips[-1]) < 0.25 * C.slip_tol_radps


def test_without_the_integral_a_75_nm_load_keeps_the_slip_outside_the_tolerance() -> None:
    """The P law alone, for the record: why the integral is there (the steady error is
    load / (I_e engine_bw), more than the tolerance)."""
    steady = 75.0 / (C.engine_inertia_kgm2 * C.engine_bw)
    assert steady > C.slip_tol_radps


def test_the_first_tick_is_the_p_law_and_a_new_synchronisation_starts_afresh() -> None:
    s = Synchronisers()
    we = CARRIER_RADPS - 4.0
    assert _tick(s, we) == engine_governor(C, CARRIER_RADPS, we)
    assert s.engine_i == pytest.approx(C.engine_ki * 4.0 * C.dt_s)
    second = _tick(s, we)
    assert second == engine_governor(C, CARRIER_RADPS, we, s.engine_i - C.engine_ki * 4.0 * C.dt_s)
    assert second is not None and second > engine_governor(C, CARRIER_RADPS, we)
    # the synchronisation ends: the integral is dropped
    assert _tick(s, we, NOT_SYNCING) is None
    assert s.engine_i == 0.0
    assert _tick(s, we) == engine_governor(C, CARRIER_RADPS, we)


def test_the_integral_holds_while_the_throttle_is_saturated_the_way_the_error_pushes() -> None:
    s = Synchronisers()
    # far above the target: throttle closed, the error would wind the integral down: held
    assert _tick(s, 3.0 * CARRIER_RADPS) == 0.0
    assert s.engine_i == 0.0
    # far below: wide open, held too
    assert _tick(s, 0.5 * C.idle_radps) == 1.0
    assert s.engine_i == 0.0
