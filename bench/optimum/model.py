"""The plant as the DP sees it: quasi-static, backward-facing, vectorised over the state grid.

Built on the plant's own component laws (nothing here is a second model of a component):

- engine: :func:`plant.engine.build_engine` (WOT, motoring drag, fuel map with idle), tabulated
  once on a fine speed x torque grid for the vectorised branches (linear in torque along each
  speed row: exact for the parametric engine's Willans line; see :class:`EngineTables`);
- P/M: :class:`plant.pump_motor.PumpMotorConst`'s Wilson / McCandlish-Dorey coefficients, the
  same torque and flow laws as :func:`plant.pump_motor.torque_and_flow` (forward, and inverted
  in closed form for a wanted shaft torque), the isolation valve, the over-speed derating, the
  line and valve drop ``k Q |Q|`` of :mod:`plant.losses` at the port;
- accumulator: the plant's BWR nitrogen (:func:`plant.accumulator.pressure_pa_at`) with the gas
  amount the pre-charge fixes. **Gas temperature: isothermal at the wall temperature.** The
  state is the gas volume; its pressure is the real-gas isotherm ``p(V, T_wall)``. This is the
  accounting's own exergy measure (:mod:`bench.accounting`), so the DP's end constraint and the
  bench's correction measure the same thing. The thermal loss of a fast charge and a later
  discharge (the plant's tau = 40 s) is left out: this favours the DP (a lower bound stays a
  lower bound) and is one term of the DP-follower gap;
- driveline: gearbox and final-drive efficiency as the plant applies it (``eta`` in drive,
  ``1/eta`` in overrun), the spin drag of :func:`plant.losses.spin_torque_at_wheel_nm`, the
  planetary mesh loss (basic efficiency by power direction, :mod:`plant.losses`);
- auxiliaries (:mod:`plant.auxiliaries`): the bus loads (and the boost pump while the P/M is
  pressurised) at every step; carried by the crank when the engine turns at or above idle
  (with the engine-serving loads), a share ``w / w_idle`` of both below idle, and from the
  24 V / air store otherwise. Energy drawn from the store is priced as the bench's
  ``aux_store_correction_g`` prices an end deficit: ``E / eta_discharge / eta_charge x
  bsfc_min``. The DP does not recharge the store during the run (the accounting's price is the
  cheapest recharge there is);
- restart: ``losses.restart_fuel_g`` for every off -> on change of the engine state.

Per step ``k`` (length ``dt``) the vehicle follows the cycle exactly: mean speed
``v = (v_k + v_k+1) / 2``, acceleration ``(v_k+1 - v_k) / dt``, the grade at ``t_k`` (as the
closed loop applies it). Wheel torque = (equivalent mass x acceleration + rolling + grade +
aero) x tyre radius + spin drag. Gear changes take no time and cost nothing (stated; the real
driveline interrupts torque for ``shift_time_s``). Inertia of the coupler members turning at
carrier speed is booked where the configuration locks them to the carrier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.accumulator import Accumulator, density_molpl, pressure_pa_at
from plant.coupler import Geometry
from plant.engine import Engine, build_engine
from plant.losses import LossConst
from plant.params import RPM_TO_RADPS, VehicleParams
from plant.pump_motor import X_ISOLATION, PumpMotorConst

J_PER_KWH = 3.6e6
# Fixed-point passes of the line drop in the inverse P/M law (torque error < 1e-4 after 4).
LINE_DROP_PASSES = 4
BIG = 1e12  # the cost of an infeasible control (finite so that interpolation stays defined)


class EngineTables:
    """The plant's engine functions, tabulated for vectorised lookups.

    Speed rows every ``max_speed / (n_w - 1)``; along each row ``n_t`` torques from the drag
    curve to the WOT curve. A lookup interpolates linearly between the two neighbouring rows and
    along the torque axis; ``tests/bench_tests/test_optimum.py`` holds it to the scalar
    functions.
    """

    def __init__(self, engine: Engine, max_radps: float, n_w: int = 401, n_t: int = 161) -> None:
        self.engine = engine
        self.w = np.linspace(0.0, max_radps, n_w)
        self.dw = float(self.w[1] - self.w[0])
        self.wot = np.array([engine.wot_torque_nm(float(x)) for x in self.w])
        self.drag = np.array([engine.drag_torque_nm(float(x)) for x in self.w])
        t_lo = float(self.drag.min())
        t_hi = float(max(self.wot.max(), 1.0))
        self.t = np.linspace(t_lo, t_hi, n_t)
        self.dt = float(self.t[1] - self.t[0])
        self.fuel = np.array(
            [[engine.fuel_rate_gps(float(w), float(t)) for t in self.t] for w in self.w]
        )

    def fuel_gps(self, w: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        """Fuel rate (g/s) at crank speeds ``w`` (one per row, shape (r, 1)) and brake torques
        ``torque_nm`` (r, n); zero at or below the drag curve (fuel cut)."""
        x = np.clip(w / self.dw, 0.0, len(self.w) - 1.000001)
        i = x.astype(np.int64)
        f = x - i
        y = np.clip((torque_nm - self.t[0]) / self.dt, 0.0, len(self.t) - 1.000001)
        j = y.astype(np.int64)
        g = y - j
        ii = np.broadcast_to(i, j.shape)
        lo = self.fuel[ii, j] * (1.0 - g) + self.fuel[ii, j + 1] * g
        hi = self.fuel[ii + 1, j] * (1.0 - g) + self.fuel[ii + 1, j + 1] * g
        out = lo * (1.0 - f) + hi * f
        drag = self.drag[i] * (1.0 - f) + self.drag[np.minimum(i + 1, len(self.w) - 1)] * f
        return np.where(torque_nm > drag, np.maximum(out, 0.0), 0.0)


@dataclass(frozen=True)
class StepDemand:
    """What the cycle asks of the driveline on every step (arrays over steps; SI)."""

    dt_s: float
    speed_mps: np.ndarray  # mean speed of the step
    wheel_speed_radps: np.ndarray
    wheel_torque_nm: np.ndarray  # road + inertia at the wheel, before driveline losses
    wheel_accel_radps2: np.ndarray
    distance_m: float


class QuasiStaticPlant:
    """Component laws of one vehicle parameter set, vectorised (see the module docstring)."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        g = Geometry.from_params(params)
        self.geometry = g
        self.beta = g.beta
        e = params.engine
        self.engine = build_engine(e, params.base_dir)
        self.w_idle = e.idle_speed_rpm * RPM_TO_RADPS
        self.w_engine_max = e.max_speed_rpm * RPM_TO_RADPS
        self.tables = EngineTables(self.engine, self.w_engine_max)
        self.breakaway_nm = e.breakaway_torque_nm
        self.lhv = e.fuel_lhv_j_per_g
        self.rho_fuel = e.fuel_density_g_per_l
        self.bsfc_min = e.min_bsfc_gpkwh
        self.pm = PumpMotorConst.from_params(params.pump_motor)
        self.lc = LossConst.from_params(params)
        dl = params.driveline
        self.eta_dl = dl.gearbox_efficiency * dl.final_drive_efficiency
        self.ratios = tuple(g.overall_ratio(k + 1) for k in range(len(dl.gear_ratios)))
        self.j_carrier = g.j_carrier_total_kgm2
        self.j_locked_extra = g.j_sun_kgm2 + g.j_ring_kgm2 + g.j_pm_kgm2
        a = params.auxiliaries
        self.p_bus_w = a.electric_pneumatic_power_w
        self.p_ed_w = a.engine_driven_power_w
        self.p_boost_w = params.losses.boost_pump_power_w
        # Fuel (g) per joule the store gives a consumer: the accounting's price of a deficit.
        self.store_g_per_j = (
            self.bsfc_min / J_PER_KWH / (a.discharge_efficiency * a.charge_efficiency)
        )
        self.restart_g = params.losses.restart_fuel_g
        ac = params.accumulator
        self.p_res = ac.reservoir_pa
        self.t_gas = ac.wall_temperature_k
        self.moles = Accumulator(ac).moles
        self.v_empty = ac.gas_volume_m3
        self.v_at_pmax = self.volume_at(ac.p_max_pa)
        self.v_at_pmin = self.volume_at(ac.p_min_pa)
        # Isotherm p(V) on a fine table for vectorised lookups (the grid nodes are exact).
        self._v_tab = np.linspace(
            0.98 * self.v_at_pmax, min(1.02 * self.v_at_pmin, self.v_empty), 2001
        )
        self._p_tab = np.array([self.pressure_at(float(v)) for v in self._v_tab])

    # ----------------------------------------------------------------- accumulator
    def volume_at(self, pressure_pa: float) -> float:
        """Gas volume (m^3) at ``pressure_pa`` on the wall-temperature isotherm."""
        rho = density_molpl(pressure_pa, self.t_gas)
        return min(self.moles / (rho * 1000.0), self.v_empty)

    def pressure_at(self, volume_m3: float) -> float:
        return pressure_pa_at(self.moles, volume_m3, self.t_gas)

    def pressure(self, volume_m3: np.ndarray) -> np.ndarray:
        return np.interp(volume_m3, self._v_tab, self._p_tab)

    # ----------------------------------------------------------------- demand
    def demand(self, speed_mps: np.ndarray, grade_rad: np.ndarray, dt_s: float) -> StepDemand:
        """Per-step wheel demand of a trace sampled every ``dt_s`` (module docstring)."""
        v = self.params.vehicle
        r = v.tyre_radius_m
        j_veh = self.geometry.j_vehicle_kgm2
        v0, v1 = speed_mps[:-1], speed_mps[1:]
        vm = 0.5 * (v0 + v1)
        acc = (v1 - v0) / dt_s
        gr = grade_rad[:-1]
        moving = vm > 1e-6
        mg = v.test_mass_kg * v.gravity_mps2
        f_road = np.where(moving, mg * v.rolling_resistance_coefficient * np.cos(gr), 0.0)
        f_road = f_road + mg * np.sin(gr)
        f_aero = 0.5 * v.air_density_kgpm3 * v.drag_coefficient * v.frontal_area_m2 * vm * vm
        ww = vm / r
        t_w = (f_road + f_aero) * r + j_veh * acc / r
        return StepDemand(
            dt_s=dt_s,
            speed_mps=vm,
            wheel_speed_radps=ww,
            wheel_torque_nm=t_w,
            wheel_accel_radps2=acc / r,
            distance_m=float(np.sum(vm) * dt_s),
        )

    def carrier_demand(
        self, ww: float, t_w: float, alpha_w: float, gear: int
    ) -> tuple[float, float, float]:
        """(carrier speed, carrier torque, carrier angular acceleration) in ``gear`` (1-based)
        for wheel speed ``ww``, wheel torque ``t_w`` and wheel acceleration ``alpha_w``: spin drag
        added at the wheel, the driveline efficiency by the direction of the power, the carrier's
        own inertia (planets included) added."""
        i = self.ratios[gear - 1]
        lc = self.lc
        i0 = lc.final_drive_ratio
        k_spin = lc.gearbox_spin_nms * i * i + lc.final_drive_spin_nms * i0 * i0
        t = t_w + k_spin * abs(ww)
        t_c = t / (i * self.eta_dl) if t >= 0.0 else t * self.eta_dl / i
        alpha_c = alpha_w * i
        return ww * i, t_c + self.j_carrier * alpha_c, alpha_c

    # ----------------------------------------------------------------- auxiliaries
    def aux_split(self, w: float, turning: bool, pressurised: bool) -> tuple[float, float]:
        """(crank torque magnitude of the belt drive (N m), power drawn from the store (W)) with
        the crank at ``w``; ``turning``: the engine fires or is spun at or above idle (the
        plant's :func:`plant.auxiliaries.belt_fraction`). The belt drive turns at
        ``f = min(1, w / w_idle)`` of its idle speed and the crank carries
        ``f (P_ed + P_bus)``, the store the rest of the bus loads."""
        p_bus = self.p_bus_w + (self.p_boost_w if pressurised else 0.0)
        if not turning or w <= 0.0:
            return 0.0, p_bus
        f = w / self.w_idle if w < self.w_idle else 1.0
        return (self.p_ed_w + p_bus) / max(w, self.w_idle), (1.0 - f) * p_bus

    # ----------------------------------------------------------------- P/M
    def xmax(self, w: np.ndarray | float) -> np.ndarray:
        wmax = self.pm.max_speed_radps
        return np.clip((1.1 * wmax - np.abs(w)) / (0.1 * wmax), 0.0, 1.0)

    def pm_forward(
        self, x: np.ndarray, w: np.ndarray | float, dp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Shaft torque (N m) and flow out of the accumulator (m^3/s) at displacement ``x``,
        shaft speed ``w`` and accumulator-minus-reservoir pressure ``dp``, the line drop taken
        at the port as the plant takes it."""
        c = self.pm
        aw = np.abs(w)
        sat = np.clip(w, -1.0, 1.0)
        ax = np.abs(x)
        q = x * c.d_m3_per_rad * w + c.k_slip * dp + c.k_comp * dp * aw * (1.0 + ax) * 0.5
        lk = self.lc.line_k
        if lk > 0.0:
            dp = dp - np.minimum(lk * q * np.abs(q), dp)
            q = x * c.d_m3_per_rad * w + c.k_slip * dp + c.k_comp * dp * aw * (1.0 + ax) * 0.5
        loss = c.k_visc * aw + c.k_coul * dp + c.k_hydro * x * x * w * w
        t = x * c.d_m3_per_rad * dp - loss * sat
        iso = ax < X_ISOLATION
        return np.where(iso, -c.k_visc * w, t), np.where(iso, 0.0, q)

    def pm_inverse(
        self, torque_nm: np.ndarray, w: np.ndarray | float, dp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Displacement giving shaft torque ``torque_nm`` (closed form of the quadratic loss
        law, the line drop by one fixed-point pass) and whether it is within the limits."""
        c = self.pm
        aw = np.abs(w)
        sat = np.clip(w, -1.0, 1.0)
        x = np.zeros(np.broadcast(torque_nm, w, dp).shape)
        dp_port = dp
        for _ in range(LINE_DROP_PASSES):
            a = sat * c.k_hydro * aw * aw
            b = c.d_m3_per_rad * dp_port
            cc = sat * (c.k_visc * aw + c.k_coul * dp_port) + torque_nm
            disc = b * b - 4.0 * a * cc
            with np.errstate(invalid="ignore", divide="ignore"):
                x = 2.0 * cc / (b + np.sqrt(np.maximum(disc, 0.0)))
            x = np.where((disc >= 0.0) & (b > 0.0), x, np.inf)
            lk = self.lc.line_k
            if lk <= 0.0:
                break
            xs = np.where(np.isfinite(x), x, 0.0)
            q = (
                xs * c.d_m3_per_rad * w
                + c.k_slip * dp
                + c.k_comp * dp * aw * (1.0 + np.abs(xs)) * 0.5
            )
            dp_port = dp - np.minimum(lk * q * np.abs(q), dp)
        ok = np.abs(x) <= self.xmax(w)
        return np.where(ok, x, 0.0), ok

    # ----------------------------------------------------------------- engine
    def wot_nm(self, w: float) -> float:
        return self.engine.wot_torque_nm(w)

    def drag_nm(self, w: float) -> float:
        return self.engine.drag_torque_nm(w)

    def fuel_gps(self, w: float, t: float) -> float:
        return self.engine.fuel_rate_gps(w, t)


def rpm(w: float) -> float:
    return w / RPM_TO_RADPS


__all__ = ["BIG", "EngineTables", "QuasiStaticPlant", "StepDemand", "rpm"]
