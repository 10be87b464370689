"""The standstill engine policy (controller/control_laws.py, StandstillPolicy.decide) decision by
decision, each condition on its own, over short tick sequences.

Outside STANDSTILL the engine is wanted in engine drive, limp home and hybrid drive only, and
the mode's clutches stand. At standstill (hybrid start-stop):

- a running engine is stopped once it has idled ``engine_stop_delay_ticks`` with start-stop
  on, the hydraulics not inhibited, the pressure at least ``p_launch`` and the accelerator
  released; the accelerator (and only it) takes that decision back; until it is taken the
  engine idles, fuelled and wanted;
- a stopped engine stays off while start-stop is on and the pressure is at least
  ``p_crank`` (the P/M can restart it): the drivetrain is locked once it is at rest; otherwise
  it is wanted (an electric start) and a later run idles it;
- a fresh policy (and every mode change) decides nothing yet: no stop decided, no latch, the
  idle count from zero.

Conventional start-stop (``starter_start_stop``): the engine stops after the same delay while
the brake is held (at or above ``brake_off``) and the accelerator released; releasing the
brake or pressing the accelerator restarts it, and a restart once asked for goes on even if
the brake is pressed again before the engine runs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import Mode, SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, StandstillPolicy
from controller.derived import Derived
from controller.modes import MODE_CLUTCHES, STANDSTILL_CRANK_READY, STANDSTILL_ENGINE_OFF, Clutch
from controller.signals import SensorFrame

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
CONV = CompiledCalibration.from_calibration(load_calibration("conventional"))
SS = CompiledCalibration.from_calibration(load_calibration("conventional_start_stop"))
P_HIGH = max(C.p_crank_pa, C.p_launch_pa) + 20e5
assert C.p_launch_pa > C.p_crank_pa
STILL = replace(
    FRAME,
    vehicle_speed_mps=0.0,
    accumulator_pressure_pa=P_HIGH,
    engine_running=True,
    engine_speed_radps=C.idle_radps,
    accel_pedal=0.0,
    brake_pedal=0.5,
)
STOPPED = {"engine_running": False, "engine_speed_radps": 0.0}


def _down(v: float) -> float:
    return math.nextafter(v, -math.inf)


def _decide(
    policy: StandstillPolicy,
    mode: Mode = Mode.STANDSTILL,
    c: CompiledCalibration = C,
    inhibited: bool = False,
    **frame: object,
) -> tuple[object, Outputs]:
    f: SensorFrame = replace(STILL, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, c)
    o = Outputs()
    o.begin(d.brake_nm)
    return policy.decide(mode, f, c, d, o, inhibited), o


def _idle(policy: StandstillPolicy, ticks: int, **kw: object) -> Outputs:
    o = Outputs()
    for _ in range(ticks):
        _, o = _decide(policy, **kw)  # type: ignore[arg-type]
    return o


def _idling(o: Outputs) -> bool:
    return o.sub is SubState.IDLING and o.fuel and o.engine_wanted


def _stopping(o: Outputs) -> bool:
    return o.sub is SubState.ENGINE_STOPPING and not o.fuel and not o.engine_wanted


@pytest.mark.parametrize("mode", [m for m in Mode if m is not Mode.STANDSTILL])
def test_outside_standstill_the_mode_decides(mode: Mode) -> None:
    policy = StandstillPolicy()
    for frame in ({}, STOPPED, {"accumulator_pressure_pa": C.p_min_pa}):
        targets, o = _decide(policy, mode, **frame)  # type: ignore[arg-type]
        assert targets == MODE_CLUTCHES[mode]
        wanted = mode in (Mode.ENGINE_DRIVE, Mode.LIMP_HOME, Mode.HYBRID_DRIVE)
        assert o.engine_wanted is wanted and o.sub is SubState.ACTIVE and not o.fuel
    assert policy.stopped_ticks == 0 and not policy.stop_engine and not policy.standby


def test_a_fresh_policy_has_decided_nothing() -> None:
    policy = StandstillPolicy()
    assert (policy.stopped_ticks, policy.stop_engine, policy.standby) == (0, False, False)
    # idling with too little pressure to stop: idles
    assert _idling(_decide(policy, accumulator_pressure_pa=C.p_crank_pa)[1])
    # stopped and still spinning: not latched for engine-off
    targets, o = _decide(StandstillPolicy(), engine_running=False, engine_speed_radps=20.0)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL] and _stopping(o)
    policy = StandstillPolicy()
    policy.stopped_ticks, policy.stop_engine, policy.standby = 99, True, True
    policy.reset()
    assert (policy.stopped_ticks, policy.stop_engine, policy.standby) == (0, False, False)
    policy.stop_engine = True
    policy.on_mode_change()
    assert not policy.stop_engine


def test_stop_delay_counts_every_idle_tick() -> None:
    policy = StandstillPolicy()
    for k in range(1, C.engine_stop_delay_ticks):
        assert _idling(_decide(policy)[1]), k
        assert policy.stopped_ticks == k
    assert _stopping(_decide(policy)[1])


def _launch_capable_edge() -> float:
    """The lowest pressure (to 1 Pa) at which the P/M can launch the bus (pm_launch_capable)."""
    lo, hi = C.p_min_pa, C.p_max_pa
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if C.pm_launch_capable(mid) else (mid, hi)
    return hi


def test_stop_needs_the_launch_pressure() -> None:
    """The launch threshold and a P/M that can launch the bus on the design grade
    (test_hill_launch_rules.py): in the baseline calibration the second is the higher."""
    n = C.engine_stop_delay_ticks + 5
    edge = _launch_capable_edge()
    assert edge > C.p_launch_pa
    assert _idling(_idle(StandstillPolicy(), n, accumulator_pressure_pa=_down(C.p_launch_pa)))
    assert _idling(_idle(StandstillPolicy(), n, accumulator_pressure_pa=C.p_launch_pa))
    assert _idling(_idle(StandstillPolicy(), n, accumulator_pressure_pa=edge - 2.0))
    assert _stopping(_idle(StandstillPolicy(), n, accumulator_pressure_pa=edge))


def test_stop_needs_the_accelerator_released() -> None:
    n = C.engine_stop_delay_ticks + 5
    assert _idling(_idle(StandstillPolicy(), n, accel_pedal=1.0))
    # between accel_off and accel_on counts as released
    mid = 0.5 * (C.accel_on + C.accel_off)
    assert _stopping(_idle(StandstillPolicy(), n, accel_pedal=mid))


def test_stop_needs_start_stop_and_the_hydraulics() -> None:
    n = C.engine_stop_delay_ticks + 5
    assert _idling(_idle(StandstillPolicy(), n, inhibited=True))
    assert not CONV.start_stop and not CONV.starter_start_stop
    assert _idling(_idle(StandstillPolicy(), n, c=CONV))


def test_a_stop_decision_is_taken_back_by_the_accelerator_only() -> None:
    policy = StandstillPolicy()
    assert _stopping(_idle(policy, C.engine_stop_delay_ticks))
    # the pressure falling below the launch threshold does not take it back (hysteresis)
    assert _stopping(_decide(policy, accumulator_pressure_pa=_down(C.p_launch_pa))[1])
    assert _stopping(_decide(policy, accumulator_pressure_pa=C.p_crank_pa)[1])
    # the accelerator does
    assert _idling(_decide(policy, accel_pedal=1.0)[1])
    assert _idling(_decide(policy, accumulator_pressure_pa=_down(C.p_launch_pa))[1])


def test_a_stopped_engine_stays_off_from_the_crank_pressure_up() -> None:
    for p in (C.p_crank_pa, P_HIGH):
        targets, o = _decide(StandstillPolicy(), accumulator_pressure_pa=p, **STOPPED)
        # C0 held for a hydraulic launch only where the P/M can make one; else open for the crank
        held = STANDSTILL_ENGINE_OFF if C.pm_launch_capable(p) else STANDSTILL_CRANK_READY
        assert targets == held and o.sub is SubState.ENGINE_OFF, p
        assert not o.engine_wanted and not o.fuel
    targets, o = _decide(StandstillPolicy(), accumulator_pressure_pa=_down(C.p_crank_pa), **STOPPED)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL]
    assert o.engine_wanted and not o.fuel and o.sub is SubState.ACTIVE


def test_a_stopped_engine_is_restarted_without_start_stop_or_hydraulics() -> None:
    for kw in ({"inhibited": True}, {"c": CONV}):
        targets, o = _decide(StandstillPolicy(), **kw, **STOPPED)  # type: ignore[arg-type]
        assert targets == MODE_CLUTCHES[Mode.STANDSTILL], kw
        assert o.engine_wanted and o.sub is SubState.ACTIVE


def test_a_kept_off_engine_that_runs_again_is_stopped_again() -> None:
    """Stopped with engine-off allowed, the stop is decided: should the engine run again at
    standstill (the accelerator released), it is stopped, not idled."""
    policy = StandstillPolicy()
    _decide(policy, **STOPPED)
    assert _stopping(_decide(policy)[1])


def test_a_restart_for_lack_of_pressure_idles_when_it_runs() -> None:
    """Stopped with too little pressure to stay off: the electric start is asked for, and once
    the engine runs it idles (no stop decided), without the accelerator."""
    policy = StandstillPolicy()
    low = _down(C.p_crank_pa)
    _decide(policy, accumulator_pressure_pa=P_HIGH, **STOPPED)  # a stop decided first
    _, o = _decide(policy, accumulator_pressure_pa=low, **STOPPED)
    assert o.engine_wanted
    assert _idling(_decide(policy, accumulator_pressure_pa=low)[1])


def test_the_engine_off_latch_goes_with_the_pressure_or_a_run() -> None:
    policy = StandstillPolicy()
    _decide(policy, **STOPPED)
    assert policy.standby
    _decide(policy, accumulator_pressure_pa=_down(C.p_crank_pa), **STOPPED)
    assert not policy.standby
    policy = StandstillPolicy()
    _decide(policy, **STOPPED)
    _decide(policy)  # runs
    assert not policy.standby
    targets, _ = _decide(policy, engine_running=False, engine_speed_radps=20.0)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL]


# --- conventional start-stop -------------------------------------------------------------------

HELD = {"brake_pedal": max(SS.brake_on, SS.brake_off), "accel_pedal": 0.0}


def test_conventional_start_stop_stops_only_with_the_brake_held() -> None:
    n = SS.engine_stop_delay_ticks
    policy = StandstillPolicy()
    for _ in range(n - 1):
        targets, o = _decide(policy, c=SS, **HELD)
        assert _idling(o) and targets == MODE_CLUTCHES[Mode.STANDSTILL]
    targets, o = _decide(policy, c=SS, **HELD)
    assert _stopping(o) and targets == MODE_CLUTCHES[Mode.STANDSTILL]
    # the brake exactly at brake_off still counts as held
    assert _stopping(_idle(StandstillPolicy(), n, c=SS, brake_pedal=SS.brake_off))
    # just below it: released, the engine idles on
    assert _idling(_idle(StandstillPolicy(), n + 5, c=SS, brake_pedal=_down(SS.brake_off)))
    # the accelerator pressed: idles on
    assert _idling(_idle(StandstillPolicy(), n + 5, c=SS, brake_pedal=0.5, accel_pedal=1.0))


def test_conventional_start_stop_off_then_restart_on_release() -> None:
    policy = StandstillPolicy()
    _idle(policy, SS.engine_stop_delay_ticks, c=SS, **HELD)
    targets, o = _decide(policy, c=SS, **HELD, **STOPPED)
    assert o.sub is SubState.ENGINE_OFF and not o.engine_wanted and not o.fuel
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL]  # the drivetrain as for idling
    # brake released: a restart (the law's electric start)
    _, o = _decide(policy, c=SS, brake_pedal=0.0, accel_pedal=0.0, **STOPPED)
    assert o.engine_wanted and o.sub is SubState.ACTIVE
    # pressed again before the engine runs: the restart goes on
    _, o = _decide(policy, c=SS, **HELD, **STOPPED)
    assert o.engine_wanted and o.sub is SubState.ACTIVE
    # the accelerator also restarts it
    policy = StandstillPolicy()
    _idle(policy, SS.engine_stop_delay_ticks, c=SS, **HELD)
    _, o = _decide(policy, c=SS, brake_pedal=0.0, accel_pedal=1.0, **STOPPED)
    assert o.engine_wanted


def test_conventional_start_stop_go_takes_the_stop_back() -> None:
    policy = StandstillPolicy()
    assert _stopping(_idle(policy, SS.engine_stop_delay_ticks, c=SS, **HELD))
    assert _idling(_decide(policy, c=SS, brake_pedal=0.0)[1])


def test_conventional_start_stop_a_stopped_engine_never_stopped_by_it_is_started() -> None:
    _, o = _decide(StandstillPolicy(), c=SS, **HELD, **STOPPED)
    assert o.engine_wanted and o.sub is SubState.ACTIVE


def test_the_drivetrain_is_locked_once_the_engine_is_below_3_radps() -> None:
    for we in (3.0, 20.0):
        targets, o = _decide(StandstillPolicy(), engine_running=False, engine_speed_radps=we)
        assert targets == MODE_CLUTCHES[Mode.STANDSTILL] and _stopping(o), we
    for we in (_down(3.0), 0.0):
        targets, o = _decide(StandstillPolicy(), engine_running=False, engine_speed_radps=we)
        assert targets == STANDSTILL_ENGINE_OFF and o.sub is SubState.ENGINE_OFF, we


def test_a_stopped_engine_the_pm_cannot_launch_on_waits_with_c0_open() -> None:
    """Below the pressure at which the P/M can launch the bus (hydraulic_launch_holds_grade)
    the next launch is the engine's: C0 is held open for the P/M's crank, so the restart does
    not wait 0.45 s for C0 to release (campaign trip-12-0093: 1.1 s from the accelerator to
    the first wheel torque at 169 bar on +5.3 % with a crush load, against the conventional
    bus's idling launch). Latched with the standby, like the drivetrain it configures."""
    p_low = C.p_crank_pa
    assert not C.pm_launch_capable(p_low) and C.pm_launch_capable(P_HIGH)
    policy = StandstillPolicy()
    targets, o = _decide(policy, accumulator_pressure_pa=p_low, **STOPPED)
    assert targets == MODE_CLUTCHES[Mode.STANDSTILL_HYDRAULIC_START], targets
    assert targets[0] is Clutch.OFF and o.sub is SubState.ENGINE_OFF
    # latched: the same standby keeps its configuration
    targets, _ = _decide(policy, accumulator_pressure_pa=P_HIGH, **STOPPED)
    assert targets == STANDSTILL_CRANK_READY
    # where the P/M can launch the bus the drivetrain is locked for it
    targets, _ = _decide(StandstillPolicy(), accumulator_pressure_pa=P_HIGH, **STOPPED)
    assert targets == STANDSTILL_ENGINE_OFF and targets[0] is Clutch.ON
