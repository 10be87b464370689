"""The synchronisers: which actuator brings which clutch's slip to zero, and how.

While the clutch sequencer leaves a clutch open to be synchronised (``syncing``), one actuator
governs the speed on one side of it to the speed on the other:

| clutch | slip | actuator | how |
|---|---|---|---|
| C2 | P/M shaft - ring | P/M | :meth:`Synchronisers.pm_free`: C2 open, the unloaded shaft governed to the ring speed (lag-predicted, PI with friction feed-forward) |
| C1 | sun - carrier | engine | :meth:`Synchronisers.engine_pi` (:func:`engine_governor` plus integral action) to the carrier speed, when it runs and the mode wants it |
| C1 | sun - carrier | P/M | C2 locked, engine off: :func:`pm_loaded` governs the ring (and through it the sun) to the carrier speed, with the feed-forward of the ring torque that holds the sun against its drag (``T_r = -beta T_drag``, PHYSICS.md section 3) |
| C0 | carrier - gearbox input | engine | C1 locked and the engine running and wanted: :meth:`Synchronisers.engine_pi` to the gearbox input speed |
| C0 | carrier - gearbox input | P/M | C1 and C2 locked: :func:`pm_loaded` on the whole coupler, with the engine's drag fed forward and integral action (``pm_speed_integral_gain``) for the loads it does not know |

A synchroniser's command (``Outputs.x_sync`` / ``Outputs.throttle_sync``) overrides the control
law's use of the same actuator while it acts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.modes import Clutch
from controller.output_guards import clamp
from controller.signals import SensorFrame

if TYPE_CHECKING:
    from controller.control_laws import Outputs

_OFF: Final = Clutch.OFF


def pm_loaded(
    c: CompiledCalibration, w_target: float, w_now: float, kdp: float, inertia: float
) -> float:
    """C2 locked: displacement that drives the ring (and what it carries) towards w_target."""
    return clamp(inertia * c.pm_bw * (w_target - w_now) / kdp, -1.0, 1.0)


def engine_governor(
    c: CompiledCalibration, w_target: float, we: float, integral_nm: float = 0.0
) -> float:
    """Throttle that holds the engine (sun) at w_target: drag feed-forward plus P action, plus
    integral_nm (N m, the integral action of :meth:`Synchronisers.engine_pi`)."""
    wot = c.wot_nm_at(we)
    if wot <= 1.0:
        return 0.0
    if w_target < c.idle_radps:
        w_target = c.idle_radps
    tq = c.engine_inertia_kgm2 * c.engine_bw * (w_target - we) + c.drag_nm_at(we) + integral_nm
    return clamp(tq / wot, 0.0, 1.0)


class Synchronisers:
    """Picks the synchronising actuator each tick; holds the free-shaft P/M governor's state.

    State: ``pm_i`` (integral of the free-shaft governor), ``pm_i_active`` (it ran last tick),
    ``c0_i`` and ``c0_i_active`` (the same for the P/M turning the whole coupler to C0),
    ``wpm_prev`` (the P/M speed of the last tick, for its acceleration) and ``engine_i`` (N m,
    integral of the engine synchroniser, :meth:`engine_pi`; 0 whenever the engine does not
    synchronise).
    """

    __slots__ = ("c0_i", "c0_i_active", "engine_i", "pm_i", "pm_i_active", "wpm_prev")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """No synchronisation in progress."""
        self.pm_i = 0.0
        self.pm_i_active = False
        self.c0_i = 0.0
        self.c0_i_active = False
        self.wpm_prev = 0.0
        self.engine_i = 0.0

    def step(
        self,
        c: CompiledCalibration,
        f: SensorFrame,
        d: Derived,
        o: Outputs,
        syncing: list[bool],
        c2_target: Clutch,
    ) -> None:
        """Set ``o.x_sync`` / ``o.throttle_sync`` for the clutches being synchronised.

        The engine synchronises only when ``o.engine_wanted`` (the mode or the standstill
        policy wants it running; the policy fuels the engine only when it wants it).
        """
        engine_wanted = o.engine_wanted
        c0_i_active = False
        x_sync: float | None = None
        throttle_sync: float | None = None
        kdp = d.kdp
        if not syncing[2]:
            self.pm_i = 0.0
            self.pm_i_active = False
            if syncing[1]:
                we = f.engine_speed_radps
                if f.engine_running and engine_wanted:
                    throttle_sync = self.engine_pi(c, f.carrier_speed_radps, we)
                elif f.c2_locked and c2_target is not _OFF and kdp > 0.0:
                    beta = c.beta
                    # C2 locked, C1 open: the ring speed sets the sun speed against the carrier
                    x_sync = (
                        pm_loaded(
                            c,
                            f.carrier_speed_radps,
                            f.ring_speed_radps,
                            kdp,
                            c.pm_inertia_kgm2 + beta * beta * c.engine_inertia_kgm2,
                        )
                        - beta * c.drag_nm_at(we) / kdp
                    )
                    x_sync = clamp(x_sync, -1.0, 1.0)
                # else: the engine is started on its own (C1 open) by the mode's control law
            elif syncing[0] and d.ratio > 0.0:
                if f.c1_locked and f.engine_running and engine_wanted:
                    throttle_sync = self.engine_pi(c, d.w_gbin, f.engine_speed_radps)
                elif f.c1_locked and f.c2_locked and c2_target is not _OFF and kdp > 0.0:
                    # C1 and C2 locked: the P/M turns the whole coupler with the engine on it.
                    # Feed-forward: the engine's drag, or its breakaway torque when stopped (as
                    # the C1 branch has it), so that the proportional part need not overcome it
                    # first (a P law alone asked ~150 N m against 200 N m of breakaway)
                    ff = c.drag_nm_at(f.engine_speed_radps) / kdp
                    # Integral action for the loads the feed-forward does not know: the
                    # auxiliaries' belt torque on the crank (130 N m at 775 rpm with the store
                    # recharging) and the P/M's own friction. With the P law alone the coupler
                    # settled 100 rpm short of the gearbox input (1.7x the slip tolerance) and
                    # CLUTCH_C0_NO_LOCK latched after two retries (campaign trip-12-0216:
                    # hydraulic drive after friction braking with the accumulator full, 14 km/h
                    # in 2nd).
                    err = d.w_gbin - f.carrier_speed_radps
                    xi = clamp(self.c0_i + c.pm_ki * err * c.dt_s, -c.sync_x_max, c.sync_x_max)
                    self.c0_i = xi
                    c0_i_active = True
                    x_sync = clamp(
                        pm_loaded(
                            c,
                            d.w_gbin,
                            f.carrier_speed_radps,
                            kdp,
                            c.pm_inertia_kgm2 + c.engine_inertia_kgm2,
                        )
                        + (ff if err > 0.0 else -ff)
                        + xi,
                        -1.0,
                        1.0,
                    )
        else:
            x_sync = self.pm_free(c, f.ring_speed_radps, f.pm_speed_radps, kdp)
        if throttle_sync is None:
            self.engine_i = 0.0
        if not c0_i_active:
            self.c0_i = 0.0
        self.c0_i_active = c0_i_active
        o.x_sync = x_sync
        o.throttle_sync = throttle_sync
        self.wpm_prev = f.pm_speed_radps

    def engine_pi(self, c: CompiledCalibration, w_target: float, we: float) -> float:
        """Throttle that governs the running engine to w_target (at least idle) to close a
        clutch's slip: :func:`engine_governor` plus integral action.

        The drag feed-forward knows only the engine's own friction, not what else loads the
        sun (the accessories, 40-75 N m; the free ring's drag), and the P action alone leaves
        a steady error of that load / (I_e engine_bw): 75 N m / 7.2 N m s gave 10 rad/s
        against a 6.3 rad/s slip tolerance, and C1 never locked (campaign trip-12-0427). The
        integral (engine_speed_integral_gain, N m per rad of error) removes it; it uses the
        integral of the ticks before (a first tick is the P law's), and holds while the
        throttle is saturated the way the error would push it (anti-windup).
        """
        if w_target < c.idle_radps:
            w_target = c.idle_radps
        integral = self.engine_i
        throttle = engine_governor(c, w_target, we, integral)
        err = w_target - we
        if not ((throttle >= 1.0 and err > 0.0) or (throttle <= 0.0 and err < 0.0)):
            self.engine_i = integral + c.engine_ki * err * c.dt_s
        return throttle

    def pm_free(self, c: CompiledCalibration, w_target: float, wpm: float, kdp: float) -> float:
        """C2 open: displacement that drives the unloaded P/M shaft towards w_target."""
        if kdp <= 0.0:
            return 0.0
        # The unloaded shaft is light and the displacement actuator lags (pm_displacement_lag_s):
        # govern the speed predicted one lag ahead from the measured acceleration, so that the
        # displacement already on its way does not overshoot the target.
        accel = (wpm - self.wpm_prev) / c.dt_s if self.pm_i_active else 0.0
        w_pred = wpm + accel * c.pm_lag_s
        err = w_target - w_pred
        # integral action (anti-windup by clamping) plus a feed-forward for the P/M's own
        # Coulomb friction, which at small displacement is as large as the accelerating torque
        xi = clamp(self.pm_i + c.pm_ki * err * c.dt_s, -c.sync_x_max, c.sync_x_max)
        self.pm_i = xi
        self.pm_i_active = True
        ff = c.pm_loss_x if w_target > 1.0 else (-c.pm_loss_x if w_target < -1.0 else 0.0)
        x = c.pm_inertia_kgm2 * c.pm_bw * err / kdp + xi + ff
        return clamp(x, -c.sync_x_max, c.sync_x_max)


# The tables above are wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
