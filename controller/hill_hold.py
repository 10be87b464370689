"""Hill hold and roll-back protection: the friction brake the controller adds on its own.

The bus has no reverse gear here and the ECU measures no grade, so:

- **Hill hold.** While the bus stands with the accelerator released, the standstill hold
  (``standstill_hold_torque_nm``) is on; a bus come to rest with the accelerator pressed (a
  hop) is held too. When the accelerator is pressed, the hold stays on -
  into the driving mode the launch enters - until the estimated drive torque at the wheels
  reaches the lesser of ``launch_hold_torque_nm`` (the torque that holds the design grade) and
  the driver's demand, or ``launch_hold_timeout_s`` has passed since the accelerator was
  pressed. So an engine that restarts with C0 open, or a clutch still filling, leaves the bus
  held instead of rolling back.
- **Roll-back protection.** Moving backwards faster than ``ROLLBACK_MPS`` while the drive
  torque is short of that same need, the standstill hold goes on whatever the mode.

Tick-counted; reset at a key cycle.
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration

ROLLBACK_MPS: Final = 0.05  # backwards faster than this (0.18 km/h) is rolling back


class HillHold:
    """The hold torque to add (N m at the wheels, 0 if none) tick by tick."""

    __slots__ = ("_cal", "armed", "spent", "ticks")

    def __init__(self, cal: CompiledCalibration) -> None:
        self._cal = cal
        self.armed = False  # the bus stands held; the hold carries into the launch
        self.spent = False  # released during this standstill: not armed again until it ends
        self.ticks = 0  # ticks since the accelerator was pressed

    def reset(self) -> None:
        self.armed = False
        self.spent = False
        self.ticks = 0

    def step(
        self,
        standing: bool,
        accel_on: bool,
        speed_mps: float,
        demand_wheel_nm: float,
        drive_wheel_nm: float,
    ) -> float:
        """standing: in a standstill mode below the stop speed. demand_wheel_nm: what the pedal
        asks; drive_wheel_nm: the drive torque at the wheels the powertrain is estimated to
        give. Returns the friction torque to hold with (at least), N m at the wheels."""
        c = self._cal
        needed = c.launch_hold_nm if c.launch_hold_nm < demand_wheel_nm else demand_wheel_nm
        if speed_mps < -ROLLBACK_MPS and drive_wheel_nm < needed:
            return c.hold_nm  # rolling back with too little drive to stop it
        if standing and not accel_on:
            self.armed = True
            self.spent = False
            self.ticks = 0
            return c.hold_nm
        hop_armed_now = False
        if standing and not self.armed and not self.spent:
            # come to rest with the accelerator still pressed (a hop): held all the same
            self.armed = True
            self.ticks = 0
            hop_armed_now = True
        if not standing:
            self.spent = False
        if not self.armed:
            return 0.0
        self.ticks += 1
        # On the tick a hop arms the hold, the drive estimate is still that of the command
        # before the bus came to rest, which the standstill mode is taking away (the crawl
        # bridge's P/M torque, C2 releasing): judged on it, the hold let go at once and the bus
        # rolled back on +4 %. The estimate counts from the next tick, a command of the stop.
        if (drive_wheel_nm >= needed and not hop_armed_now) or self.ticks > c.launch_hold_ticks:
            self.armed = False
            self.spent = standing
            return 0.0
        return c.hold_nm
