"""The full-load assist (controller/assist.py): in engine drive at full load, with C0 and C1
locked, C2 is synchronised and the P/M adds the torque the engine lacks (issue 12, the campaign's
vehicle-limited climbs: docs/campaign.md, Findings). Each guard at its edges, the release timer
to the tick, and the supervisor taking the assisted configuration and handing it back.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest

from controller import Mode, SupervisoryController, load_calibration
from controller.assist import (
    SPEED_BAND,
    FullLoadAssist,
    assist_carrier_nm,
    full_load_assist_holds,
    full_load_assist_wanted,
)
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.modes import ENGINE_DRIVE_ASSISTED
from controller.signals import SensorFrame

CAL = CompiledCalibration.from_calibration(load_calibration("baseline"))
CONV = CompiledCalibration.from_calibration(load_calibration("conventional"))
KMH = 1.0 / 3.6

# engine drive at 30 km/h in 3rd at full pedal, the engine running coupled (C0, C1 locked),
# C2 open with the P/M at rest, 250 bar: the pedal asks 10.3 kN m at the wheels, the engine
# gives about 7.5 (campaign trip 0467 climbing +7.7 %)
V = 30.0 * KMH
W = V / CAL.wheel_radius_m * CAL.overall_ratio(3)
FULL = SensorFrame(
    accel_pedal=1.0,
    brake_pedal=0.0,
    vehicle_speed_mps=V,
    engine_speed_radps=W,
    pm_speed_radps=0.0,
    ring_speed_radps=W,
    carrier_speed_radps=W,
    accumulator_pressure_pa=250e5,
    accumulator_gas_temperature_k=300.0,
    c0_pressure_pa=20e5,
    c1_pressure_pa=20e5,
    c2_pressure_pa=0.0,
    c0_locked=True,
    c1_locked=True,
    c2_locked=False,
    engine_running=True,
    gear=3,
    key_on=True,
)


def _d(f: SensorFrame, c: CompiledCalibration = CAL) -> Derived:
    d = Derived()
    d.update(f, c)
    return d


def _lug_edge(
    c: CompiledCalibration, at: Callable[[float], SensorFrame], lo: float, hi: float
) -> tuple[float, float]:
    """Bisect the engine speed where the frame ``at(w)`` stops being lug-limited: (last
    lug-limited, first not), to the float step."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if c.lug_limited(mid, _d(at(mid)).carrier_demand_nm):
            lo = mid
        else:
            hi = mid
    return lo, hi


def _shortfall(f: SensorFrame) -> float:
    """The carrier torque the demand asks beyond the engine's full-load torque less the
    accessories' belt torque (the rule, written out)."""
    we = f.engine_speed_radps
    return _d(f).carrier_demand_nm - (CAL.wot_nm_at(we) - CAL.accessory_nm_at(we, True))


def _at_shortfall(nm: float) -> SensorFrame:
    """FULL with the pedal that leaves a shortfall of nm (bisection on the pedal)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _shortfall(dataclasses.replace(FULL, accel_pedal=mid)) < nm:
            lo = mid
        else:
            hi = mid
    return dataclasses.replace(FULL, accel_pedal=hi)


def test_the_calibration_sets_the_assist() -> None:
    """The baseline has it on, the conventional bus (no hydraulics) never."""
    assert CAL.assist and not CONV.assist
    assert CAL.p_assist_enter_pa == pytest.approx(185e5)
    assert CAL.p_assist_min_pa == pytest.approx(170e5)
    assert CAL.assist_min_nm == 50.0
    assert CAL.assist_release_ticks == 50  # 0.5 s at 10 ms
    assert not full_load_assist_wanted(FULL, CONV, _d(FULL, CONV), False)


def test_the_assist_gives_the_shortfall_at_most_the_pms_net_torque() -> None:
    gap = _shortfall(FULL)
    assert 200.0 < gap < 400.0
    assert assist_carrier_nm(FULL, CAL, _d(FULL)) == pytest.approx(gap)
    # at 180 bar the taper; at the enter pressure all of it
    f = dataclasses.replace(FULL, accumulator_pressure_pa=CAL.p_assist_enter_pa)
    assert assist_carrier_nm(f, CAL, _d(f)) == pytest.approx(gap)
    # capped: a demand beyond the P/M's net torque (1st gear from rest to 5 km/h, 100 bar more
    # than p_min would need) gives the P/M's full displacement less its friction
    low = dataclasses.replace(FULL, accumulator_pressure_pa=CAL.p_assist_enter_pa)
    d = _d(low)
    d.carrier_demand_nm = 1.0e4
    assert assist_carrier_nm(low, CAL, d) == pytest.approx(d.kdp * (1.0 - CAL.pm_loss_x))


def test_no_assist_below_the_engines_full_load() -> None:
    f = _at_shortfall(0.0)
    assert assist_carrier_nm(f, CAL, _d(f)) == pytest.approx(0.0, abs=1e-6)
    f = dataclasses.replace(FULL, accel_pedal=0.5)
    assert assist_carrier_nm(f, CAL, _d(f)) == 0.0


@pytest.mark.parametrize("frac", [0.0, 0.25, 0.5, 1.0])
def test_the_assist_falls_linearly_to_zero_at_the_min_pressure(frac: float) -> None:
    p = CAL.p_assist_min_pa + frac * (CAL.p_assist_enter_pa - CAL.p_assist_min_pa)
    f = dataclasses.replace(FULL, accumulator_pressure_pa=p)
    assert assist_carrier_nm(f, CAL, _d(f)) == pytest.approx(frac * _shortfall(f), abs=1e-6)
    below = dataclasses.replace(FULL, accumulator_pressure_pa=CAL.p_assist_min_pa - 1e5)
    assert assist_carrier_nm(below, CAL, _d(below)) == 0.0


@pytest.mark.parametrize("frac", [0.0, 0.5, 1.0])
def test_the_assist_falls_linearly_to_zero_at_the_pm_speed_margin(frac: float) -> None:
    """Over the last SPEED_BAND of the P/M's maximum speed below pm_speed_margin x it (the
    demand held as at 30 km/h: only the ring speed changes)."""
    top = CAL.pm_speed_margin * CAL.pm_max_speed_radps
    w = top - (1.0 - frac) * SPEED_BAND * CAL.pm_max_speed_radps
    f = dataclasses.replace(FULL, ring_speed_radps=w)
    d = _d(FULL)
    gap = assist_carrier_nm(FULL, CAL, d)
    assert assist_carrier_nm(f, CAL, d) == pytest.approx((1.0 - frac) * gap, abs=1e-6)


def test_begin_edges() -> None:
    """The pressure at assist_enter_pressure, the shortfall at assist_min_torque_nm, and each
    condition of the coupled engine at full load."""
    c = CAL
    assert full_load_assist_wanted(FULL, c, _d(FULL), False)
    at = dataclasses.replace(FULL, accumulator_pressure_pa=c.p_assist_enter_pa)
    below = dataclasses.replace(FULL, accumulator_pressure_pa=c.p_assist_enter_pa - 1.0)
    assert full_load_assist_wanted(at, c, _d(at), False)
    assert not full_load_assist_wanted(below, c, _d(below), False)
    enough = _at_shortfall(c.assist_min_nm)
    short = _at_shortfall(c.assist_min_nm - 0.5)
    assert full_load_assist_wanted(enough, c, _d(enough), False)
    assert not full_load_assist_wanted(short, c, _d(short), False)
    for change in (
        {"c0_locked": False},
        {"c1_locked": False},
        {"engine_running": False},
        {"gear": 0},
        {"brake_pedal": 0.5},
        {"vehicle_speed_mps": 0.5 * c.stop_mps},
    ):
        f = dataclasses.replace(FULL, **change)  # type: ignore[arg-type]
        assert not full_load_assist_wanted(f, c, _d(f), False), change
    assert not full_load_assist_wanted(FULL, c, _d(FULL), True)  # hydraulics inhibited

    # the engine able to carry the demand with C0 locked (below it C0 launch control lets C0
    # slip, the crawl bridge's business): in 3rd at full pedal, where the engine's full-load
    # torque locked reaches the slip launch's ceiling, 0.85-0.9 x the launch speed
    def at(w: float) -> SensorFrame:
        return dataclasses.replace(
            FULL, vehicle_speed_mps=w / c.overall_ratio(3) * c.wheel_radius_m,
            engine_speed_radps=w, carrier_speed_radps=w, ring_speed_radps=w,
        )  # fmt: skip

    lo, hi = c.stall_radps * 1.1, c.launch_radps
    assert c.lug_limited(lo, _d(at(lo)).carrier_demand_nm)
    assert not c.lug_limited(hi, _d(at(hi)).carrier_demand_nm)
    lo, hi = _lug_edge(c, at, lo, hi)
    assert 0.8 * c.launch_radps < hi < 0.95 * c.launch_radps
    up, down = at(hi * (1.0 + 1e-9)), at(lo * (1.0 - 1e-9))
    assert full_load_assist_wanted(up, c, _d(up), False)
    assert not full_load_assist_wanted(down, c, _d(down), False)
    dragged = dataclasses.replace(up, engine_speed_radps=1.05 * c.stall_radps - 0.01)
    assert not full_load_assist_wanted(dragged, c, _d(dragged), False)


def test_hold_edges() -> None:
    """Held at any pressure (the torque falls to zero instead) while the ring stays below
    pm_speed_margin x the P/M's maximum speed."""
    c = CAL
    low = dataclasses.replace(FULL, accumulator_pressure_pa=c.p_assist_min_pa - 10e5)
    assert full_load_assist_holds(low, c, _d(low), False)
    top = c.pm_speed_margin * c.pm_max_speed_radps
    under = dataclasses.replace(FULL, ring_speed_radps=top - 0.01)
    over = dataclasses.replace(FULL, ring_speed_radps=top)
    assert full_load_assist_holds(under, c, _d(FULL), False)
    assert not full_load_assist_holds(over, c, _d(FULL), False)
    braking = dataclasses.replace(FULL, brake_pedal=0.5)
    assert not full_load_assist_holds(braking, c, _d(braking), False)


def test_released_after_its_ticks_below_the_min_torque_to_the_tick() -> None:
    a = FullLoadAssist()
    assert a.step(FULL, CAL, _d(FULL), False)
    weak = _at_shortfall(CAL.assist_min_nm - 1.0)
    d = _d(weak)
    n = CAL.assist_release_ticks
    held = [a.step(weak, CAL, d, False) for _ in range(n)]
    assert held == [True] * (n - 1) + [False]
    # once released, it begins again only on the begin rule
    assert not a.step(weak, CAL, d, False)
    assert a.step(FULL, CAL, _d(FULL), False)


def test_a_torque_asked_again_restarts_the_release_count() -> None:
    a = FullLoadAssist()
    a.step(FULL, CAL, _d(FULL), False)
    weak = _at_shortfall(0.0)
    n = CAL.assist_release_ticks
    for _ in range(n - 1):
        assert a.step(weak, CAL, _d(weak), False)
    assert a.step(FULL, CAL, _d(FULL), False)
    for _ in range(n - 1):
        assert a.step(weak, CAL, _d(weak), False)
    assert not a.step(weak, CAL, _d(weak), False)


def test_a_gear_change_neither_counts_nor_ends_it() -> None:
    a = FullLoadAssist()
    a.step(FULL, CAL, _d(FULL), False)
    neutral = dataclasses.replace(FULL, gear=0)
    for _ in range(3 * CAL.assist_release_ticks):
        assert a.step(neutral, CAL, _d(neutral), False)
    assert a.idle_ticks == 0


def test_ends_at_once_when_the_hold_rule_fails() -> None:
    a = FullLoadAssist()
    a.step(FULL, CAL, _d(FULL), False)
    slipping = dataclasses.replace(FULL, c0_locked=False)
    assert not a.step(slipping, CAL, _d(slipping), False)


# the supervisor's frame: 36 km/h in 3rd, above hybrid drive's speed window (hybrid_enter
# would take engine drive there first); the shortfall at full pedal about 190 N m
V_SUP = 36.0 * KMH
W_SUP = V_SUP / CAL.wheel_radius_m * CAL.overall_ratio(3)
SUP = dataclasses.replace(
    FULL, vehicle_speed_mps=V_SUP, engine_speed_radps=W_SUP, carrier_speed_radps=W_SUP,
    ring_speed_radps=W_SUP,
)  # fmt: skip


def _engine_drive(n: int, f: SensorFrame) -> list[tuple[float, float, float]]:
    """n ticks of the supervisor in engine drive on frame f: (C2 command, P/M displacement,
    throttle) per tick."""
    ctl = SupervisoryController(CAL)
    ctl._machine.set_state(Mode.ENGINE_DRIVE)
    ctl.timers.ticks_in_mode = 10 * CAL.mode_dwell_ticks
    out = []
    for _ in range(n):
        cmd, diag = ctl.step(f)
        assert Mode(diag.mode) is Mode.ENGINE_DRIVE
        out.append((cmd.c2_capacity_cmd, cmd.pm_displacement_cmd, cmd.throttle))
    return out


def test_the_supervisor_synchronises_and_locks_c2_and_gives_the_shortfall() -> None:
    assert assist_carrier_nm(SUP, CAL, _d(SUP)) > 2.0 * CAL.assist_min_nm
    # the P/M at rest: C2 is synchronised first (the P/M spun up to the ring), never applied
    # across the slip
    ticks = _engine_drive(3, SUP)
    assert all(c2 == 0.0 for c2, _, _ in ticks)
    assert all(0.0 < x <= CAL.sync_x_max for _, x, _ in ticks)
    # in sync: C2 applied; locked: the P/M's displacement for the shortfall plus its friction
    synced = dataclasses.replace(SUP, pm_speed_radps=W_SUP, c2_pressure_pa=20e5)
    assert _engine_drive(1, synced)[0][0] == 1.0
    locked = dataclasses.replace(synced, c2_locked=True)
    c2, x, throttle = _engine_drive(1, locked)[0]
    d = _d(locked)
    assert c2 == 1.0 and throttle == 1.0
    assert x == pytest.approx(assist_carrier_nm(locked, CAL, d) / d.kdp + CAL.pm_loss_x)
    assert ENGINE_DRIVE_ASSISTED[2].name == "ON"


def test_the_supervisor_keeps_c2_open_below_the_engines_full_load() -> None:
    part = dataclasses.replace(SUP, accel_pedal=0.5)
    assert all(c2 == 0.0 and x == 0.0 for c2, x, _ in _engine_drive(5, part))


def test_the_bridge_keeps_c2_while_the_locked_engine_is_lugged_and_hands_it_to_the_assist() -> None:
    """A handover to engine drive at a crawl with the engine running and C0 locked (campaign
    trip-12-0349: 560 rpm in 1st at full pedal): the crawl bridge holds C2 while, in gear, the
    locked engine is lug-limited (C0 launch control slips it), and exactly where it is not the
    full-load assist begins, so C2 passes from one to the other with no tick between; in
    neutral the bridge does not take a running coupled engine."""
    from controller.control_laws import _pm_bridge_wanted

    c = CAL

    def at(w: float, gear: int = 1) -> SensorFrame:
        return dataclasses.replace(
            FULL, gear=gear, vehicle_speed_mps=w / c.overall_ratio(gear) * c.wheel_radius_m,
            engine_speed_radps=w, carrier_speed_radps=w, ring_speed_radps=w, c2_locked=True,
        )  # fmt: skip

    lo, hi = c.stall_radps * 1.1, c.launch_radps
    lo, hi = _lug_edge(c, at, lo, hi)
    assert hi < c.launch_radps
    for w in (1.1 * c.stall_radps, lo * (1.0 - 1e-9)):
        f = at(w)
        assert _pm_bridge_wanted(f, c, _d(f), False), w
        assert not full_load_assist_wanted(f, c, _d(f), False), w
    for w in (hi * (1.0 + 1e-9), c.launch_radps):
        f = at(w)
        assert not _pm_bridge_wanted(f, c, _d(f), False), w
        assert full_load_assist_wanted(f, c, _d(f), False), w
    neutral = dataclasses.replace(at(lo), gear=0)
    assert not _pm_bridge_wanted(neutral, c, _d(neutral), False)
