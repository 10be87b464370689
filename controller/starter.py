"""Engine start attempts: crank (starter or P/M) until it runs, time out, pause, retry."""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration
from controller.fault_policy import FaultPolicy
from controller.modes import Fault, SubState

_S_ACTIVE: Final = SubState.ACTIVE
_S_CRANKING: Final = SubState.CRANKING
_S_RETRY_PAUSE: Final = SubState.RETRY_PAUSE
_F_ENGINE_NO_FIRE: Final = Fault.ENGINE_NO_FIRE


class Starter:
    """Engine start attempts: crank (starter or P/M) until it runs, time out, pause, retry.

    After ``max_attempts`` failed attempts ENGINE_NO_FIRE latches in ``faults`` (the fault
    policy: a repeated symptom). Attempts
    reset once the engine runs and at a key cycle (:meth:`reset`); a mode change ends the
    attempt and its pause (:meth:`on_mode_change`) but keeps the count.
    """

    __slots__ = ("attempts", "faults", "pausing", "ticks")

    def __init__(self, faults: FaultPolicy) -> None:
        self.faults = faults
        self.reset()

    def reset(self) -> None:
        """Key cycle: no attempt in progress, none counted."""
        self.attempts = 0
        self.pausing = False
        self.ticks = 0

    def on_mode_change(self) -> None:
        """A new mode: the attempt in progress (or its pause) ends; the count stays."""
        self.pausing = False
        self.ticks = 0

    def run(self, c: CompiledCalibration, running: bool) -> SubState:
        """One tick of an attempt. Returns CRANKING (keep turning), RETRY_PAUSE or ACTIVE."""
        if running:
            self.attempts = 0
            self.pausing = False
            self.ticks = 0
            return _S_ACTIVE
        if self.attempts >= c.max_attempts:
            return _S_RETRY_PAUSE  # given up until the key cycles (starter protection)
        self.ticks += 1
        if self.pausing:
            if self.ticks >= c.retry_pause_ticks:
                self.pausing = False
                self.ticks = 0
            return _S_RETRY_PAUSE
        if self.ticks > c.crank_timeout_ticks:
            self.attempts += 1
            self.pausing = True
            self.ticks = 0
            if self.attempts >= c.max_attempts:
                self.faults.latch(_F_ENGINE_NO_FIRE)
            return _S_RETRY_PAUSE
        return _S_CRANKING
