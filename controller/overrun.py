"""Engine overrun protection: the friction brake the controller adds when the wheels drive the
gearbox input faster than the engine may turn.

Driving, the gear choice upshifts above 0.9 x the engine's maximum speed
(:data:`controller.gears.REV_LIMIT_FRACTION`), and the output guards cut the throttle above it.
In top gear nothing is left to upshift to: on a long enough downhill gravity alone takes the bus
faster, and the wheels drive the coupled engine past its maximum speed, whatever the pedal.
A trace that asks more than the bus's top speed does exactly that: on -5.3 % an HD-UDDS window
scaled x1.13 asked 106 km/h of a bus whose engine reaches its 2,500 rpm at 97 km/h in 5th, and
both buses, hybrid and conventional, ran their engines at up to 2,730 rpm for 36 s (3,560 ticks
over the bound of 1.05 x maximum speed, campaign trip-12-0257).

So, as a bus's downhill speed control does with its retarder and brakes, the controller brakes
once the gearbox input exceeds the engine's maximum speed: a proportional friction torque that
reaches the full brake at :data:`OVERRUN_BAND` above it. Holding the bus on a steep downhill takes
a few per cent of the brake, so the speed settles within a fraction of a per cent of the maximum.
Pure and stateless: the torque is a function of this tick's gearbox input speed.
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration

# full friction brake this fraction above the engine's maximum speed (the invariant's bound is
# 1.05 x); the loop gain it gives on a 17.7 t bus is about 5 1/s, well inside the 100 Hz tick
OVERRUN_BAND: Final = 0.04


def overrun_brake_nm(c: CompiledCalibration, gearbox_input_radps: float) -> float:
    """Friction brake (N m at the wheels, >= 0) that holds the gearbox input at the engine's
    maximum speed; 0 at or below it."""
    excess = gearbox_input_radps - c.engine_max_radps
    if excess <= 0.0:
        return 0.0
    nm = c.brake_max_nm * excess / (OVERRUN_BAND * c.engine_max_radps)
    return nm if nm < c.brake_max_nm else c.brake_max_nm
