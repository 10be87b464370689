"""Launch control of C0 (controller/launch.py, c0_launch) at each branch and edge."""

from __future__ import annotations

import math
from dataclasses import replace

from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.launch import c0_launch

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
GEAR = 1
RATIO = C.overall_ratio(GEAR)


def _v(w_gbin: float) -> float:
    """Vehicle speed for a gearbox input speed in first gear."""
    return w_gbin * C.wheel_radius_m / RATIO


def _launch(
    w_gbin: float,
    prev: float = 0.0,
    engine_active: bool = True,
    releasing: bool = False,
    **frame: object,
) -> tuple[float, float | None]:
    f = replace(FRAME, gear=GEAR, vehicle_speed_mps=_v(w_gbin), **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    return c0_launch(C, f, d, prev, engine_active, releasing)


W_CRUISE = 1.5 * C.idle_radps


def test_decoupled_engine_c0_stays_locked_or_locks_in_sync() -> None:
    kw = {"c1_locked": False, "engine_running": True}
    # locked: stays locked whatever the slip reads
    assert _launch(W_CRUISE, c0_locked=True, carrier_speed_radps=0.0, **kw) == (1.0, None)
    # open: locks in sync, to the tolerance
    tol = C.slip_tol_radps
    w = W_CRUISE
    f = replace(FRAME, gear=GEAR, vehicle_speed_mps=_v(w))
    d = Derived()
    d.update(f, C)
    w_gbin = d.w_gbin
    assert _launch(w, c0_locked=False, carrier_speed_radps=w_gbin + tol, **kw)[0] == 1.0
    beyond = math.nextafter(w_gbin + tol, math.inf) + 1e-9
    assert _launch(w, c0_locked=False, carrier_speed_radps=beyond, **kw)[0] == 0.0
    # in sync but the sequencer releases a clutch: not newly engaged
    assert _launch(w, releasing=True, c0_locked=False, carrier_speed_radps=w_gbin, **kw) == (
        0.0,
        None,
    )
    assert _launch(w, releasing=True, c0_locked=True, carrier_speed_radps=w_gbin, **kw)[0] == 1.0
    # unfuelled engine (not active) through C1: the same
    assert _launch(
        w, engine_active=False, c1_locked=True, c0_locked=True, carrier_speed_radps=0.0
    ) == (1.0, None)


def test_decoupled_in_neutral_does_not_lock_an_open_c0() -> None:
    f = replace(FRAME, gear=0, c1_locked=False, c0_locked=False, carrier_speed_radps=0.0)
    d = Derived()
    d.update(f, C)
    assert d.ratio == 0.0
    assert c0_launch(C, f, d, 0.0, True, False) == (0.0, None)


def test_dead_engine_coupled_at_a_crawl_lets_go() -> None:
    kw = {"c1_locked": True, "engine_running": False, "c0_locked": True}
    assert _launch(0.5 * C.firing_radps, prev=1.0, **kw) == (0.0, None)
    # fast enough to be turned by the bus and run coupled: C0 stays locked
    assert _launch(W_CRUISE, prev=1.0, engine_active=False, **kw) == (1.0, None)


def test_locked_c0_opens_before_the_engine_stalls() -> None:
    kw = {"c1_locked": True, "engine_running": True, "c0_locked": True, "accel_pedal": 0.5}
    assert _launch(W_CRUISE, engine_speed_radps=W_CRUISE, **kw)[0] == 1.0
    low = math.nextafter(1.05 * C.stall_radps, 0.0)
    assert _launch(W_CRUISE, engine_speed_radps=low, **kw)[0] == 0.0
    assert _launch(W_CRUISE, engine_speed_radps=1.05 * C.stall_radps, **kw)[0] == 1.0
    # coasting below idle (accelerator released): opens
    below_idle = math.nextafter(C.idle_radps, 0.0)
    coast = {**kw, "accel_pedal": 0.0}
    assert _launch(below_idle, engine_speed_radps=below_idle, **coast)[0] == 0.0
    assert _launch(C.idle_radps * 1.01, engine_speed_radps=C.idle_radps, **coast)[0] == 1.0


def test_neutral_holds_the_last_command_unless_the_engine_is_dragged_down() -> None:
    f = replace(FRAME, gear=0, c1_locked=True, engine_running=True, engine_speed_radps=C.idle_radps)
    d = Derived()
    d.update(f, C)
    assert c0_launch(C, f, d, 0.7, True, False) == (0.7, None)
    assert c0_launch(C, f, d, 0.0, True, False) == (0.0, None)
    slow = replace(f, engine_speed_radps=math.nextafter(1.1 * C.stall_radps, 0.0))
    assert c0_launch(C, slow, d, 0.7, True, False) == (0.0, None)
    edge = replace(f, engine_speed_radps=1.1 * C.stall_radps)
    assert c0_launch(C, edge, d, 0.7, True, False) == (0.7, None)


def test_slipping_launch_hysteresis_and_lock() -> None:
    kw = {"c1_locked": True, "engine_running": True, "c0_locked": False}
    we = C.launch_radps
    w = 0.3 * C.idle_radps  # launching: gearbox input well below the engine
    # pressed: slips with a capacity in [0.02, 1] and a throttle holding the launch speed
    cap, thr = _launch(w, accel_pedal=0.5, engine_speed_radps=we, **kw)
    assert 0.02 <= cap <= 1.0 and thr is not None and 0.0 <= thr <= 1.0
    # released below accel_on but above accel_off: still slipping if it was
    mid = 0.5 * (C.accel_on + C.accel_off)
    assert _launch(w, prev=cap, accel_pedal=mid, engine_speed_radps=we, **kw)[0] > 0.0
    assert _launch(w, prev=0.0, accel_pedal=mid, engine_speed_radps=we, **kw) == (0.0, None)
    below = math.nextafter(C.accel_off, 0.0)
    assert _launch(w, prev=cap, accel_pedal=below, engine_speed_radps=we, **kw) == (0.0, None)
    assert _launch(w, prev=cap, accel_pedal=C.accel_off, engine_speed_radps=we, **kw)[0] > 0.0
    # a release in progress: open
    r = _launch(w, prev=cap, releasing=True, accel_pedal=0.5, engine_speed_radps=we, **kw)
    assert r == (0.0, None)
    # in sync at a speed the engine may run coupled at: locks
    ws = W_CRUISE
    f = replace(FRAME, gear=GEAR, vehicle_speed_mps=_v(ws))
    d = Derived()
    d.update(f, C)
    assert _launch(ws, prev=cap, accel_pedal=0.5, engine_speed_radps=d.w_gbin, **kw) == (1.0, None)
    off = d.w_gbin + 2.0 * C.slip_tol_radps
    # out of sync: still slip control (a throttle for the launch speed), not locked
    assert _launch(ws, prev=cap, accel_pedal=0.5, engine_speed_radps=off, **kw)[1] is not None


def test_slip_capacity_follows_the_demand_and_the_engine() -> None:
    kw = {"c1_locked": True, "engine_running": True, "c0_locked": False}
    w = 0.3 * C.idle_radps
    caps = [
        _launch(w, accel_pedal=a, engine_speed_radps=C.launch_radps, **kw)[0]
        for a in (0.2, 0.5, 1.0)
    ]
    assert caps == sorted(caps) and caps[0] < caps[-1]
    # pulled down to the stall speed: the least capacity
    cap, _ = _launch(w, accel_pedal=1.0, engine_speed_radps=C.stall_radps, **kw)
    assert cap == 0.02


def test_controller_launches_a_running_engine_on_a_slipping_c0() -> None:
    """Idling at standstill (C1 locked, C0 open), accelerator pressed: the first tick of
    engine drive slips C0 under launch control (its capacity from the demand, the throttle
    holding the launch speed), it does not just clamp C0 shut."""
    from controller import Mode, SubState, SupervisoryController
    from controller.scenario import IdealActuators

    for name in ("conventional", "baseline"):
        c = CompiledCalibration.from_calibration(load_calibration(name))
        ctl = SupervisoryController(c)
        act = IdealActuators(c)
        held: dict[str, object] = {"key_on": True, "accumulator_pressure_pa": 150e5}
        for _ in range(200):
            cmd, diag = ctl.step(act.frame(held))
            act.answer(cmd, diag)
        assert (diag.mode, diag.sub_state) == (Mode.STANDSTILL, SubState.IDLING), name
        held["accel_pedal"] = 0.6
        cmd, diag = ctl.step(act.frame(held))
        assert (diag.mode, diag.sub_state) == (Mode.ENGINE_DRIVE, SubState.LAUNCH), name
        assert 0.0 < cmd.c0_capacity_cmd < 1.0 and cmd.throttle > 0.0, name


def test_an_unwanted_stopped_engine_turned_by_the_bus_keeps_c0_locked() -> None:
    """The supervisor's launch arbitration: the engine counts as active (launch control, which
    opens C0 before it is dragged below idle) only when fuelled, cranked, or wanted and
    stopped. A stopped engine no mode wants, turned through C1 just below idle speed,
    is no launch: C0 stays as locked as it is."""
    from controller import Mode, SupervisoryController
    from controller.control_laws import Outputs
    from controller.sequencer import ClutchSequencer

    w = C.idle_radps - 0.5 * C.slip_tol_radps  # may run coupled, just below idle
    f = replace(
        FRAME,
        gear=GEAR,
        vehicle_speed_mps=_v(w),
        engine_running=False,
        engine_speed_radps=w,
        c1_locked=True,
        c0_locked=True,
        accel_pedal=0.0,
    )
    d = Derived()
    d.update(f, C)
    assert C.engine_runs_coupled(d.w_gbin, d.carrier_demand_nm) and d.w_gbin < C.idle_radps
    ctl = SupervisoryController(C)
    for wanted in (False, True):
        o = Outputs()
        o.engine_wanted = wanted
        seq = ClutchSequencer()
        seq.cmd = [1.0, 1.0, 0.0]
        seq.prev = [1.0, 1.0, 0.0]
        ctl._launch(f, d, o, seq, Mode.ENGINE_DRIVE)  # C2 open: not the crawl bridge
        # wanted (to be started): launch control lets go below idle; not wanted: kept
        assert seq.cmd[0] == (0.0 if wanted else 1.0), wanted
