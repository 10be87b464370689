"""The quantities every part of the controller's tick needs, derived once per tick.

:class:`Derived` is filled in place from the sanitised sensor frame at the start of each tick
(one instance per controller, so that the per-tick path allocates nothing for it). The parts -
the standstill engine policy, the clutch sequencer, the synchronisers, the control laws, launch
control and the output guards - receive it beside the frame and never write it; the measured
speeds, pressure and pedals they read from the frame itself.

| name | unit | meaning / sign |
|---|---|---|
| ratio | 1 | overall gearbox x final-drive ratio of the engaged gear; 0 in neutral |
| w_gbin | rad/s | gearbox input speed the wheels imply (``v / r_wheel * ratio``) |
| kdp | N m | ring torque of the P/M at full displacement at this pressure (>= 0) |
| brake_nm | N m | wheel braking torque the brake pedal asks for (>= 0; 0 below ``brake_off``) |
| accel_on / brake_on | bool | pedal pressed past its ``on`` threshold |
| carrier_demand_nm | N m | carrier torque the accelerator asks for (0 in neutral, under braking or below ``accel_off``) |
| accel_radps2 | rad/s^2 | gearbox input acceleration the wheels imply, low-pass filtered (``acceleration_filter_s``); 0 in neutral and on the tick a gear changes |
"""

from __future__ import annotations

from controller.compiled import CompiledCalibration
from controller.signals import SensorFrame


class Derived:
    """The per-tick derived quantities (see the module docstring for the table)."""

    __slots__ = (
        "_ratio_prev",
        "_w_prev",
        "accel_on",
        "accel_radps2",
        "brake_nm",
        "brake_on",
        "carrier_demand_nm",
        "kdp",
        "ratio",
        "w_gbin",
    )

    def __init__(self) -> None:
        self.accel_on = self.brake_on = False
        self.ratio = self.w_gbin = self.kdp = self.brake_nm = self.carrier_demand_nm = 0.0
        self.accel_radps2 = self._w_prev = self._ratio_prev = 0.0

    def reset(self) -> None:
        """Forget the previous tick (the acceleration estimate starts from 0)."""
        self.__init__()  # type: ignore[misc]

    def update(self, f: SensorFrame, c: CompiledCalibration) -> None:
        """Fill in from the sanitised frame ``f`` (no NaN) and the calibration."""
        v = f.vehicle_speed_mps
        accel = f.accel_pedal
        brake = f.brake_pedal
        ratio = self.ratio = c.overall_ratio(f.gear)
        w = self.w_gbin = v / c.wheel_radius_m * ratio
        if ratio > 0.0 and ratio == self._ratio_prev:
            dt = c.dt_s
            raw = (w - self._w_prev) / dt
            # no faster than the full pedal could accelerate the bus (a speed step, a glitch)
            cap = c.drive_accel_max_mps2 / c.wheel_radius_m * ratio
            raw = cap if raw > cap else (-cap if raw < -cap else raw)
            self.accel_radps2 += (raw - self.accel_radps2) * dt / (c.accel_filter_s + dt)
        else:
            self.accel_radps2 = 0.0
        self._w_prev = w
        self._ratio_prev = ratio
        self.kdp = c.pm_max_ring_nm(f.accumulator_pressure_pa)
        self.brake_nm = (
            c.mass_eq_kg * c.decel_demand_mps2(brake) * c.wheel_radius_m
            if brake >= c.brake_off
            else 0.0
        )
        self.accel_on = accel >= c.accel_on
        brake_on = self.brake_on = brake >= c.brake_on
        if ratio > 0.0 and accel >= c.accel_off and not brake_on:
            self.carrier_demand_nm = c.wheel_torque_demand_nm(v, accel) / (ratio * c.eta_driveline)
        else:
            self.carrier_demand_nm = 0.0


# The table above is wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
