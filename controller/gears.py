"""Gear selection: a shift schedule over vehicle speed with hysteresis, its own small module.

Driving: upshift n -> n+1 above ``up[n-1]`` and downshift n+1 -> n below ``down[n-1]``, both
interpolated between the pedal-0 and pedal-1 columns. While regenerating the selector only
downshifts, earlier (``regen_down``), to raise the P/M speed and so its braking torque at the
wheels, but never into a gear that would over-speed the P/M. In every mode using the P/M an
upshift is forced when the P/M would exceed ``pm_speed_margin`` x its maximum speed.
A shift is held for at least ``min_time_between_shifts_s``; during a shift (gear reported 0)
the request holds, except that a driving downshift still in neutral goes on down to the gear
the schedule wants now (the gearbox engages the gear requested at the end of its neutral time):
braking ends in 3rd at 9 km/h with the pedal just touched, the schedule wants 2nd, the driver
floors the pedal in the 0.4 s of neutral, and the second downshift 2 -> 1 a second later cost
hop launches on hills a second torque interruption (campaign trips 0030, 0033, 0295, 0422).

Driving, the selector also upshifts when the gearbox input turns faster than
:data:`REV_LIMIT_FRACTION` of the engine's maximum speed, and never downshifts into such a gear,
whatever the schedule says: the schedule is a function of pedal and speed, and a full-pedal
upshift line above the speed the engine's governor allows in a gear leaves the bus in it at the
governor for good (at 0f474f7 the baseline's 3 -> 4 line at 55 km/h, 3rd gear governed at
54.5 km/h: a 60 km/h cruise held 54.5 km/h, campaign trip-12-0067, 6.6 % short).
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration

# Upshift above this fraction of the engine's maximum speed (the governor's droop begins
# below it: the engine at full load reached 2406 of its 2500 rpm); 0.9 leaves every full-pedal
# upshift line of the shipped schedules where it is except one above it (see the docstring).
REV_LIMIT_FRACTION: Final = 0.9


class GearSelector:
    """Requested gear from speed, pedal and the mode's P/M speed factor. Tick-counted state."""

    __slots__ = ("_cal", "_downshifting", "_since_shift", "requested")

    def __init__(self, cal: CompiledCalibration) -> None:
        self._cal = cal
        self.requested = 1
        self._since_shift = 1 << 30
        self._downshifting = False

    def reset(self) -> None:
        self.requested = 1
        self._since_shift = 1 << 30
        self._downshifting = False

    def step(
        self,
        speed_mps: float,
        accel_pedal: float,
        engaged_gear: int,
        regen: bool,
        ring_factor: float,
    ) -> int:
        """One tick. ring_factor: P/M speed per carrier speed in this mode (0 if the P/M is idle).

        Returns the requested gear (1..N).
        """
        c = self._cal
        self._since_shift += 1
        g = self.requested
        wheel_radps = speed_mps / c.wheel_radius_m
        pm_limit = c.pm_speed_margin * c.pm_max_speed_radps
        if engaged_gear != g or self._since_shift < c.shift_gap_ticks:
            # shift in progress (gear 0 or not yet the requested one), or too soon after one;
            # but a driving downshift still in neutral goes on down to the gear the schedule
            # wants now (the target is engaged only at the end of the neutral time)
            if engaged_gear == 0 and self._downshifting and not regen and speed_mps >= c.stop_mps:
                lower = self._lowest_wanted(g, speed_mps, accel_pedal, wheel_radps)
                if lower < g and (
                    ring_factor <= 0.0
                    or wheel_radps * c.overall_ratio(lower) * ring_factor <= pm_limit
                ):
                    self.requested = lower
            elif engaged_gear == g:
                self._downshifting = False
            return self.requested
        n = c.n_gears
        new = g
        if speed_mps < c.stop_mps:
            new = 1
        elif regen:
            if g > 1 and speed_mps < c.regen_down_mps[g - 2]:
                lower_pm = wheel_radps * c.overall_ratio(g - 1) * ring_factor
                if lower_pm < pm_limit:
                    new = g - 1
        else:
            rev_limit = REV_LIMIT_FRACTION * c.engine_max_radps
            if g < n and (
                speed_mps > c.upshift_mps(g, accel_pedal)
                or wheel_radps * c.overall_ratio(g) > rev_limit
            ):
                new = g + 1
            # downshift straight to the lowest gear the schedule wants at this speed and pedal
            # (skip shifts): each shift is a torque interruption (0.4 s in neutral, and in the
            # P/M modes the P/M unloaded first). Braking ends in a high gear (regeneration
            # hardly downshifts), and one gear at a time a hop's dip at 5 km/h took 3 -> 2 ->
            # 1 with two interruptions in 1.5 s (campaign trip-12-0019)
            if new == g:
                new = self._lowest_wanted(g, speed_mps, accel_pedal, wheel_radps)
        if (
            new == g
            and g < n
            and ring_factor > 0.0
            and wheel_radps * c.overall_ratio(g) * ring_factor > pm_limit
        ):
            new = g + 1  # forced upshift: the P/M would over-speed in this gear
        if (
            new < g
            and ring_factor > 0.0
            and wheel_radps * c.overall_ratio(new) * ring_factor > pm_limit
        ):
            new = g  # never downshift into P/M over-speed
        if new != g:
            self.requested = new
            self._since_shift = 0
            self._downshifting = new < g and not regen
        return self.requested

    def _lowest_wanted(
        self, g: int, speed_mps: float, accel_pedal: float, wheel_radps: float
    ) -> int:
        """The lowest gear at or below g whose downshift lines this speed and pedal are under
        (never into a gear turning the gearbox input above the rev limit)."""
        c = self._cal
        rev_limit = REV_LIMIT_FRACTION * c.engine_max_radps
        new = g
        while new > 1:
            if not (
                speed_mps < c.downshift_mps(new, accel_pedal)
                and wheel_radps * c.overall_ratio(new - 1) <= rev_limit
            ):
                break
            new -= 1
        return new
