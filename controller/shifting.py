"""The shift gate: a gear change is requested only once the P/M is unloaded.

:class:`~controller.gears.GearSelector` says which gear the schedule wants. The gate passes a
change on to the gearbox only once the P/M's displacement (which lags the command by
``pm_displacement_lag_s``) has come down below 5 %, so that no P/M torque acts on the coupler
while the gearbox is in neutral (it would spin the free coupler, even backwards); meanwhile it
commands the displacement to zero (unless a synchroniser needs the P/M) and reports SHIFTING.

The P/M speed per carrier speed that the gear choice protects (:func:`ring_factors`) is the mode's,
except that a mode with C1 locked (ring = carrier) counts as C1-open while C1 is not yet locked.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

from controller.compiled import CompiledCalibration
from controller.gears import GearSelector
from controller.modes import Mode, SubState
from controller.signals import SensorFrame

if TYPE_CHECKING:
    from controller.control_laws import Outputs

_M_OFF: Final = Mode.OFF
_S_ACTIVE: Final = SubState.ACTIVE
_S_SHIFTING: Final = SubState.SHIFTING
# regenerative braking modes: the schedule downshifts for regeneration
_REGEN: Final = frozenset({Mode.BRAKING_LOW, Mode.BRAKING_MIDDLE, Mode.BRAKING_HIGH})


def c1_open_ring_factor(c: CompiledCalibration) -> float:
    """P/M (ring) speed per carrier speed with C1 open and the engine (sun) at rest."""
    return (1.0 + c.beta) / c.beta


def ring_factors(c: CompiledCalibration) -> dict[Mode, float]:
    """P/M speed per carrier speed in each mode with C2 locked (0 where the P/M is free)."""
    c1_open = c1_open_ring_factor(c)
    factors = {mode: 0.0 for mode in Mode}  # not dict.fromkeys: mypyc fails on an Enum class
    for mode in (Mode.HYDRAULIC_DRIVE, Mode.DYNAMIC_HYDRAULIC_START, Mode.BRAKING_HIGH):
        factors[mode] = 1.0
    for mode in (Mode.BRAKING_LOW, Mode.BRAKING_MIDDLE, Mode.HYBRID_DRIVE):
        factors[mode] = c1_open
    return factors


class ShiftGate:
    """Holds a gear change back until the P/M is unloaded (see the module docstring).

    State: ``gear_cmd`` (the gear requested of the gearbox) and ``x_est`` (estimate of the
    P/M's actual displacement, a first-order lag of the command).
    """

    __slots__ = ("_c1_open_factor", "_ring_factor", "gear_cmd", "gears", "x_est")

    def __init__(self, c: CompiledCalibration) -> None:
        self.gears = GearSelector(c)
        self._ring_factor = ring_factors(c)
        self._c1_open_factor = c1_open_ring_factor(c)
        self.reset()

    def reset(self) -> None:
        """Key-off: neutral requested, P/M displacement at rest."""
        self.gears.reset()
        self.gear_cmd = 0
        self.x_est = 0.0

    def request(
        self, f: SensorFrame, c: CompiledCalibration, o: Outputs, mode: Mode, x_prev: float
    ) -> int:
        """The gear to request this tick; may zero ``o.x`` and set ``o.sub`` to SHIFTING.

        x_prev: the P/M displacement commanded last tick (the displacement estimate follows
        it with the actuator's first-order lag before it is used).
        """
        if c.pm_lag_s > 0.0:
            self.x_est += (x_prev - self.x_est) * (c.dt_s / (c.pm_lag_s + c.dt_s))
        else:
            self.x_est = x_prev
        if mode is _M_OFF:
            self.gear_cmd = 0
            return 0
        ring_factor = self._ring_factor[mode]
        if ring_factor == 1.0 and not f.c1_locked:
            # a C1-locked mode still synchronising C1 (a dynamic start raising the engine, a
            # relock): the ring turns faster than the carrier, up to (1 + beta) / beta x with the
            # engine at rest. Judged at 1.0, a dynamic start downshifted 4 -> 3 at 40 km/h with
            # the engine running down and put the P/M at 2,700 rpm (limit 2,400; trip-12-0368)
            ring_factor = self._c1_open_factor
        wanted = self.gears.step(
            f.vehicle_speed_mps, f.accel_pedal, f.gear, mode in _REGEN, ring_factor
        )
        gear_cmd = self.gear_cmd
        if wanted != gear_cmd and gear_cmd != 0:
            x_est = self.x_est
            if x_est > 0.05 or x_est < -0.05:
                if o.x_sync is None:
                    o.x = 0.0  # unload first; shift next ticks
                if o.sub is _S_ACTIVE:
                    o.sub = _S_SHIFTING
                return gear_cmd
        self.gear_cmd = wanted
        return wanted
