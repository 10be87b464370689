"""Launch control of C0, the dry clutch between carrier and gearbox (modes whose C0 target is
LAUNCH: engine drive, limp home, friction braking).

With the engine connected (C1 locked and the engine fuelled, cranking or to be started) C0
slips on launch: its capacity follows the demand (``launch_gain``) while the throttle holds
the engine at ``launch_speed_rpm``, and it locks once the slip is within tolerance. It opens
before the engine would be pulled below its stall speed (coasting or braking at a crawl, a
downshift at a crawl), and below idle speed when the demand is too small to lug the engine
there. A stopped engine coupled through C1 below the speed it may run coupled at is never
cranked against the bus: C0 stays open until it runs. With the engine unfuelled or decoupled
C0 simply stays locked, or locks when in sync.
"""

from __future__ import annotations

from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.output_guards import clamp
from controller.signals import SensorFrame


def engine_carries_coupled(f: SensorFrame, c: CompiledCalibration, d: Derived) -> bool:
    """With C0 and C1 locked and the accelerator pressed, whether the engine carries the demand
    alone, C0 kept locked by :func:`c0_launch`: running, not dragged towards its stall speed,
    where it may run coupled and is not lug-limited (below the launch speed with more asked
    than it gives locked, C0 slips and the engine is held at the launch speed)."""
    w = d.w_gbin
    return (
        f.engine_running
        and f.engine_speed_radps >= 1.05 * c.stall_radps
        and w >= 1.02 * c.stall_radps
        and c.engine_runs_coupled(w, d.carrier_demand_nm)
        and not c.lug_limited(w, d.carrier_demand_nm)
    )


def c0_launch(
    c: CompiledCalibration,
    f: SensorFrame,
    d: Derived,
    prev: float,
    engine_active: bool,
    releasing: bool,
) -> tuple[float, float | None]:
    """Launch clutch command and, while it slips, the throttle holding the launch speed.

    prev: last tick's C0 command. engine_active: the engine is fuelled or being cranked, or
    is to be started (so it must not be pulled down). releasing: the sequencer is releasing
    a clutch (nothing may be newly engaged).
    """
    ratio = d.ratio
    w_gbin = d.w_gbin
    if (
        f.c1_locked
        and not f.engine_running
        and not (
            w_gbin >= c.coupled_fire_radps and c.engine_runs_coupled(w_gbin, d.carrier_demand_nm)
        )
    ):
        # a dead engine coupled at a crawl or at rest: let go, and stay open while it is
        # cranked (the starter must turn the engine, not the bus) and until it runs; then
        # the slip control launches (at a7091dd C0 was re-applied while cranking and
        # chattered: the starter drove the bus, the engine never fired)
        return 0.0, None
    engine_connected = f.c1_locked and engine_active
    if not engine_connected:
        # engine unfuelled or decoupled: C0 simply stays locked (or locks when in sync)
        if f.c0_locked or (ratio > 0.0 and abs(f.carrier_speed_radps - w_gbin) <= c.slip_tol_radps):
            return (0.0 if releasing and not f.c0_locked else 1.0), None
        return 0.0, None
    we = f.engine_speed_radps
    if ratio <= 0.0:
        # shift in progress: hold, unless the engine is being pulled towards its stall
        # speed (a downshift at a crawl); then open, the launch logic takes it from there
        if prev > 0.0 and f.engine_running and we < 1.1 * c.stall_radps:
            return 0.0, None
        return prev, None
    if f.c0_locked:
        if f.engine_running and we < 1.05 * c.stall_radps:
            return 0.0, None  # being dragged down: let go before it stalls
        # open before the engine would be pulled below its stall speed: coasting or
        # braking, at idle speed already (the clutch takes its fill time to let go)
        if w_gbin < c.idle_radps and not d.accel_on:
            return 0.0, None
        # below idle with little demand: the engine's idle governor would drive the bus up
        # to idle speed (coupled_below_idle_min_torque_nm); it slips instead
        if f.engine_running and not c.engine_runs_coupled(w_gbin, d.carrier_demand_nm):
            return 0.0, None
        if w_gbin < 1.02 * c.stall_radps:
            return 0.0, None
        if not (f.engine_running and d.accel_on and c.lug_limited(w_gbin, d.carrier_demand_nm)):
            return 1.0, None
        # lugging below the launch speed gives less than a slip launch would: C0 slips and
        # the engine is held at the launch speed (the slip law below)
    elif releasing or not (d.accel_on or (prev > 0.0 and f.accel_pedal >= c.accel_off)):
        # slipping already: held down to accel_off (hysteresis against accel_on)
        return 0.0, None
    elif (
        abs(we - w_gbin) <= c.slip_tol_radps
        and w_gbin >= c.stall_radps
        and c.engine_runs_coupled(w_gbin, d.carrier_demand_nm)
        and not c.lug_limited(w_gbin, d.carrier_demand_nm)
    ):
        return 1.0, None  # in sync where the engine may run coupled: lock
    wot = c.wot_nm_at(we)
    # never more clutch torque than the engine can give at its speed, less as it is pulled
    # below the launch speed towards its stall speed: a crush-loaded bus at full pedal asked
    # ~1100 N m of an engine with 700 N m at idle and lugged it to a stall, launch after launch
    lug = (we - c.stall_radps) / (c.launch_radps - c.stall_radps)
    engine_nm = 0.9 * wot * (0.0 if lug < 0.0 else (1.0 if lug > 1.0 else lug))
    demand_nm = c.launch_gain * d.carrier_demand_nm
    cap = clamp((demand_nm if demand_nm < engine_nm else engine_nm) / c.c0_capacity_nm, 0.02, 1.0)
    tq = (
        cap * c.c0_capacity_nm
        + c.engine_inertia_kgm2 * c.engine_bw * (c.launch_radps - we)
        + c.drag_nm_at(we)
    )
    return cap, (clamp(tq / wot, 0.0, 1.0) if wot > 1.0 else 0.0)


def pm_bridge_launch(
    c: CompiledCalibration, f: SensorFrame, d: Derived, prev: float
) -> tuple[float, float | None, float]:
    """Launch control of C0 in the crawl bridge (engine drive with C2 held, C1 locked: the
    P/M, the engine and the coupler turn together behind C0): C0 slips carrying the demand,
    at most what the engine (as in :func:`c0_launch`) and the P/M give; the P/M holds the
    coupler at the launch speed while the engine is not running (it is fuelled at
    coupled_fire_min_speed_rpm and fires there), then both drive until C0 locks.

    Returns the C0 command, the throttle (None while the engine does not run) and the P/M's
    carrier torque (N m). Where C0 would lock (in sync, the engine running and able to run
    coupled) it locks: the bridge ends and :func:`c0_launch` takes over. Without the bridge
    a crawl handover from hydraulic drive fired the engine coupled at 350-480 rpm (stalls:
    campaign trips 0030, 0295, 0352) or opened C0 for 0.5-1.6 s of no drive while the
    starter cranked (0352, 0187)."""
    if d.ratio <= 0.0:
        return prev, None, 0.0  # shift in progress: hold
    we = f.engine_speed_radps
    w_gbin = d.w_gbin
    running = f.engine_running
    demand_nm = c.launch_gain * d.carrier_demand_nm
    if (
        running
        and abs(we - w_gbin) <= c.slip_tol_radps
        and w_gbin >= c.stall_radps
        and c.engine_runs_coupled(w_gbin, d.carrier_demand_nm)
        and not c.lug_limited(w_gbin, d.carrier_demand_nm)
    ):
        return 1.0, None, 0.0
    load = c.drag_nm_at(we) + c.accessory_nm_at(we, running)
    # the P/M at full displacement less its friction; unfuelled, the engine's load is its
    pm_nm = c.pm_max_ring_nm(f.accumulator_pressure_pa) * (1.0 - c.pm_loss_x)
    if not running:
        pm_nm -= load
    pm_nm = 0.0 if pm_nm < 0.0 else pm_nm
    engine_nm = 0.0
    if running:
        lug = (we - c.stall_radps) / (c.launch_radps - c.stall_radps)
        engine_nm = 0.9 * c.wot_nm_at(we) * (0.0 if lug < 0.0 else (1.0 if lug > 1.0 else lug))
    # below the launch speed a share of the P/M is kept for spinning the coupler up; once the
    # engine runs, both drive through C0 until it locks (filling in only what the engine
    # lacks of its launch torque was tried: 0352 2.9 % short against 1.5 %; a smaller share
    # until the coupler breaks away above the gearbox input: 0172 1.45 -> 1.60 %)
    share = 0.9 if running or we >= c.launch_radps else 0.6
    avail = engine_nm + share * pm_nm
    cap_nm = demand_nm if demand_nm < avail else avail
    cap = clamp(cap_nm / c.c0_capacity_nm, 0.02, 1.0)
    cap_nm = cap * c.c0_capacity_nm
    spin = c.hd_inertia_kgm2 * c.engine_bw * (c.launch_radps - we)
    if not running:
        if f.c0_locked:
            # C0 still locked from hydraulic drive: commanded to its slip capacity its pressure
            # falls at the fill rate only toward that capacity, just below where it breaks
            # away, and the unfuelled engine turns at the gearbox input for about 0.5 s
            # (campaign trips 0063, 0093, 0352). Let go to the launch floor until it slips,
            # the slip capacity from then on; the P/M drives through it meanwhile.
            return 0.02, None, cap_nm + load + spin
        return cap, None, cap_nm + load + spin
    pm_part = cap_nm - engine_nm
    pm_part = 0.0 if pm_part < 0.0 else pm_part
    wot = c.wot_nm_at(we)
    tq = cap_nm - pm_part + c.engine_inertia_kgm2 * c.engine_bw * (c.launch_radps - we) + load
    return cap, (clamp(tq / wot, 0.0, 1.0) if wot > 1.0 else 0.0), pm_part
