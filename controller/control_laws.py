"""The control laws: what the controller commands in each mode, one named function per mode.

:data:`CONTROL_LAWS` is the table, keyed by :class:`~controller.modes.Mode` in the same spirit
as the transition table of :mod:`controller.machine`; ``hhb diagram --laws`` prints it with
each mode's clutch targets. A law is a short function of the sanitised frame ``f``, the
calibration ``c``, the tick's derived quantities ``d`` (:class:`~controller.derived.Derived`),
the outputs under construction ``o`` (:class:`Outputs`), the clutch sequencer ``seq`` (a law
acts fully only once its clutches are ``sequenced``) and the engine
:class:`~controller.starter.Starter`. It sets throttle, fuel, starter, P/M displacement and
friction brake torque; the synchronisers, launch
control and the output guards act on the result afterwards.

Before the clutch sequencer runs, :class:`StandstillPolicy` decides whether the engine is
wanted, and at standstill whether it stays off (start-stop) with the drivetrain locked for a
hydraulic launch (:data:`~controller.modes.STANDSTILL_ENGINE_OFF`), or, on a bus without
hydraulics, with the drivetrain as for idling until the electric starter restarts it; then
:func:`c1_reconnect` withholds a C1 the engine could not synchronise (the engine is stopped
instead and C1 locks with engine and carrier at rest).

Sign conventions: ``o.x`` is the P/M displacement fraction (> 0 drives the ring forward, < 0
pumps into the accumulator); torques in N m, ``o.friction`` at the wheels (>= 0).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Callable
from typing import Final

from controller._native import PACKAGE_ROOT
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.guards import hybrid_outside_window
from controller.modes import (
    ENGINE_DRIVE_BRIDGED,
    HYBRID_DRIVE_COUPLED,
    MODE_CLUTCHES,
    STANDSTILL_CRANK_READY,
    STANDSTILL_ENGINE_OFF,
    Clutch,
    Mode,
    SubState,
)
from controller.sequencer import ClutchSequencer
from controller.signals import SensorFrame
from controller.starter import Starter
from controller.synchronisers import engine_governor

_S_ACTIVE: Final = SubState.ACTIVE
_S_CRANKING: Final = SubState.CRANKING
_S_ENGINE_OFF: Final = SubState.ENGINE_OFF
_S_ENGINE_STOPPING: Final = SubState.ENGINE_STOPPING
_S_FIRING: Final = SubState.FIRING
_S_IDLING: Final = SubState.IDLING
_S_LAUNCH: Final = SubState.LAUNCH
_S_STOP_TO_RESTART: Final = SubState.STOP_TO_RESTART
_S_RELEASING: Final = SubState.RELEASING
_S_SYNCHRONISING: Final = SubState.SYNCHRONISING
_M_STANDSTILL: Final = Mode.STANDSTILL
_M_ENGINE_DRIVE: Final = Mode.ENGINE_DRIVE
_M_HYBRID_DRIVE: Final = Mode.HYBRID_DRIVE
_ON: Final = Clutch.ON
_OFF: Final = Clutch.OFF
_HOLD: Final = Clutch.HOLD
# engine counts as at rest below this (for locking the drivetrain)
_ENGINE_STOPPED_RADPS: Final = 3.0
# modes that want the engine running (the standstill policy decides for STANDSTILL)
_ENGINE_WANTED: Final = frozenset({Mode.ENGINE_DRIVE, Mode.LIMP_HOME, Mode.HYBRID_DRIVE})


class Outputs:
    """The commands of one tick under construction (one instance per controller, reused).

    | name | unit | meaning |
    |---|---|---|
    | sub | SubState | the mode's activity (CRANKING, LAUNCH, ...); the sequencing phase wins |
    | throttle | 1 | fraction of wide-open-throttle torque, [0, 1] after the guards |
    | fuel, start | bool | injection allowed; electric starter |
    | x | 1 | P/M displacement fraction, [-1, 1] after the guards |
    | friction | N m | service-brake torque at the wheels (>= 0) |
    | engine_wanted | bool | the engine is meant to run (set by :class:`StandstillPolicy`) |
    | x_sync, throttle_sync | 1 or None | a synchroniser's P/M displacement / throttle, overriding ``x`` / ``throttle`` |
    | reconnect | bool | C1 withheld (:func:`c1_reconnect`): the engine is stopped, the bus brought to rest |
    | hybrid_leaving | bool | hybrid drive is ending (latched by :class:`StandstillPolicy`): the P/M governs the engine to the carrier speed, C1 locks again |
    """

    __slots__ = (
        "engine_wanted",
        "friction",
        "fuel",
        "hybrid_leaving",
        "reconnect",
        "start",
        "sub",
        "throttle",
        "throttle_sync",
        "x",
        "x_sync",
    )

    def __init__(self) -> None:
        self.begin(0.0)
        self.engine_wanted = False
        self.hybrid_leaving = False

    def begin(self, brake_nm: float) -> None:
        """Defaults of a tick: nothing commanded but the friction the brake pedal asks for."""
        self.sub = _S_ACTIVE
        self.throttle = 0.0
        self.fuel = False
        self.start = False
        self.x = 0.0
        self.friction = brake_nm
        self.x_sync: float | None = None
        self.throttle_sync: float | None = None
        self.reconnect = False
        self.hybrid_leaving = False


def _pm_bridge_wanted(
    f: SensorFrame, c: CompiledCalibration, d: Derived, hydraulics_inhibited: bool
) -> bool:
    """Engine drive keeps C2 (held, never newly engaged) while the engine does not yet drive
    coupled, the accelerator is pressed, the bus moves (at rest the standstill modes restart
    it: with the bridge's C0 command the hill hold read a drive torque and let go, and 0222
    rolled back) and the accumulator is above p_min: the P/M keeps
    driving through a crawl handover: it spins the coupler and the engine up through C0 slip,
    the engine fires there and launches on (:func:`controller.launch.pm_bridge_launch`),
    until C0 locks with the engine running and, in gear, not lug-limited: a locked engine lugged
    below the launch speed by the demand (:meth:`CompiledCalibration.lug_limited`) is slipped at
    once by :func:`controller.launch.c0_launch`, and with C2 let go the P/M no longer drove:
    a handover from hydraulic drive at 5.3 km/h in 1st at full pedal, the engine at 560 rpm
    with C0 locked, let C2 go and the wheel torque fell from 11.4 to 7 kN m (campaign
    trip-12-0349, 2.34 % short of the conventional bus). The bridge holds C2 there, and hands
    it to the full-load assist where the engine carries the demand coupled
    (:func:`controller.launch.engine_carries_coupled`)."""
    return (
        c.hydraulics
        and not hydraulics_inhibited
        and d.accel_on
        and f.vehicle_speed_mps >= c.stop_mps
        and f.accumulator_pressure_pa > c.p_min_pa
        and not (
            f.engine_running
            and f.c0_locked
            and not (d.ratio > 0.0 and c.lug_limited(d.w_gbin, d.carrier_demand_nm))
        )
    )


def hybrid_c1_wanted(f: SensorFrame, c: CompiledCalibration, leaving: bool) -> bool:
    """Hybrid drive keeps (or locks) C1 with C2: entering, until C2 has locked (C1 is released
    only with the P/M holding its share); leaving, once the engine is within the slip tolerance
    of the carrier (the P/M governs it there), so that C1 is applied at no slip and the
    hybrid_exit transition finds it locked."""
    if leaving:
        return (
            bool(f.c1_locked)
            or abs(f.engine_speed_radps - f.carrier_speed_radps) <= c.slip_tol_radps
        )
    return f.c1_locked and not f.c2_locked


class StandstillPolicy:
    """Whether the engine is wanted, and at standstill whether it stays off (start-stop).

    State: ``stopped_ticks`` (ticks idling at standstill), ``stop_engine`` (decided to stop it)
    and ``standby`` (the drivetrain is being locked for engine-off: latched, so that the engine
    speed wobbling as clutches apply does not flip the configuration), and ``hybrid_leaving``
    (hybrid drive's window has ended: latched, C1 locks again, :func:`hybrid_c1_wanted`). All
    start afresh at a mode change.
    """

    __slots__ = ("crank_ready", "hybrid_leaving", "standby", "stop_engine", "stopped_ticks")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """No stop decided, no drivetrain locked for engine-off."""
        self.stopped_ticks = 0
        self.stop_engine = False
        self.standby = False
        self.crank_ready = False
        self.hybrid_leaving = False

    def on_mode_change(self) -> None:
        """A mode change starts the policy afresh (as :meth:`reset`)."""
        self.reset()

    def decide(
        self,
        mode: Mode,
        f: SensorFrame,
        c: CompiledCalibration,
        d: Derived,
        o: Outputs,
        hydraulics_inhibited: bool = False,
    ) -> tuple[Clutch, Clutch, Clutch]:
        """The clutch targets for this tick; sets ``o.engine_wanted`` (and, at standstill,
        ``o.sub`` and ``o.fuel``). Degraded to engine only (``hydraulics_inhibited``), the
        engine stays on at standstill."""
        if mode is not _M_STANDSTILL:
            o.engine_wanted = mode in _ENGINE_WANTED
            if mode is _M_ENGINE_DRIVE and _pm_bridge_wanted(f, c, d, hydraulics_inhibited):
                return ENGINE_DRIVE_BRIDGED
            if mode is _M_HYBRID_DRIVE:
                # hybrid drive's end is latched: the window's edge does not flip the law's
                # engine speed target between the operating line and the carrier speed
                if not self.hybrid_leaving and hybrid_outside_window(f, c):
                    self.hybrid_leaving = True
                leaving = o.hybrid_leaving = self.hybrid_leaving
                if hybrid_c1_wanted(f, c, leaving):
                    return HYBRID_DRIVE_COUPLED
            return MODE_CLUTCHES[mode]
        o.engine_wanted = False
        running = f.engine_running
        if c.starter_start_stop:
            self._starter_start_stop(f, c, d, o)
            return MODE_CLUTCHES[mode]
        p = f.accumulator_pressure_pa
        # the engine may stay off while the P/M can restart it; the driver's accelerator
        # is answered by the hydraulic launch / restart transitions
        start_stop = c.start_stop and not hydraulics_inhibited
        allow_off = start_stop and p >= c.p_crank_pa
        if running or not allow_off:
            self.standby = False
        if running:
            self.stopped_ticks += 1
            # stop only with enough for a hydraulic launch: hysteresis against the restart
            # threshold (restart_min_pressure_bar), or it would stop and restart in turn
            if (
                start_stop
                and p >= c.p_launch_pa
                and c.pm_launch_capable(p)
                and not d.accel_on
                and self.stopped_ticks >= c.engine_stop_delay_ticks
            ):
                self.stop_engine = True
            elif d.accel_on:
                self.stop_engine = False
            if self.stop_engine:
                o.sub = _S_ENGINE_STOPPING
            else:
                o.sub = _S_IDLING
                o.fuel = True
                o.engine_wanted = True
        elif allow_off:
            self.stop_engine = True
            if self.standby or f.engine_speed_radps < _ENGINE_STOPPED_RADPS:
                if not self.standby:
                    # latched with standby: the P/M cannot launch the bus at this pressure
                    # (hydraulic_launch_holds_grade), so the next launch is the engine's
                    self.crank_ready = not c.pm_launch_capable(p)
                self.standby = True
                o.sub = _S_ENGINE_OFF
                return STANDSTILL_CRANK_READY if self.crank_ready else STANDSTILL_ENGINE_OFF
            o.sub = _S_ENGINE_STOPPING
        else:
            self.stop_engine = False
            o.engine_wanted = True  # electric start by the law, drivetrain as for idling
        return MODE_CLUTCHES[mode]

    def _starter_start_stop(
        self, f: SensorFrame, c: CompiledCalibration, d: Derived, o: Outputs
    ) -> None:
        """Conventional start-stop (no hydraulics): the engine stops after the same delay as
        the hybrid's, with the drivetrain as for idling (C0 open, C1 on); the electric starter
        restarts it as soon as the driver lets go of the brake or presses the accelerator (a
        start takes about half a second: waiting for the accelerator would make each launch
        late)."""
        go = d.accel_on or f.brake_pedal < c.brake_off
        if f.engine_running:
            self.stopped_ticks += 1
            if not go and self.stopped_ticks >= c.engine_stop_delay_ticks:
                self.stop_engine = True
            elif go:
                self.stop_engine = False
            if self.stop_engine:
                o.sub = _S_ENGINE_STOPPING
            else:
                o.sub = _S_IDLING
                o.fuel = True
                o.engine_wanted = True
        elif self.stop_engine and not go:
            o.sub = _S_ENGINE_OFF
        else:
            self.stop_engine = False
            o.engine_wanted = True  # electric start by the law


def c1_reconnect(
    mode: Mode,
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    targets: tuple[Clutch, Clutch, Clutch],
) -> tuple[Clutch, Clutch, Clutch]:
    """C1 to be locked with the P/M declutched: only the engine can synchronise it, and only
    to a carrier it can be governed to (C0 locked, gearbox input at idle speed or above); or
    with engine and carrier both at rest. Otherwise C1 is not asked for (HOLD: no lock timeout
    runs, no fault): the engine is stopped and the bus brought to rest (``o.reconnect``; the
    engine-drive law holds the brake, ``engine_stalled`` restarts it at standstill), where
    C1 locks at zero slip and the engine restarts with C0 open. At a7091dd this C1 was asked
    for at a crawl (the carrier pinned below idle by C0) and CLUTCH_C1_NO_LOCK latched."""
    if targets[1] is not _ON or targets[2] is not _OFF or f.c1_locked:
        return targets
    tol = c.slip_tol_radps
    # running, or to be started on its own (C1 open) by the engine-drive law first
    engine_can = f.c0_locked and d.ratio > 0.0 and d.w_gbin >= c.idle_radps - tol
    at_rest = f.engine_speed_radps < _ENGINE_STOPPED_RADPS and abs(f.carrier_speed_radps) <= tol
    if engine_can or at_rest:
        return targets
    o.reconnect = True
    o.engine_wanted = False
    if mode is _M_STANDSTILL:
        o.fuel = False  # stop the idling engine: C1 locks with both at rest
        o.sub = _S_ENGINE_STOPPING
    return (targets[0], _HOLD, targets[2])


ControlLaw = Callable[
    [SensorFrame, CompiledCalibration, Derived, Outputs, ClutchSequencer, Starter], None
]


def _electric_start(f: SensorFrame, c: CompiledCalibration, o: Outputs, starter: Starter) -> None:
    """One tick of an electric start attempt (the engine is not running)."""
    st = starter.run(c, False)
    if st is _S_CRANKING:
        o.start = True
        fuel = o.fuel = f.engine_speed_radps >= c.firing_radps
        o.sub = _S_FIRING if fuel else _S_CRANKING
    else:
        o.sub = st


def key_off(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Everything released; parking hold below the stop speed."""
    o.friction = max(d.brake_nm, c.hold_nm) if f.vehicle_speed_mps < c.stop_mps else d.brake_nm


def standstill(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Hold the bus unless the accelerator is pressed; electric start if the engine is wanted."""
    if not d.accel_on:
        o.friction = max(d.brake_nm, c.hold_nm)
    if o.engine_wanted and not f.engine_running and seq.sequenced:
        _electric_start(f, c, o, starter)


def standstill_hydraulic_start(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Hold the bus; the P/M cranks the engine through C1+C2 with the crank ring torque."""
    o.friction = max(d.brake_nm, c.hold_nm)
    if seq.sequenced:
        st = starter.run(c, f.engine_running)
        if st is _S_CRANKING:
            we = f.engine_speed_radps
            fuel = o.fuel = we >= c.firing_radps
            o.sub = _S_FIRING if fuel else _S_CRANKING
            kdp = d.kdp
            if kdp > 0.0 and we < c.idle_radps:
                o.x = c.crank_ring_nm / kdp
        else:
            o.sub = st


def hydraulic_drive(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """P/M motors the carrier demand plus the load of the unfuelled engine it turns (drag, accessories, inertia)."""
    kdp = d.kdp
    if seq.sequenced and kdp > 0.0 and d.carrier_demand_nm > 0.0:
        # plus the P/M's own friction (pm_loss_feedforward: its Coulomb loss, proportional to
        # the pressure like kdp, so a constant displacement): without it a hydraulic launch
        # gave 70 N m (15-30 %) less than asked and fell behind the trace until the driver's
        # integrator caught up (campaign trip-12-0002: 1.1 % short of the conventional bus)
        o.x = (d.carrier_demand_nm + coupled_load_nm(f, c, d)) / kdp + c.pm_loss_x


def coupled_load_nm(f: SensorFrame, c: CompiledCalibration, d: Derived) -> float:
    """Carrier torque the P/M spends on what it turns besides the wheels in hydraulic drive (C0,
    C1 and C2 locked), estimated: the unfuelled engine's drag, the accessories' belt torque once
    the engine turns at idle speed or above, and the inertia of the engine, coupler and P/M
    rotor while they speed up with the bus (never negative: slowing down, their inertia helps
    and the driver's pedal takes it). Without the last two a hydraulic launch gave 15-40 % less
    wheel torque than the pedal asked: the P/M accelerates about 2 kg m^2 at the carrier with
    the bus (a fifth of the empty bus's inertia there in 1st), where the conventional bus's
    engine idles behind a slipping C0, and at 700 rpm the accessories' 140 N m came on at once
    (campaign trip-12-0149, a 13 m creep: 1.5 % short of the conventional bus)."""
    load = c.turned_engine_nm(f.engine_speed_radps, f.engine_running)
    a = d.accel_radps2
    if a > 0.0:
        load += c.hd_inertia_kgm2 * a
    return load


def dynamic_hydraulic_start(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Hydraulic drive while the turning engine is fuelled to fire (start throttle)."""
    hydraulic_drive(f, c, d, o, seq, starter)
    if seq.sequenced:
        st = starter.run(c, f.engine_running)
        if st is _S_CRANKING:
            fuel = o.fuel = f.engine_speed_radps >= c.firing_radps
            o.throttle = c.dyn_start_throttle if fuel else 0.0
            o.sub = _S_FIRING if fuel else _S_CRANKING
        else:
            o.sub = st


def engine_drive(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Engine throttle for the carrier demand; restart a stopped engine (also limp home)."""
    we = f.engine_speed_radps
    if o.reconnect:
        # C1 out of the engine's reach (c1_reconnect): engine stopped, bus brought to rest
        if f.vehicle_speed_mps >= c.stop_mps:
            o.friction = max(o.friction, c.hold_nm)
        o.sub = _S_STOP_TO_RESTART
    elif f.engine_running:
        o.fuel = True
        starter.run(c, True)
        wot = c.wot_nm_at(we)
        o.throttle = d.carrier_demand_nm / wot if wot > 1.0 else 0.0
    elif not f.c1_locked and d.w_gbin < 1.1 * c.idle_radps:
        # engine off, decoupled, and too slow to reconnect it: brake to a stop and
        # restart there (the engine_stalled transition) rather than crank the bus
        o.friction = max(o.friction, c.hold_nm)
        o.sub = _S_STOP_TO_RESTART
    elif f.c1_locked and seq.cmd[2] > 0.0:
        # the crawl bridge (C2 held): the P/M spins the coupler and the unfuelled engine up
        # through C0 slip while driving (controller.launch.pm_bridge_launch); the engine is
        # fuelled once it turns at the coupled firing floor, and fires decoupled by C0's slip
        if we >= c.coupled_fire_radps:
            o.fuel = True
            o.sub = _S_FIRING
            starter.run(c, False)
        else:
            o.sub = _S_LAUNCH
    elif (
        f.c1_locked
        and we >= c.firing_radps
        and d.w_gbin >= c.coupled_fire_radps
        and c.engine_runs_coupled(d.w_gbin, d.carrier_demand_nm)
    ):
        o.fuel = True  # turned by the vehicle: it fires without the starter
        o.sub = _S_FIRING
        starter.run(c, False)  # counts as an attempt (timeout, retry)
    elif f.c1_locked and f.c0_pressure_pa > 0.1 * c.release_pa:
        # C0 lets go first (launch control opens it), down to a tenth of its release pressure
        # (what is left carries a few per cent of its capacity): neither the starter nor the
        # idle governor of the fired engine may drive the bus
        o.sub = _S_RELEASING
    elif not seq.releasing:
        # electric start: alone with C1 open, or with C0 opened by the launch logic
        _electric_start(f, c, o, starter)


def hybrid_drive(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Engine on its operating line for the demand; the P/M holds its speed through the ring."""
    running = f.engine_running
    o.fuel = running
    if not running:
        return
    we = f.engine_speed_radps
    kdp = d.kdp
    wot = c.wot_nm_at(we)
    if wot <= 1.0:
        return
    demand = d.carrier_demand_nm
    beta = c.beta
    # sun : ring : carrier = 1 : beta : -(1 + beta); the engine's share, and what the engine
    # gives on top for the accessories on its belt (without it the sun fell 85 rpm short of
    # the carrier speed when leaving, and C1 never locked again)
    te = demand / (1.0 + beta)
    belt_nm = c.accessory_nm_at(we, True)
    c2_on = f.c2_locked and seq.cmd[2] > 0.0
    if not c2_on or kdp <= 0.0 or d.ratio <= 0.0:
        if f.c1_locked:
            # entering, C2 still synchronising (the P/M's free shaft to the ring): the engine
            # drives alone, as in engine drive
            o.throttle = demand / wot
        else:
            # C1 open without the P/M: the engine holds its speed (at least idle)
            o.throttle_sync = engine_governor(c, c.idle_radps if we < c.idle_radps else we, we)
        return
    loss_x = c.pm_loss_x if f.ring_speed_radps > 1.0 else 0.0
    if f.c1_locked:
        # C1 and C2 locked (entering before C1 lets go, leaving once it has locked again):
        # the split C1 open keeps, so that C1 carries next to nothing when it is released
        o.throttle = (te + belt_nm) / wot
        o.x = beta * te / kdp + loss_x
        return
    if o.hybrid_leaving:
        # leaving: the P/M brings the engine to the carrier speed, where C1 locks again
        w_target = f.carrier_speed_radps
        o.sub = _S_SYNCHRONISING
    else:
        w_target = c.operating_speed_radps(te)
    if w_target < c.idle_radps:
        w_target = c.idle_radps
    err = we - w_target
    o.throttle = (te + belt_nm - c.engine_inertia_kgm2 * c.engine_bw * err) / wot
    o.x = (beta * te + c.hybrid_gain * err) / kdp + loss_x


def regen_c1_open(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Low and middle tier: the P/M pumps against the sun's drag reaction, friction the rest."""
    ratio = d.ratio
    kdp = d.kdp
    if seq.sequenced and ratio > 0.0 and kdp > 0.0:
        beta = c.beta
        brake_nm = d.brake_nm
        carrier_brake_nm = brake_nm * c.eta_driveline / ratio
        ring_nm = carrier_brake_nm * beta / (1.0 + beta)
        reaction = beta * c.reaction_margin * c.drag_nm_at(f.engine_speed_radps)
        if ring_nm > reaction:
            ring_nm = reaction
        if ring_nm > kdp:
            ring_nm = kdp
        if f.ring_speed_radps > c.pm_max_speed_radps:
            ring_nm = 0.0
        o.x = -ring_nm / kdp
        o.friction = brake_nm - ring_nm * (1.0 + beta) / beta * ratio / c.eta_driveline


def regen_c1_locked(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """High tier: engine drag first, the P/M pumps what remains, friction the rest."""
    ratio = d.ratio
    kdp = d.kdp
    if seq.sequenced and ratio > 0.0 and kdp > 0.0:
        brake_nm = d.brake_nm
        carrier_brake_nm = brake_nm * c.eta_driveline / ratio
        drag = c.drag_nm_at(f.engine_speed_radps)
        ring_nm = carrier_brake_nm - drag
        if ring_nm < 0.0:
            ring_nm = 0.0
        if ring_nm > kdp:
            ring_nm = kdp
        if f.ring_speed_radps > c.pm_max_speed_radps:
            ring_nm = 0.0
        o.x = -ring_nm / kdp
        o.friction = brake_nm - (ring_nm + drag) * ratio / c.eta_driveline


def friction_braking(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    starter: Starter,
) -> None:
    """Friction brakes only; a running engine stays fuelled."""
    o.fuel = f.engine_running


CONTROL_LAWS: Final[dict[Mode, ControlLaw]] = {
    Mode.OFF: key_off,
    Mode.STANDSTILL: standstill,
    Mode.STANDSTILL_HYDRAULIC_START: standstill_hydraulic_start,
    Mode.HYDRAULIC_DRIVE: hydraulic_drive,
    Mode.DYNAMIC_HYDRAULIC_START: dynamic_hydraulic_start,
    Mode.ENGINE_DRIVE: engine_drive,
    Mode.HYBRID_DRIVE: hybrid_drive,
    Mode.BRAKING_LOW: regen_c1_open,
    Mode.BRAKING_MIDDLE: regen_c1_open,
    Mode.BRAKING_HIGH: regen_c1_locked,
    Mode.FRICTION_BRAKING: friction_braking,
    Mode.LIMP_HOME: engine_drive,
}


def law_doc(law: ControlLaw) -> str:
    """A law's docstring; for a law of the compiled build (:mod:`controller._native`, which
    keeps no docstrings) the one in this module's source file."""
    return law.__doc__ or _source_docstrings().get(law.__name__, "")


@functools.cache
def _source_docstrings() -> dict[str, str]:
    """Each top-level function's docstring in this module's source file (read once)."""
    tree = ast.parse((PACKAGE_ROOT / "control_laws.py").read_text(encoding="utf-8"))
    return {
        node.name: ast.get_docstring(node) or ""
        for node in tree.body
        if isinstance(node, ast.FunctionDef)
    }


def laws_table() -> str:
    """Markdown table of the control laws: mode, clutch targets (C0, C1, C2), the law."""
    lines = [
        "| mode | C0 | C1 | C2 | control law | what it commands |",
        "|---|---|---|---|---|---|",
    ]
    for mode, law in CONTROL_LAWS.items():
        targets = [t.name for t in MODE_CLUTCHES[mode]]
        if mode is Mode.STANDSTILL:
            off = STANDSTILL_ENGINE_OFF
            low = STANDSTILL_CRANK_READY
            targets = [
                f"{a} ({b.name} engine off" + ("" if b is e else f"; {e.name} below launch p") + ")"
                for a, b, e in zip(targets, off, low, strict=True)
            ]
        doc = law_doc(law).strip().splitlines()[0]
        lines.append(f"| {mode.name} | {' | '.join(targets)} | `{law.__name__}` | {doc} |")
    return "\n".join(lines) + "\n"


# The tables above are wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
