"""``DpFollower``: the DP's schedule replayed through the real closed loop (plant, driver, 10 ms).

A bench tool, not a controller: it reads the DP's schedule by time (the cycle ahead is known to
it), which no rule in ``controller/`` may. Each 10 ms it takes from the schedule step that holds
the current time the configuration, the gear, the engine state and the P/M torque, and from the
driver's pedals the wheel torque (the calibration's pedal map and braking table, as the
controller reads them). It then commands:

| DP configuration | C0 | C1 | C2 | engine | P/M | friction brakes |
|---|---|---|---|---|---|---|
| ``standstill_off`` | open | on | on | fuel off | 0 | hold |
| ``standstill_idle`` | open | on | off | idle governor | 0 | hold |
| ``standstill_charge`` | open | on | on | idle governor + feed-forward | DP torque | hold |
| ``engine`` (and ``hybrid``, see below) | launch slip below idle, else on | on | off | throttle for the demand | 0 | the rest |
| ``parallel`` | as ``engine`` | on | on | throttle for the demand less the P/M | DP torque | the rest |
| ``hydraulic`` | on | on | on | fuel off (dragged) | the demand plus drag and belt | the rest |
| ``hydraulic_held`` | on | off | on | fuel off (held at rest) | beta/(1+beta) of the demand | the rest |
| ``friction`` | open | on | off | fuel off | 0 | all |

An engine the schedule wants on is started with the electric starter if it is not turning
(cranked through C1's open side it fires above firing speed) and fires on its own when it is
dragged above the firing speed. ``hybrid`` (the speed coupling, a few seconds per cycle in the
DP) is replayed as ``engine``: holding the engine's speed with the P/M's displacement needs a
speed governor this replay does not have; the README counts its share of the gap. There is no
clutch synchronisation: a clutch applied with slip locks under its kinetic capacity and the
plant books the slip loss, part of what the quasi-static model leaves out.
"""  # noqa: E501 (the table)

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.aux_energy import add_aux_fields
from bench.cycles import Cycle
from bench.optimum.dp import CONFIGS, DpResult, best_control
from bench.optimum.model import QuasiStaticPlant
from bench.simulate import pedal_map, prepare, run_one
from controller.modes import BrakingTier, Mode
from controller.signals import CommandFrame, Diagnostics, SensorFrame
from plant.accumulator import density_molpl

HOLD_BRAKE_NM = 20000.0  # friction-brake torque holding the bus at standstill (N m)
STANDSTILL_MPS = 0.05
START_AHEAD_STEPS = 2  # start the engine this many DP steps before the schedule needs it
SYNC_RADPS = 15.0  # C1 is applied once the running engine is this close to carrier speed
SYNC_GAIN = 0.02  # throttle per rad/s of speed error while the engine runs up to the carrier
P_MARGIN_PA = 0.2e6  # the follower keeps the accumulator this far inside [p_min, p_max]
LAUNCH_TORQUE_SHARE = 0.8  # of WOT at idle: what a slipping C0 may take from the engine
MIN_SHIFT_GAP_S = 3.0  # the follower holds a gear at least this long (DP shifts are free)
MIN_ON_S = 3.0  # a started engine stays fuelled this long while the bus moves (no chatter)
RING_CAP_SHARE = 0.95  # of beta x breakaway torque: the held engine's reaction, with a margin
ENGINE_ON_CONFIGS = frozenset({"engine", "parallel", "hybrid"})


class DpFollower:
    """Closed-loop replay of a :class:`bench.optimum.dp.DpResult` (module docstring)."""

    def __init__(self, dp: DpResult, calibration: Any, params: Any, feedback: bool = True) -> None:
        self.q = QuasiStaticPlant(params)
        self.dp = dp
        self.feedback = feedback
        self.moles = self.q.moles
        tr = dp.trajectory
        self.config = list(tr.config)
        self.gear = [int(g) for g in tr.gear]
        self.on = [bool(x) for x in tr.engine_on]
        self.t_pm = [float(x) for x in tr.pm_torque_nm]
        self.dt_dp = dp.dt_s
        self.period = float(calibration.timing.period_s)
        self.pedals = pedal_map(calibration)
        self.r = float(params.vehicle.tyre_radius_m)
        self.c0_cap = float(params.clutches.c0.kinetic_capacity_nm)
        self.firing = float(params.engine.firing_speed_rpm) * math.pi / 30.0
        self.stall = float(params.engine.stall_speed_rpm) * math.pi / 30.0
        self.ring_cap = RING_CAP_SHARE * self.q.beta * self.q.breakaway_nm
        acc = params.accumulator
        self.p_low = float(acc.p_min_pa) + P_MARGIN_PA
        self.p_high = float(acc.p_max_pa) - P_MARGIN_PA
        self.reset()

    def _replan(self, k: int, frame: SensorFrame) -> None:
        """At the start of DP step ``k``: the DP's best control at the measured state (the gas
        volume from the measured pressure and gas temperature, the engine running or not),
        against the DP's value function: the schedule as a feedback policy."""
        opt, value = self.dp.optimiser, self.dp.value_g
        if opt is None or value is None or not self.feedback:
            return
        volume = self.moles / (
            density_molpl(frame.accumulator_pressure_pa, frame.accumulator_gas_temperature_k)
            * 1000.0
        )
        volume = min(max(volume, float(opt.v_grid[0])), float(opt.v_grid[-1]))
        rows, r = best_control(opt, value, k, volume, int(frame.engine_running))
        self.config[k] = CONFIGS[int(rows.config[r])]
        self.gear[k] = int(rows.gear[r])
        self.on[k] = bool(rows.on[r])
        self.t_pm[k] = float(rows.pm_torque[r, 0])

    def reset(self) -> None:
        self.step_k = -1
        self.last_shift_tick = -(10**9)
        self.tick = 0
        self.last_gear = 1
        self.prev_off = "standstill_off"
        self.keep_on_until = -1  # tick until which a started engine stays fuelled

    # ------------------------------------------------------------------ helpers
    def _wheel_torque(self, frame: SensorFrame) -> float:
        pm = self.pedals
        v = frame.vehicle_speed_mps
        if frame.brake_pedal > 0.0:
            return (
                -float(np.interp(frame.brake_pedal, pm.brake_pedal_axis, pm.brake_force_n)) * self.r
            )
        i = min(int(v / pm.GRID_MPS + 0.5), len(pm._grid) - 1) if v > 0.0 else 0
        row = pm._grid[i][0]
        return float(np.interp(frame.accel_pedal, pm.pedal_axis, row)) * self.r

    def _x_for(self, torque_nm: float, w: float, p_acc: float) -> float:
        """Displacement giving ``torque_nm`` on the P/M shaft at ``w`` (the plant's loss law)."""
        dp = max(p_acc - self.q.p_res, 1e5)
        x, ok = self.q.pm_inverse(np.array([torque_nm]), w, np.array([dp]))
        lim = float(self.q.xmax(w))
        if not ok[0]:  # beyond the unit: as much as it gives
            return math.copysign(lim, torque_nm * (1.0 if w >= 0.0 else -1.0))
        return max(-lim, min(lim, float(x[0])))

    # ------------------------------------------------------------------ the step
    def step(self, frame: SensorFrame) -> tuple[CommandFrame, Diagnostics]:
        q = self.q
        k = min(int(self.tick * self.period / self.dt_dp + 1e-9), len(self.config) - 1)
        self.tick += 1
        if k != self.step_k:
            self.step_k = k
            self._replan(k, frame)
        cfg = self.config[k]
        if cfg == "hybrid":
            cfg = "engine"
        ahead = min(k + START_AHEAD_STEPS, len(self.config) - 1)
        want_on = self.on[k] or (self.on[ahead] and not self.config[ahead].startswith("stand"))
        g_dp = self.gear[k]
        if g_dp > 0 and g_dp != self.last_gear:
            # the DP changes gear for free every step; the gearbox needs shift_time_s in
            # neutral: a change waits MIN_SHIFT_GAP_S after the last one unless the gear the bus
            # is in would over-speed the engine or the P/M
            w_now = frame.carrier_speed_radps
            forced = w_now > 0.95 * self.q.w_engine_max or (frame.gear == 0 and v_is_low(frame))
            if forced or self.tick - self.last_shift_tick >= round(MIN_SHIFT_GAP_S / self.period):
                self.last_gear = g_dp
                self.last_shift_tick = self.tick
        w_e = frame.engine_speed_radps
        w_c = frame.carrier_speed_radps
        sync_throttle = None
        if not ENGINE_ON_CONFIGS.isdisjoint((cfg,)) and not cfg.startswith("stand"):
            # The engine must run, and turn with the carrier, before C1 carries it: until then
            # the last engine-off configuration goes on (the P/M drives), the engine is
            # started and its throttle brings it to carrier speed.
            ready = frame.engine_running and (
                frame.c1_locked or abs(w_e - w_c) < SYNC_RADPS or w_c < self.q.w_idle
            )
            if not ready and self.prev_off in ("hydraulic", "hydraulic_held"):
                cfg = self.prev_off
                if frame.engine_running:
                    sync_throttle = SYNC_GAIN * (w_c - w_e)
        elif not cfg.startswith("stand") and cfg not in ENGINE_ON_CONFIGS:
            self.prev_off = cfg
        p_acc = frame.accumulator_pressure_pa
        if cfg in ("hydraulic", "hydraulic_held") and p_acc <= self.p_low:
            # the real gas cools on a fast discharge: the follower stops at p_min, the engine
            # takes over (the DP's isotherm planned more oil than there is)
            cfg = "engine"
            want_on = True
        t_w = self._wheel_torque(frame)
        v = frame.vehicle_speed_mps
        p = p_acc
        g = frame.gear
        i = q.ratios[g - 1] if g > 0 else 0.0
        eta = q.eta_dl
        t_c = 0.0
        if i > 0.0:
            t_c = t_w / (i * eta) if t_w >= 0.0 else t_w * eta / i

        def wheel_brake(t_fric_c: float) -> float:
            """Friction torque at the wheels for a carrier-side shortfall (<= 0 brakes)."""
            if i <= 0.0:
                return max(0.0, -t_w)
            return max(0.0, -t_fric_c * i / eta)

        c0 = c1 = c2 = 0.0
        x = 0.0
        throttle = 0.0
        brake = 0.0
        fuel = want_on
        mode = Mode.STANDSTILL
        tier = BrakingTier.NONE
        standing = cfg.startswith("standstill")
        if standing:
            c1 = 1.0
            if cfg == "standstill_off":
                c2 = 1.0
            elif cfg == "standstill_charge":
                c2 = 1.0
                x = self._x_for(self.t_pm[k], w_e, p)
                t_aux, _ = q.aux_split(w_e, True, True)
                throttle = (t_aux - self.t_pm[k]) / max(q.wot_nm(max(w_e, q.w_idle)), 1.0)
            brake = HOLD_BRAKE_NM if frame.accel_pedal <= 0.0 else max(0.0, -t_w)
        elif cfg in ("engine", "parallel"):
            c1 = 1.0
            mode = Mode.ENGINE_DRIVE
            t_pm = 0.0
            if cfg == "parallel":
                c2 = 1.0
                t_pm = self.t_pm[k]
                x = self._x_for(t_pm, w_c, p)
            t_aux, _ = q.aux_split(max(w_e, q.w_idle), True, c2 > 0.0)
            if w_c < q.w_idle and (not frame.engine_running or w_e < self.stall):
                c0 = 0.0  # below idle an engine not yet running is cranked with C0 open
            elif frame.c0_locked or w_c >= 0.98 * q.w_idle:
                c0 = 1.0
            else:  # launch: C0 slips and passes the demand, the engine near idle
                t_slip = min(max(t_c, 0.0), LAUNCH_TORQUE_SHARE * q.wot_nm(q.w_idle) - t_aux)
                c0 = min(1.0, max(0.02, t_slip / self.c0_cap))
            t_e = t_c + t_aux - t_pm
            throttle = t_e / max(q.wot_nm(max(w_e, q.w_idle)), 1.0)
            if t_w < 0.0:
                mode, tier = Mode.FRICTION_BRAKING, BrakingTier.FRICTION_ONLY
                t_e = q.drag_nm(w_e) if frame.engine_running else 0.0
                brake = wheel_brake(t_c - t_e - t_pm + t_aux) if c0 > 0.5 else max(0.0, -t_w)
        elif cfg == "hydraulic":
            c0 = c1 = c2 = 1.0
            turning = w_c >= q.w_idle
            t_aux, _ = q.aux_split(w_c, turning, True)
            req = t_c - q.drag_nm(w_c) + t_aux
            if t_w >= 0.0:
                mode = Mode.HYDRAULIC_DRIVE
                t_pm = req
            else:
                mode, tier = Mode.BRAKING_HIGH, BrakingTier.HIGH
                t_pm = max(self.t_pm[k], req)
                brake = wheel_brake(req - t_pm)
            x = self._x_for(t_pm, w_c, p)
        elif cfg == "hydraulic_held":
            c0 = c2 = 1.0
            beta = q.beta
            lc = q.lc
            w_r = frame.ring_speed_radps
            if t_w >= 0.0:
                mode = Mode.HYDRAULIC_DRIVE
                # never more ring torque than the resting engine's breakaway torque reacts
                # (beyond it the sun breaks away and spins backwards)
                t_r = min(beta * t_c / (1.0 + beta - lc.mesh_driving), self.ring_cap)
            else:
                mode, tier = Mode.BRAKING_LOW, BrakingTier.LOW
                full = beta * t_c / (1.0 + beta + lc.mesh_driven)
                t_r = max(self.t_pm[k], full, -self.ring_cap)
                brake = wheel_brake(t_c - t_r * (1.0 + beta + lc.mesh_driven) / beta)
            x = self._x_for(t_r, w_r, p)
            if w_e < -1.0:  # the sun broke away backwards: no ring torque until it stops
                x = 0.0
        else:  # friction
            mode, tier = Mode.FRICTION_BRAKING, BrakingTier.FRICTION_ONLY
            c1 = 1.0
            brake = max(0.0, -t_w)
        if v < STANDSTILL_MPS and frame.accel_pedal <= 0.0:
            brake = max(brake, HOLD_BRAKE_NM)
        if sync_throttle is not None:
            throttle = sync_throttle
        if p >= self.p_high and x * frame.pm_speed_radps < 0.0:  # full: the brakes take it
            brake += max(0.0, -t_w) if t_w < 0.0 else 0.0
            x = 0.0
        # a started engine is kept fuelled for MIN_ON_S while the bus moves
        if fuel and frame.engine_running and self.keep_on_until < self.tick:
            self.keep_on_until = self.tick + round(MIN_ON_S / self.period)
        if not fuel and frame.engine_running and self.tick <= self.keep_on_until and not standing:
            fuel = want_on = True
        # the starter stays on until the fired engine is above its stall speed
        start = want_on and w_e < (self.stall if frame.engine_running else self.firing)
        cmd = CommandFrame(
            engine_start_request=start,
            fuel_enable=fuel,
            throttle=min(1.0, max(0.0, throttle)) if fuel else 0.0,
            c0_capacity_cmd=c0,
            c1_capacity_cmd=c1,
            c2_capacity_cmd=c2,
            pm_displacement_cmd=max(-1.0, min(1.0, x)),
            friction_brake_torque_nm=min(brake, 60000.0),
            requested_gear=self.last_gear,
        )
        return cmd, Diagnostics(int(mode), 0, 0, int(tier))


def v_is_low(frame: SensorFrame) -> bool:
    return frame.vehicle_speed_mps < 1.0


def replay(
    dp: DpResult,
    cycle: Cycle,
    calibration: str = "baseline",
    vehicle: str = "zk6126hg",
    feedback: bool = True,
) -> tuple[dict[str, Any], Any]:
    """The DP schedule ``dp`` of ``cycle`` through the closed loop (10 ms, the bench's driver);
    the run's metrics with the bench's accounting (store correction added) and its log."""
    setup = prepare(cycle, calibration=calibration, vehicle=vehicle, baseline=False)

    def follower(_controller: Any) -> DpFollower:
        return DpFollower(dp, setup.calibration, setup.params, feedback)

    out = run_one(setup, setup.calibration, "dp_follower", "dp_follower", wrap_controller=follower)
    m = out.metrics.as_dict()
    add_aux_fields(m, out.loop.log, setup.params)
    return m, out.loop.log
