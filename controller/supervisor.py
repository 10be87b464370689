"""The supervisory controller: one :class:`SensorFrame` in, one :class:`CommandFrame` out per tick.

:meth:`SupervisoryController.step` is the sequence of the controller's parts, in this order:

1. **Sensor checks** (:class:`~controller.faults.FaultMonitor`): debounced fault detection and a
   sanitised frame (no NaN reaches the control laws).
2. **Mode machine** (:mod:`controller.machine`): the current mode's guard list is evaluated in
   priority order; the first transition whose guards all hold fires (at most one per tick).
3. **Derived quantities** (:class:`~controller.derived.Derived`): ratio, gearbox input speed,
   ring torque at full displacement, brake and carrier torque demands, once per tick.
4. **Standstill engine policy** (:class:`~controller.control_laws.StandstillPolicy`): whether
   the engine is wanted, and the clutch targets (the mode's row of
   :data:`~controller.modes.MODE_CLUTCHES`, or engine-off at standstill).
5. **Clutch sequencer** (:class:`~controller.sequencer.ClutchSequencer`): release before
   engage, synchronise, engage within ``slip_tolerance_rpm``, confirm lock-up within
   ``lock_timeout_s`` (else the clutch fault latches); returns the commands and the phase.
6. **Synchronisers** (:class:`~controller.synchronisers.Synchronisers`): the P/M governs its
   own shaft (C2 open) or the ring (C2 locked), the engine governs the sun, to bring a slip to
   zero.
7. **Control law** of the mode (:data:`~controller.control_laws.CONTROL_LAWS`): throttle, fuel,
   starter, P/M displacement and friction brake for the mode; then the overrun fuel hold
   (:mod:`controller.fuel_hold`: a running engine stays fuelled at zero throttle in the first
   seconds of braking, so that a brake tap does not stop it).
8. **Launch control** of C0 (:mod:`controller.launch`) in the modes whose C0 target is LAUNCH;
   then the friction brake the controller adds on its own: hill hold
   (:mod:`controller.hill_hold`) and engine overrun protection (:mod:`controller.overrun`).
9. **Output guards** (:mod:`controller.output_guards`): arbitration (synchronisers over laws,
   brake over propulsion, nothing in neutral), the clutch interlock (never an engage and a
   release in the same tick), the shift gate (:mod:`controller.shifting`: no gear change under
   P/M load), then p_min/p_max, overspeed and brake limits and every command clamped finite.
10. **Diagnostics**: mode, sub-state, latched faults, braking tier.

Each part keeps its own mutable state, reset by :meth:`SupervisoryController.reset`. The
controller is deterministic and tick-counted: it keeps no wall clock and no randomness; the
same frames give bit-identical commands.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from controller.assist import FullLoadAssist, assist_carrier_nm
from controller.calibration import Calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import CONTROL_LAWS, Outputs, StandstillPolicy, c1_reconnect
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.faults import FaultMonitor
from controller.fuel_hold import OverrunHold
from controller.guards import Timers
from controller.hill_hold import HillHold
from controller.launch import c0_launch, pm_bridge_launch
from controller.machine import BRAKING, REGEN_TIERS, ModeModel, build_machine, guard_table
from controller.modes import ENGINE_DRIVE_ASSISTED, BrakingTier, Clutch, Mode, SubState
from controller.output_guards import guard_outputs
from controller.overrun import overrun_brake_nm
from controller.sequencer import ClutchSequencer
from controller.shifting import ShiftGate
from controller.signals import CommandFrame, Diagnostics, SensorFrame
from controller.starter import Starter
from controller.synchronisers import Synchronisers

# Enum members as module constants: ``Mode.X`` is an attribute lookup through the enum
# metaclass (about 70 ns, against 7 ns for a global).
_LAUNCH: Final = Clutch.LAUNCH
_OFF: Final = Clutch.OFF
_M_OFF: Final = Mode.OFF
_M_ENGINE_DRIVE: Final = Mode.ENGINE_DRIVE
_M_STANDSTILL: Final = Mode.STANDSTILL
_M_STANDSTILL_HYDRAULIC_START: Final = Mode.STANDSTILL_HYDRAULIC_START
_S_ACTIVE: Final = SubState.ACTIVE
_S_LAUNCH: Final = SubState.LAUNCH
_T_NONE: Final = BrakingTier.NONE
_REGEN_TIERS: Final = frozenset(REGEN_TIERS)  # the mode table's groups, as sets
_BRAKING: Final = frozenset(BRAKING)
_AT_REST: Final = frozenset({Mode.STANDSTILL, Mode.STANDSTILL_HYDRAULIC_START})
_TIER: Final = {
    Mode.BRAKING_LOW: BrakingTier.LOW,
    Mode.BRAKING_MIDDLE: BrakingTier.MIDDLE,
    Mode.BRAKING_HIGH: BrakingTier.HIGH,
    Mode.FRICTION_BRAKING: BrakingTier.FRICTION_ONLY,
}

TransitionListener = Callable[[str, Mode, Mode], None]


class SupervisoryController:
    """The bus ECU's supervisory controller. Construct with a calibration, ``reset()`` at key
    cycle or replay start, then call ``step(frame)`` once per period."""

    def __init__(self, calibration: Calibration | CompiledCalibration) -> None:
        if isinstance(calibration, Calibration):
            calibration = CompiledCalibration.from_calibration(calibration)
        self.cal = calibration
        self._model = ModeModel()
        self._machine = build_machine(self._model, self._on_fired)
        self._table = guard_table()
        self._listeners: list[TransitionListener] = []
        self.timers = Timers()
        self.faults = FaultMonitor(calibration)
        self.fault_policy = FaultPolicy(calibration)
        self.hill_hold = HillHold(calibration)
        # the parts, each holding its own state
        self._derived = Derived()
        self._out = Outputs()
        self._policy = StandstillPolicy()
        self._seq = ClutchSequencer()
        self._sync = Synchronisers()
        self._starter = Starter(self.fault_policy)
        self._fuel_hold = OverrunHold()
        self._assist = FullLoadAssist()
        self._shift = ShiftGate(calibration)
        self.gears = self._shift.gears
        self._fired: str | None = None
        self.reset()

    # --- public ----------------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        return Mode(self._model.state)

    def add_transition_listener(self, listener: TransitionListener) -> None:
        """listener(trigger, source, dest) is called whenever the machine takes a transition."""
        self._listeners.append(listener)

    def reset(self) -> None:
        """Back to key-off: mode OFF, timers, faults and latches cleared (a key cycle)."""
        self._machine.set_state(_M_OFF)
        self.timers.__init__()  # type: ignore[misc]
        self.faults.reset()
        self.fault_policy.reset()
        self.hill_hold.reset()
        self._derived.reset()
        self._policy.reset()
        self._seq.reset()
        self._sync.reset()
        self._starter.reset()
        self._fuel_hold.reset()
        self._assist.reset()
        self._shift.reset()
        self._x = 0.0  # last commanded P/M displacement (the fault monitor's plausibility)
        self._last: CommandFrame | None = None  # last command (the hill hold's drive estimate)
        self._diag: Diagnostics | None = None

    # --- machine hooks -----------------------------------------------------------------------

    def _on_fired(self, trigger: str) -> None:
        self._fired = trigger

    def _last_fired(self) -> str | None:
        # read through a call: after ``self._fired = None`` a type checker (and mypyc, which
        # compiles this module) narrows the attribute to None across the machine's callback
        return self._fired

    def _fire(self, trigger: str, f: SensorFrame, source: Mode) -> Mode:
        self._fired = None
        ok = self._model.trigger(trigger, f, self.cal, self.timers)  # type: ignore[attr-defined]
        if not ok or self._last_fired() != trigger:  # guards are pure: cannot happen
            raise RuntimeError(f"transition {trigger} from {source.name} did not fire")
        dest = Mode(self._model.state)
        t = self.timers
        t.ticks_in_mode = 0
        # the time at rest goes on through a restart at rest and its hand-over
        t.ticks_at_rest = t.ticks_at_rest + 1 if source in _AT_REST and dest in _AT_REST else 0
        self._seq.on_mode_change()
        self._policy.on_mode_change()
        self._starter.on_mode_change()
        if dest is _M_OFF:
            # key cycle: latched faults clear, monitors start afresh
            self.faults.reset()
            self.fault_policy.reset()
            self._starter.attempts = 0
            t.active_faults = 0
            t.hydraulics_inhibited = False
        for listener in self._listeners:
            listener(trigger, source, dest)
        return dest

    # --- the tick ----------------------------------------------------------------------------

    def step(self, frame: SensorFrame) -> tuple[CommandFrame, Diagnostics]:
        """One period: sensor frame in, command and diagnostics out (see the module docstring)."""
        c = self.cal
        faults = self.faults
        policy = self.fault_policy
        timers = self.timers
        f = faults.step(frame, self._x)
        policy.step(faults.confirmed, faults.pending)
        timers.active_faults = policy.active
        timers.hydraulics_inhibited = inhibited = policy.hydraulics_inhibited
        timers.engine_run_ticks = timers.engine_run_ticks + 1 if f.engine_running else 0
        d = self._derived  # still the last tick's: its acceleration estimate
        timers.vehicle_accel_mps2 = (
            d.accel_radps2 * c.wheel_radius_m / d.ratio if d.ratio > 0.0 else 0.0
        )
        # the mode machine: the first transition of the current mode whose guards all hold
        mode: Mode = self._model.state
        for conds, trigger, _dest in self._table[mode]:
            for guard in conds:
                if not guard(f, c, timers):
                    break
            else:
                mode = self._fire(trigger, f, mode)
                break
        else:
            timers.ticks_in_mode += 1
            timers.ticks_at_rest += 1
        d = self._derived
        d.update(f, c)
        o = self._out
        o.begin(d.brake_nm)
        targets = self._policy.decide(mode, f, c, d, o, inhibited)
        # engine drive at full load (not in the crawl bridge): the P/M assists (controller.assist)
        assisting = (
            mode is _M_ENGINE_DRIVE and targets[2] is _OFF and self._assist.step(f, c, d, inhibited)
        )
        if assisting:
            targets = ENGINE_DRIVE_ASSISTED
        else:
            self._assist.reset()
        targets = c1_reconnect(mode, f, c, d, o, targets)
        seq = self._seq
        seq.step(c, f, d, targets, faults, policy)
        sync = self._sync
        # while anything is synchronised, and once more to reset a governor's integral
        if not seq.sequenced or sync.pm_i_active or sync.c0_i_active or sync.engine_i != 0.0:
            sync.step(c, f, d, o, seq.syncing, targets[2])
        CONTROL_LAWS[mode](f, c, d, o, seq, self._starter)
        if assisting and f.c2_locked and seq.cmd[2] > 0.0:
            self._assist_law(f, d, o)
        # a brake tap does not stop a running engine (controller.fuel_hold)
        if self._fuel_hold.step(mode in _BRAKING, mode in _REGEN_TIERS, f, c):
            o.fuel = True
        if targets[0] is _LAUNCH:
            self._launch(f, d, o, seq, mode, assisting)
        if mode is not _M_OFF:
            self._hold(mode, f, d, o)
            overrun = overrun_brake_nm(c, d.w_gbin)
            if overrun > o.friction:
                o.friction = overrun
        # clutch faults raised this tick count now (limp home takes over next tick)
        timers.active_faults = active = policy.active
        timers.hydraulics_inhibited = policy.hydraulics_inhibited
        gear = self._shift.request(f, c, o, mode, self._x)
        command = guard_outputs(f, c, d, o, seq, mode, gear, inhibited)
        self._x = command.pm_displacement_cmd
        self._last = command

        # diagnostics: the last record again while nothing in it changed (compared by value:
        # the compiled build reads the record's int fields as plain ints, so an identity test
        # against the enum members would never hold there and rebuild the record every tick)
        diag = self._diag
        sub = o.sub
        if (
            diag is None
            or diag.mode != mode
            or diag.sub_state != sub
            or diag.fault_codes != active
            or diag.fault_memory != policy.memory
        ):
            diag = Diagnostics(
                mode, sub, active, _TIER.get(mode, _T_NONE), policy.latched, policy.memory
            )
            self._diag = diag
        return command, diag

    def _hold(self, mode: Mode, f: SensorFrame, d: Derived, o: Outputs) -> None:
        """Hill hold and roll-back protection (:mod:`controller.hill_hold`): at least the hold
        torque while the drive cannot yet hold the bus."""
        c = self.cal
        v = f.vehicle_speed_mps
        hold = self.hill_hold.step(
            (mode is _M_STANDSTILL or mode is _M_STANDSTILL_HYDRAULIC_START) and v < c.stop_mps,
            d.accel_on,
            v,
            c.wheel_torque_demand_nm(v, f.accel_pedal) if d.accel_on else 0.0,
            self._drive_wheel_nm(f, d),
        )
        if hold > o.friction:
            o.friction = hold

    def _drive_wheel_nm(self, f: SensorFrame, d: Derived) -> float:
        """Estimated drive torque at the wheels from the last command (for the hill hold): the
        P/M's through the locked coupler, the engine's through C1, at most what a slipping C0
        carries; none in neutral or with C0 released (it may report locked at rest)."""
        last = self._last
        if last is None or d.ratio <= 0.0 or last.c0_capacity_cmd <= 0.0:
            return 0.0
        c = self.cal
        carrier = 0.0
        if f.c1_locked:
            if f.c2_locked:
                # the displacement actuator's lag: the shift gate's first-order estimate
                carrier += self._shift.x_est * d.kdp
            if f.engine_running and last.fuel_enable:
                carrier += last.throttle * c.wot_nm_at(f.engine_speed_radps)
        if not f.c0_locked:
            c0_nm = last.c0_capacity_cmd * c.c0_capacity_nm
            carrier = c0_nm if carrier > c0_nm else carrier
        return carrier * d.ratio * c.eta_driveline

    def _assist_law(self, f: SensorFrame, d: Derived, o: Outputs) -> None:
        """Engine drive assisted (C0, C1 and C2 locked, :mod:`controller.assist`): the P/M's
        displacement for the shortfall plus its own friction (pm_loss_feedforward: with C2
        locked it loads the carrier whatever the P/M gives; uncompensated, 45 s held at 150 bar
        with next to nothing asked cost 270 N m at the wheels), and full throttle while it
        gives anything."""
        c = self.cal
        kdp = d.kdp
        if kdp <= 0.0:
            return
        nm = assist_carrier_nm(f, c, d)
        if nm > 0.0 and o.fuel:
            o.throttle = 1.0
        o.x = nm / kdp + c.pm_loss_x

    def _launch(
        self,
        f: SensorFrame,
        d: Derived,
        o: Outputs,
        seq: ClutchSequencer,
        mode: Mode,
        assisting: bool = False,
    ) -> None:
        """C0 under launch control; its throttle while it slips takes over the law's. In the
        crawl bridge (engine drive with C2 held, C1 locked) the P/M drives through it too; not
        in the full-load assist (C0 locked, :mod:`controller.assist`)."""
        if seq.cmd[2] > 0.0 and f.c1_locked and mode is _M_ENGINE_DRIVE and not assisting:
            c = self.cal
            seq.cmd[0], launch_throttle, pm_nm = pm_bridge_launch(c, f, d, seq.prev[0])
            if launch_throttle is not None:
                o.throttle = launch_throttle
            o.x = pm_nm / d.kdp + c.pm_loss_x if pm_nm > 0.0 and d.kdp > 0.0 else 0.0
            if o.sub is _S_ACTIVE:
                o.sub = _S_LAUNCH
            return
        seq.cmd[0], launch_throttle = c0_launch(
            self.cal,
            f,
            d,
            seq.prev[0],
            # fuelled, cranking, or to be started: the engine must not be dragged
            o.fuel or o.start or (o.engine_wanted and not f.engine_running),
            seq.releasing,
        )
        if launch_throttle is not None:
            o.throttle = launch_throttle
            if o.sub is _S_ACTIVE:
                o.sub = _S_LAUNCH
