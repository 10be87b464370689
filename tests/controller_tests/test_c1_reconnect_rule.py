"""C1 reconnection (controller/control_laws.py, c1_reconnect) and a tick's default outputs
(Outputs.begin).

A C1 to be locked (ON) with the P/M declutched (C2 OFF) and C1 not yet locked is asked for
only when the engine can synchronise it (C0 locked, a forward gear, the gearbox input at
``idle - slip tolerance`` or above) or when engine and carrier are both at rest (engine below
3 rad/s, carrier within the slip tolerance of zero, either way). Otherwise C1 is held (HOLD:
no lock timeout), C0 and C2 keep their targets, the engine is not wanted and ``reconnect`` is
set; at standstill the idling engine is also stopped (no fuel, ENGINE_STOPPING). Targets with
C1 not ON, C2 not OFF or C1 already locked pass unchanged.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import Mode, SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, c1_reconnect
from controller.derived import Derived
from controller.modes import Clutch
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
ON, OFF, HOLD, LAUNCH = Clutch.ON, Clutch.OFF, Clutch.HOLD, Clutch.LAUNCH
TOL = C.slip_tol_radps
EDGE = C.idle_radps - TOL  # lowest gearbox input the engine can synchronise C1 at
WANTED = (LAUNCH, ON, OFF)  # engine drive's targets


def _down(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _up(v: float) -> float:
    return math.nextafter(v, math.inf)


# a frame where nothing lets C1 be asked for: C0 open, engine and carrier turning
BLOCKED = replace(
    FRAME,
    c1_locked=False,
    c0_locked=False,
    engine_running=True,
    engine_speed_radps=C.idle_radps,
    carrier_speed_radps=30.0,
)


def _reconnect(
    targets: tuple[Clutch, Clutch, Clutch] = WANTED,
    mode: Mode = Mode.ENGINE_DRIVE,
    w_gbin: float = 0.5 * C.idle_radps,
    ratio: float | None = None,
    **frame: object,
) -> tuple[tuple[Clutch, Clutch, Clutch], Outputs]:
    f: SensorFrame = replace(BLOCKED, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    d.w_gbin = w_gbin
    if ratio is not None:
        d.ratio = ratio
    o = Outputs()
    o.begin(0.0)
    o.engine_wanted = True
    o.fuel = True
    o.sub = SubState.IDLING
    return c1_reconnect(mode, f, C, d, o, targets), o


def _withheld(r: tuple[tuple[Clutch, Clutch, Clutch], Outputs], targets=WANTED) -> bool:  # type: ignore[no-untyped-def]
    out, o = r
    return out == (targets[0], HOLD, targets[2]) and o.reconnect and not o.engine_wanted


def _asked(r: tuple[tuple[Clutch, Clutch, Clutch], Outputs], targets=WANTED) -> bool:  # type: ignore[no-untyped-def]
    out, o = r
    return out == targets and not o.reconnect and o.engine_wanted


def test_withheld_when_the_engine_cannot_synchronise_it() -> None:
    r = _reconnect()
    assert _withheld(r)
    assert r[1].fuel and r[1].sub is SubState.IDLING  # outside standstill: the law's business


@pytest.mark.parametrize(
    "targets", [(LAUNCH, ON, OFF), (OFF, ON, OFF), (ON, ON, OFF), (HOLD, ON, OFF)]
)
def test_withheld_keeps_the_other_targets(targets: tuple[Clutch, Clutch, Clutch]) -> None:
    assert _withheld(_reconnect(targets), targets)


@pytest.mark.parametrize(
    "targets",
    [
        (LAUNCH, OFF, OFF),
        (LAUNCH, HOLD, OFF),
        (OFF, ON, ON),
        (ON, ON, ON),
        (ON, OFF, ON),
        (OFF, ON, HOLD),
        (LAUNCH, HOLD, HOLD),
        (ON, ON, LAUNCH),
    ],
)
def test_only_c1_on_with_c2_off_is_considered(targets: tuple[Clutch, Clutch, Clutch]) -> None:
    assert _asked(_reconnect(targets), targets)


def test_an_already_locked_c1_passes() -> None:
    assert _asked(_reconnect(c1_locked=True))


def test_at_standstill_the_idling_engine_is_stopped() -> None:
    out, o = _reconnect((OFF, ON, OFF), mode=Mode.STANDSTILL)
    assert out == (OFF, HOLD, OFF) and o.reconnect
    assert not o.fuel and not o.engine_wanted and o.sub is SubState.ENGINE_STOPPING


def test_the_engine_synchronises_it_from_idle_less_the_tolerance() -> None:
    for w in (EDGE, _up(EDGE), 2.0 * C.idle_radps):
        assert _asked(_reconnect(c0_locked=True, w_gbin=w)), w
    assert _withheld(_reconnect(c0_locked=True, w_gbin=_down(EDGE)))


def test_engine_synchronisation_needs_c0_locked_and_a_gear() -> None:
    w = 2.0 * C.idle_radps
    assert _withheld(_reconnect(c0_locked=False, w_gbin=w))
    assert _withheld(_reconnect(c0_locked=True, w_gbin=w, ratio=0.0))
    for ratio in (0.35, 1.0, 12.0):
        assert _asked(_reconnect(c0_locked=True, w_gbin=w, ratio=ratio)), ratio


def test_both_at_rest_asks_for_it() -> None:
    rest = {"engine_running": False, "engine_speed_radps": 0.0}
    for carrier in (0.0, TOL, -TOL, 0.5 * TOL):
        assert _asked(_reconnect(carrier_speed_radps=carrier, **rest)), carrier  # type: ignore[arg-type]
    for carrier in (_up(TOL), _down(-TOL)):
        assert _withheld(_reconnect(carrier_speed_radps=carrier, **rest)), carrier  # type: ignore[arg-type]
    for we in (0.0, 2.9, _down(3.0)):
        assert _asked(_reconnect(carrier_speed_radps=0.0, engine_speed_radps=we)), we
    for we in (3.0, _up(3.0), 10.0):
        assert _withheld(_reconnect(carrier_speed_radps=0.0, engine_speed_radps=we)), we
    # the carrier turning with the engine at rest: withheld
    assert _withheld(_reconnect(carrier_speed_radps=30.0, engine_speed_radps=0.0))


def test_a_tick_begins_with_nothing_commanded_but_the_pedal_brake() -> None:
    o = Outputs()
    o.sub, o.throttle, o.fuel, o.start, o.x = SubState.FIRING, 0.7, True, True, 0.4
    o.friction, o.x_sync, o.throttle_sync, o.reconnect = 9.0, 0.1, 0.2, True
    o.begin(321.0)
    assert o.sub is SubState.ACTIVE
    assert (o.throttle, o.fuel, o.start, o.x, o.reconnect) == (0.0, False, False, 0.0, False)
    assert o.friction == 321.0 and o.x_sync is None and o.throttle_sync is None
