"""Full-load assist: in engine drive at full load the P/M adds its torque to the engine's.

With C0 and C1 locked the coupler turns as one body at the gearbox input speed, and the ring
with it; C2 synchronised (the free P/M shaft governed to the ring speed, as for any C2
engagement) puts the P/M's motoring torque on the carrier beside the engine's. Engine drive
takes this configuration (:data:`~controller.modes.ENGINE_DRIVE_ASSISTED`, C2 on) while the
driver asks more carrier torque than the engine gives at full throttle and the accumulator has
the energy to spare: the P/M gives the shortfall, so that a hybrid bus with a charged
accumulator is never weaker than the conventional one. On a heavy bus climbing +4 to +8 % at
full pedal both buses ran at full throttle in 3rd, and the hybrid's wheel torque was 2 % lower
(its engine carried the accessory store's recharge after the engine-off stretches, 10 kW
against the conventional bus's 7): campaign trips 0467 and 0324, cruises 2.1-2.7 % short of the
conventional bus, and the hill micro-trips 0418, 0234, 0198.

| rule | guard | edge |
|---|---|---|
| begin | :func:`full_load_assist_wanted` | engine running, C0 and C1 locked, in gear where C0 launch control keeps C0 locked (:func:`~controller.launch.engine_carries_coupled`: not lug-limited, above its stall speed; below it engine drive's crawl bridge holds C2 and hands it over here), moving, accelerator pressed and no brake, p >= ``assist_enter_pressure_bar``, shortfall >= ``assist_min_torque_nm`` |
| torque | :func:`assist_carrier_nm` | the shortfall (demand less the engine's full-load torque less the accessories' belt torque), at most the P/M's net torque; all of it from ``assist_enter_pressure_bar`` up, linearly less down to none at ``assist_min_pressure_bar``, and from ``pm_speed_margin`` - 0.05 to ``pm_speed_margin`` x the P/M's maximum speed |
| hold | :func:`full_load_assist_holds` | the begin rule without its pressure and shortfall edges, and the ring below ``pm_speed_margin`` x the P/M's maximum speed |
| end | :class:`FullLoadAssist` | the hold rule fails, or less than ``assist_min_torque_nm`` asked for ``assist_release_s`` in gear (C2 let go nearly unloaded: the torque came down with the pedal, the pressure or the speed; held with nothing to give, the P/M's friction and the boost pump would load the engine) |

The torque is handed back smoothly: it follows the demand, and near the pressure and speed
edges it falls linearly to zero before C2 is let go; the shift gate unloads the P/M for a gear
change as in the other P/M modes, and the output guards keep their limits (no motoring at p_min
or above the P/M's maximum speed, brake over propulsion).
"""

from __future__ import annotations

from typing import Final

from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.launch import engine_carries_coupled
from controller.signals import SensorFrame

# the assist's torque falls to zero over this fraction of the P/M's maximum speed below
# pm_speed_margin x its maximum (C2 is let go above it)
SPEED_BAND: Final = 0.05


def _assist_possible(f: SensorFrame, c: CompiledCalibration, d: Derived, inhibited: bool) -> bool:
    """What beginning and holding the assist share: the hydraulics usable, the engine running
    and coupled (C0 and C1 locked), in gear where C0 launch control keeps C0 locked
    (:func:`controller.launch.engine_carries_coupled`: where the locked engine is lug-limited
    launch control slips C0, and C0 newly applied while C2 is released would break
    release-before-engage: the crawl bridge holds C2 there and hands it over here; gated at
    the launch speed instead, C2 was let go between the two and the drive fell, campaign
    trip-12-0349), moving, the accelerator pressed, no brake."""
    return (
        c.assist
        and not inhibited
        and f.engine_running
        and f.c0_locked
        and f.c1_locked
        and d.ratio > 0.0
        and engine_carries_coupled(f, c, d)
        and f.vehicle_speed_mps >= c.stop_mps
        and d.accel_on
        and not d.brake_on
    )


def assist_carrier_nm(f: SensorFrame, c: CompiledCalibration, d: Derived) -> float:
    """The carrier torque (N m, >= 0) the P/M is to add: the demand beyond what the engine gives
    at full throttle (its full-load torque less the accessories' belt torque), at most the
    P/M's net torque (full displacement less its friction); scaled down linearly to zero as
    the pressure falls from assist_enter_pressure to assist_min_pressure and as the ring speed
    rises over the last SPEED_BAND below pm_speed_margin x the P/M's maximum speed."""
    if d.ratio <= 0.0 or not f.engine_running:
        return 0.0
    we = f.engine_speed_radps
    gap = d.carrier_demand_nm - (c.wot_nm_at(we) - c.accessory_nm_at(we, True))
    if gap <= 0.0:
        return 0.0
    pm_nm = d.kdp * (1.0 - c.pm_loss_x)
    if gap > pm_nm:
        gap = pm_nm
    p = f.accumulator_pressure_pa
    if p < c.p_assist_enter_pa:
        gap *= (p - c.p_assist_min_pa) / (c.p_assist_enter_pa - c.p_assist_min_pa)
    w_top = c.pm_speed_margin * c.pm_max_speed_radps
    band = SPEED_BAND * c.pm_max_speed_radps
    w = f.ring_speed_radps
    if w < 0.0:
        w = -w
    if w > w_top - band:
        gap *= (w_top - w) / band
    return gap if gap > 0.0 else 0.0


def full_load_assist_wanted(
    f: SensorFrame, c: CompiledCalibration, d: Derived, inhibited: bool
) -> bool:
    """The full-load assist begins: engine drive coupled at full load (the shortfall at least
    assist_min_torque_nm) with the accumulator at or above assist_enter_pressure."""
    return (
        _assist_possible(f, c, d, inhibited)
        and f.accumulator_pressure_pa >= c.p_assist_enter_pa
        and assist_carrier_nm(f, c, d) >= c.assist_min_nm
    )


def full_load_assist_holds(
    f: SensorFrame, c: CompiledCalibration, d: Derived, inhibited: bool
) -> bool:
    """The full-load assist may go on: as it began, at any pressure (its torque falls to zero
    at assist_min_pressure) and with the ring below pm_speed_margin x the P/M's maximum speed."""
    w = f.ring_speed_radps
    return (
        _assist_possible(f, c, d, inhibited)
        and (w if w >= 0.0 else -w) < c.pm_speed_margin * c.pm_max_speed_radps
    )


class FullLoadAssist:
    """Whether engine drive takes the assisted configuration this tick (see the module
    docstring). State: ``engaged`` and ``idle_ticks`` (ticks in gear with less than
    assist_min_torque_nm asked);
    :meth:`reset` outside engine drive."""

    __slots__ = ("engaged", "idle_ticks")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Not engaged."""
        self.engaged = False
        self.idle_ticks = 0

    def step(self, f: SensorFrame, c: CompiledCalibration, d: Derived, inhibited: bool) -> bool:
        """One tick in engine drive (the bridge not wanted); returns ``engaged``. While
        engaged a gear change (neutral) neither counts nor ends it."""
        if self.engaged:
            if d.ratio <= 0.0:
                return True
            if not full_load_assist_holds(f, c, d, inhibited):
                self.reset()
            elif assist_carrier_nm(f, c, d) >= c.assist_min_nm:
                self.idle_ticks = 0
            else:
                self.idle_ticks += 1
                if self.idle_ticks >= c.assist_release_ticks:
                    self.reset()
        elif full_load_assist_wanted(f, c, d, inhibited):
            self.engaged = True
            self.idle_ticks = 0
        return self.engaged


# The table above is wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
