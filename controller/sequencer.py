"""The clutch sequencer: from the clutches a mode wants to the three capacity commands.

The mode table (:data:`~controller.modes.MODE_CLUTCHES`, or
:data:`~controller.modes.STANDSTILL_ENGINE_OFF` when the standstill engine policy says so) gives
what each clutch should be: OFF, ON, HOLD (keep it if locked, never newly engage) or LAUNCH
(C0 under :mod:`controller.launch`). Per tick:

1. **release**: clutches to release are released first, and nothing is newly engaged until
   their pressure is down (``release_pressure``) or ``release_timeout_s`` has passed;
2. **synchronise**: a clutch to engage whose slip exceeds ``slip_tolerance_rpm`` is left open
   and marked *syncing*; :mod:`controller.synchronisers` then brings its slip to zero;
3. **engage**: a clutch within tolerance (on a slip computed from trusted speeds) is applied;
   once applied it stays applied while the mode wants it, even if it slips for a moment;
4. **confirm**: lock-up must follow within ``lock_timeout_s`` of asking. A clutch that does
   not lock in time is a sequencing timeout, not (yet) a hardware fault: the fault policy
   (:mod:`controller.fault_policy`) has it released for a back-off and synchronised afresh
   (sub-state CLUTCH_RETRY), then degrades the bus to engine only for a while, and latches the
   clutch's NO_LOCK fault only when the symptom repeats (docs/faults.md).

Finally :meth:`ClutchSequencer.interlock` makes sure no clutch is engaged in a tick in which
another one is released. The phase (RELEASING, SYNCHRONISING, ENGAGING or ACTIVE) is reported
as the diagnostics sub-state while it is not ACTIVE.
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.faults import FLOAT_FIELDS, FaultMonitor
from controller.modes import Clutch, SubState
from controller.signals import SensorFrame

# sensor channels whose values make up each clutch's slip (C0, C1, C2)
_SLIP_CHANNELS: Final = (
    frozenset(FLOAT_FIELDS.index(n) for n in ("carrier_speed_radps", "vehicle_speed_mps")),
    frozenset(FLOAT_FIELDS.index(n) for n in ("engine_speed_radps", "carrier_speed_radps")),
    frozenset(FLOAT_FIELDS.index(n) for n in ("pm_speed_radps", "ring_speed_radps")),
)
_OFF: Final = Clutch.OFF
_ON: Final = Clutch.ON
_HOLD: Final = Clutch.HOLD
_S_ACTIVE: Final = SubState.ACTIVE
_S_CLUTCH_RETRY: Final = SubState.CLUTCH_RETRY
_S_ENGAGING: Final = SubState.ENGAGING
_S_RELEASING: Final = SubState.RELEASING
_S_SYNCHRONISING: Final = SubState.SYNCHRONISING


class ClutchSequencer:
    """Release, synchronise, engage and confirm C0, C1 and C2 (see the module docstring).

    State: ``prev`` (last tick's commands, as the output guards left them), ``wait`` (ticks each
    clutch has been asked for without locking), ``backoff`` (ticks each clutch is still held
    released before a retry) and ``release_ticks``. Results of :meth:`step`,
    valid until the next tick: ``cmd`` (this tick's commands, C0 still to be set by launch
    control when the mode says LAUNCH), ``syncing`` (clutches left open to be synchronised),
    ``releasing``, ``sequenced`` (nothing releasing or syncing: the mode's control law may act)
    and ``phase``.
    """

    __slots__ = (
        "backoff",
        "cmd",
        "phase",
        "prev",
        "release_ticks",
        "releasing",
        "sequenced",
        "syncing",
        "wait",
    )

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Key-off: all clutches commanded open, no timers running."""
        self.prev = [0.0, 0.0, 0.0]
        self.cmd = self.prev
        self.wait = [0, 0, 0]
        self.backoff = [0, 0, 0]
        self.release_ticks = 0
        self.syncing = [False, False, False]
        self.releasing = False
        self.sequenced = True
        self.phase = _S_ACTIVE

    def on_mode_change(self) -> None:
        """A new mode: the lock and release timeouts (and retry back-offs) start afresh."""
        self.wait = [0, 0, 0]
        self.backoff = [0, 0, 0]
        self.release_ticks = 0

    def step(
        self,
        c: CompiledCalibration,
        f: SensorFrame,
        d: Derived,
        targets: tuple[Clutch, Clutch, Clutch],
        faults: FaultMonitor,
        policy: FaultPolicy,
    ) -> None:
        """One tick of sequencing towards ``targets`` (C0, C1, C2); see the class docstring.

        Release first; while a release is under way, only clutches already applied stay
        applied; otherwise synchronise, engage and confirm."""
        locked = (f.c0_locked, f.c1_locked, f.c2_locked)
        wc = f.carrier_speed_radps
        slip = (
            wc - d.w_gbin if d.ratio > 0.0 else 1.0e9,
            f.engine_speed_radps - wc,
            f.pm_speed_radps - f.ring_speed_radps,
        )
        cmd = [0.0, 0.0, 0.0]
        syncing = [False, False, False]
        releasing = self._release(c, f, targets, locked, slip, cmd)
        if releasing:
            backing_off = False
            prev = self.prev
            for i in range(3):  # clutches already applied stay; nothing new is applied
                if targets[i] is _ON and (locked[i] or prev[i] > 0.0):
                    cmd[i] = 1.0
        else:
            backing_off = self._engage(c, targets, locked, slip, cmd, syncing, faults, policy)
        self.cmd = cmd
        self.syncing = syncing
        self.releasing = releasing
        self.sequenced = (
            not releasing and not backing_off and not (syncing[0] or syncing[1] or syncing[2])
        )

    def _release(
        self,
        c: CompiledCalibration,
        f: SensorFrame,
        targets: tuple[Clutch, Clutch, Clutch],
        locked: tuple[bool, bool, bool],
        slip: tuple[float, float, float],
        cmd: list[float],
    ) -> bool:
        """The release step: whether a clutch to release (OFF) still has pressure above
        ``release_pa`` (Pa) or was commanded last tick, until ``release_timeout_ticks``. A HOLD
        clutch that is locked, or applied and within the slip tolerance (rad/s), keeps its
        command in ``cmd``; one not kept is released as an OFF one is. Sets ``phase`` to
        RELEASING while releasing, else ACTIVE."""
        pressure = (f.c0_pressure_pa, f.c1_pressure_pa, f.c2_pressure_pa)
        tol = c.slip_tol_radps
        prev = self.prev
        releasing = False
        self.phase = _S_ACTIVE
        for i in range(3):
            want = targets[i]
            if want is _OFF:
                # released once its pressure is down: a clutch carrying no torque may still
                # report "locked" (no slip) at low pressure, which is no reason to wait
                if pressure[i] > c.release_pa or prev[i] > 0.0:
                    releasing = True
            elif want is _HOLD:
                if locked[i] or (prev[i] > 0.0 and abs(slip[i]) <= tol):
                    cmd[i] = 1.0
                elif pressure[i] > c.release_pa or prev[i] > 0.0:
                    # a HOLD clutch not kept is being let go: released like an OFF one
                    # (engine drive's crawl bridge asks C2 HOLD the tick after C2 was let
                    # go; counted as released, C0 was newly applied 2 ticks into the release)
                    releasing = True
        if releasing:
            self.release_ticks += 1
            if self.release_ticks < c.release_timeout_ticks:
                self.phase = _S_RELEASING
            else:
                releasing = False  # released by time (fill lag elapsed); go on
        else:
            self.release_ticks = 0
        return releasing

    def _engage(
        self,
        c: CompiledCalibration,
        targets: tuple[Clutch, Clutch, Clutch],
        locked: tuple[bool, bool, bool],
        slip: tuple[float, float, float],
        cmd: list[float],
        syncing: list[bool],
        faults: FaultMonitor,
        policy: FaultPolicy,
    ) -> bool:
        """Synchronise, engage and confirm each clutch the mode wants ON (nothing releasing).

        Sets its command in ``cmd`` when locked, already applied, or within the slip tolerance
        (rad/s) on trusted speeds, else marks it in ``syncing``; counts the lock timeout
        (ticks) and asks the fault policy on expiry. Sets ``phase`` and returns whether a
        clutch is held released for a retry back-off."""
        tol = c.slip_tol_radps
        prev = self.prev
        wait = self.wait
        backoff = self.backoff
        backing_off = False
        phase = _S_ACTIVE
        for i in range(3):
            if targets[i] is not _ON:
                continue
            if locked[i]:
                cmd[i] = 1.0
                wait[i] = 0
                policy.clutch_locked(i)
                continue
            if backoff[i] > 0:
                # retry back-off: held released, then synchronised afresh
                backoff[i] -= 1
                backing_off = True
                phase = _S_CLUTCH_RETRY
                continue
            wait[i] += 1
            if wait[i] > c.lock_timeout_ticks:
                # not locked in time: the policy says retry (after a back-off), degrade
                # or (at the n-th occurrence) latch
                wait[i] = 0
                backoff[i] = policy.clutch_timeout(i)
                if backoff[i] > 0:
                    backing_off = True
                    phase = _S_CLUTCH_RETRY
                    continue
            if prev[i] > 0.0:
                # applied already (engaged within tolerance, still filling, or slipping
                # after a torque peak or a gear change): keep the clamp, it re-locks by
                # itself; dropping a loaded clutch would let the engine race
                cmd[i] = 1.0
                if phase is _S_ACTIVE:
                    phase = _S_ENGAGING
                continue
            syncing[i] = True
            # never newly apply a clutch on a slip computed from a speed that is missing or
            # out of its valid range this tick: the real slip is unknown
            if abs(slip[i]) <= tol and not (
                faults.substituted and _SLIP_CHANNELS[i].intersection(faults.substituted)
            ):
                cmd[i] = 1.0
                if phase is _S_ACTIVE:
                    phase = _S_ENGAGING
            else:
                phase = _S_SYNCHRONISING
        self.phase = phase
        return backing_off

    def interlock(self) -> None:
        """Never an engage and a release in the same tick: hold back this tick's engagements."""
        p0, p1, p2 = self.prev
        cmd = self.cmd
        c0, c1, c2 = cmd
        # unrolled over C0, C1, C2 (the per-tick path)
        released_now = (
            (p0 > 0.0 and c0 == 0.0) or (p1 > 0.0 and c1 == 0.0) or (p2 > 0.0 and c2 == 0.0)
        )
        if released_now:
            if p0 == 0.0 and c0 > 0.0:
                cmd[0] = 0.0
            if p1 == 0.0 and c1 > 0.0:
                cmd[1] = 0.0
            if p2 == 0.0 and c2 > 0.0:
                cmd[2] = 0.0
