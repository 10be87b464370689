"""The synchronisers (controller/synchronisers.py): who brings a clutch to sync, and when the
P/M may (C2 locked and kept, capacity at this pressure)."""

from __future__ import annotations

from dataclasses import replace

from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.derived import Derived
from controller.modes import Clutch
from controller.synchronisers import Synchronisers

C = CompiledCalibration.from_calibration(load_calibration("baseline"))


def _sync(
    syncing: list[bool],
    c2_target: Clutch = Clutch.ON,
    kdp: float | None = None,
    engine_wanted: bool = False,
    **frame: object,
) -> Outputs:
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    if kdp is not None:
        d.kdp = kdp
    o = Outputs()
    o.engine_wanted = engine_wanted
    Synchronisers().step(C, f, d, o, syncing, c2_target)
    return o


# C0 to synchronise, the carrier below the gearbox input, the engine stopped on the coupler
C0_SYNC = {
    "c1_locked": True,
    "c2_locked": True,
    "engine_running": False,
    "carrier_speed_radps": 10.0,
}


def test_c0_synchronised_by_the_pm_through_the_locked_coupler() -> None:
    o = _sync([True, False, False], **C0_SYNC)
    assert o.x_sync is not None and 0.0 < o.x_sync <= 1.0  # speeding the carrier up
    assert o.throttle_sync is None


def test_c0_not_synchronised_by_the_pm_without_c2_or_capacity() -> None:
    assert _sync([True, False, False], **{**C0_SYNC, "c2_locked": False}).x_sync is None
    assert _sync([True, False, False], **{**C0_SYNC, "c1_locked": False}).x_sync is None
    assert _sync([True, False, False], c2_target=Clutch.OFF, **C0_SYNC).x_sync is None
    assert _sync([True, False, False], kdp=0.0, **C0_SYNC).x_sync is None


def test_c0_synchronised_by_the_running_engine_when_wanted() -> None:
    kw = {**C0_SYNC, "engine_running": True, "engine_speed_radps": 10.0}
    o = _sync([True, False, False], engine_wanted=True, **kw)
    assert o.throttle_sync is not None and o.x_sync is None
    # not wanted: the P/M does it
    o = _sync([True, False, False], engine_wanted=False, **kw)
    assert o.throttle_sync is None and o.x_sync is not None


def test_c0_not_synchronised_in_neutral() -> None:
    o = _sync([True, False, False], gear=0, **C0_SYNC)
    assert o.x_sync is None and o.throttle_sync is None


# C1 to synchronise: C2 locked, C1 open, the engine below the carrier
C1_SYNC = {"c1_locked": False, "c2_locked": True, "engine_running": False}


def test_c1_synchronised_by_the_pm_through_the_ring() -> None:
    o = _sync([False, True, False], **C1_SYNC)
    assert o.x_sync is not None and -1.0 <= o.x_sync <= 1.0
    assert _sync([False, True, False], **{**C1_SYNC, "c2_locked": False}).x_sync is None
    assert _sync([False, True, False], c2_target=Clutch.OFF, **C1_SYNC).x_sync is None
    assert _sync([False, True, False], kdp=0.0, **C1_SYNC).x_sync is None


def test_c1_synchronised_by_the_running_engine_when_wanted() -> None:
    kw = {**C1_SYNC, "engine_running": True}
    o = _sync([False, True, False], engine_wanted=True, **kw)
    assert o.throttle_sync is not None and o.x_sync is None


def test_engine_governor_throttle() -> None:
    from controller.synchronisers import engine_governor

    we = 1.5 * C.idle_radps
    # at its target: the drag feed-forward alone
    at = engine_governor(C, we, we)
    assert at == C.drag_nm_at(we) / C.wot_nm_at(we) and 0.0 < at < 1.0
    # far above the target: closed; far below: wide open
    assert engine_governor(C, C.idle_radps, 3.0 * C.idle_radps) == 0.0
    assert engine_governor(C, 3.0 * C.idle_radps, C.idle_radps) == 1.0
    # a target below idle counts as idle
    assert engine_governor(C, 0.0, C.idle_radps) == engine_governor(C, C.idle_radps, C.idle_radps)
