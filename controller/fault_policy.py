"""The fault-reaction policy: what a detected fault does, like an ECU's diagnostic manager.

The sensor monitor (:class:`~controller.faults.FaultMonitor`) says which fault conditions are
present and which are confirmed (outlasted their debounce); the clutch sequencer reports a
clutch that did not lock in time; the starter reports an engine that would not fire. This
policy turns those symptoms into reactions (docs/faults.md tables each fault):

| class | faults | reaction | recovery | latches |
|---|---|---|---|---|
| healable sensor | SENSOR_MISSING, SENSOR_OUT_OF_RANGE, SENSOR_FROZEN | limp home while active | healed once the condition has been absent ``sensor_heal_time_s`` | at the ``sensor_latch_occurrences``-th occurrence in a key cycle |
| implausible | SENSOR_IMPLAUSIBLE, ACCUMULATOR_OVERPRESSURE, PM_OVERSPEED | limp home | none (key cycle) | at once |
| sequencing | CLUTCH_C0/C1/C2_NO_LOCK | release and retry after a back-off (``clutch_retry_backoff_s``, doubling), ``clutch_retries`` times; then one occurrence: hydraulics inhibited (engine only) for ``degrade_time_s`` | the inhibition ends by time | at the ``clutch_latch_occurrences``-th occurrence in a key cycle |
| engine start | ENGINE_NO_FIRE | the starter's own retries (``max_attempts``, ``retry_pause_s``) | none (key cycle) | after the last attempt |

| output | meaning |
|---|---|
| ``active`` | bits whose reaction (limp home) is in force: confirmed and not healed, or latched |
| ``latched`` | bits latched until the key cycles: a technician must look at them |
| ``memory`` | every fault confirmed (or sequencing occurrence counted) since key-on |
| ``occurrences[fault]`` | confirmed occurrences of each fault since key-on |
| ``hydraulics_inhibited`` | a sequencing occurrence's degradation is running (engine only) |

Tick-counted, deterministic; reset at a key cycle.
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration
from controller.modes import Fault

HEALABLE: Final = int(Fault.SENSOR_MISSING | Fault.SENSOR_OUT_OF_RANGE | Fault.SENSOR_FROZEN)
LATCH_AT_ONCE: Final = int(
    Fault.SENSOR_IMPLAUSIBLE
    | Fault.ACCUMULATOR_OVERPRESSURE
    | Fault.PM_OVERSPEED
    | Fault.ENGINE_NO_FIRE
)
CLUTCH_FAULTS: Final = (Fault.CLUTCH_C0_NO_LOCK, Fault.CLUTCH_C1_NO_LOCK, Fault.CLUTCH_C2_NO_LOCK)
_SENSOR_BITS: Final = tuple(f for f in Fault if int(f) & (HEALABLE | LATCH_AT_ONCE))


class FaultPolicy:
    """Reactions to confirmed faults: limp home, healing, degradation, latching."""

    __slots__ = (
        "_cal",
        "_clutch_tries",
        "_inhibit_ticks",
        "_prev_confirmed",
        "_quiet",
        "active",
        "latched",
        "memory",
        "occurrences",
    )

    def __init__(self, cal: CompiledCalibration) -> None:
        self._cal = cal
        self.active = 0
        self.latched = 0
        self.memory = 0
        self.occurrences: dict[Fault, int] = {f: 0 for f in Fault if f}
        self._prev_confirmed = 0
        self._quiet = {f: 0 for f in _SENSOR_BITS}  # ticks each active fault's condition absent
        self._clutch_tries = [0, 0, 0]  # failed lock attempts of the current occurrence
        self._inhibit_ticks = 0

    def reset(self) -> None:
        """Key cycle: everything cleared (the fault memory of a real ECU would be kept in
        non-volatile memory; here the log keeps it)."""
        self.__init__(self._cal)  # type: ignore[misc]

    @property
    def hydraulics_inhibited(self) -> bool:
        return self._inhibit_ticks > 0

    def _occur(self, fault: Fault) -> int:
        n = self.occurrences[fault] + 1
        self.occurrences[fault] = n
        self.memory |= int(fault)
        return n

    def latch(self, fault: Fault) -> None:
        """Latch at once (until the key cycles)."""
        if not self.latched & int(fault):
            self._occur(fault)
        self.latched |= int(fault)
        self.active |= int(fault)

    def step(self, confirmed: int, pending: int) -> None:
        """One tick of the sensor faults: the monitor's confirmed and pending bits."""
        if self._inhibit_ticks > 0:
            self._inhibit_ticks -= 1
        new = confirmed & ~self._prev_confirmed
        self._prev_confirmed = confirmed
        c = self._cal
        if new:
            for f in _SENSOR_BITS:
                bit = int(f)
                if not new & bit or self.latched & bit:
                    continue
                n = self._occur(f)
                self.active |= bit
                self._quiet[f] = 0
                if bit & LATCH_AT_ONCE or n >= c.sensor_latch_occurrences:
                    self.latched |= bit
        healing = self.active & HEALABLE & ~self.latched
        if healing:
            for f in _SENSOR_BITS:
                bit = int(f)
                if not healing & bit:
                    continue
                if pending & bit:
                    self._quiet[f] = 0
                    continue
                q = self._quiet[f] + 1
                self._quiet[f] = q
                if q >= c.heal_ticks:
                    self.active &= ~bit  # healed; the memory keeps it

    def clutch_locked(self, i: int) -> None:
        """Clutch i locked: its current sequence succeeded."""
        self._clutch_tries[i] = 0

    def clutch_timeout(self, i: int) -> int:
        """Clutch i has not locked within lock_timeout_s. Returns the back-off (ticks) to wait
        with the clutch released before synchronising it again; 0 when the retries are spent:
        then the occurrence is counted and the hydraulics are inhibited for degrade_time_s, or
        the fault latches at its clutch_latch_occurrences-th occurrence."""
        c = self._cal
        tries = self._clutch_tries[i] + 1
        if tries <= c.clutch_retries:
            self._clutch_tries[i] = tries
            return max(1, c.clutch_backoff_ticks << (tries - 1))
        self._clutch_tries[i] = 0
        fault = CLUTCH_FAULTS[i]
        if self._occur(fault) >= c.clutch_latch_occurrences:
            self.latched |= int(fault)
            self.active |= int(fault)
        else:
            self._inhibit_ticks = c.degrade_ticks
        return 0


# The policy table in the module docstring is wider than the line limit on purpose.
# ruff: noqa: E501
