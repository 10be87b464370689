"""Deterministic dynamic programming over a drive cycle: backward Bellman recursion, then a
forward pass that re-optimises each step at the exact state against the value function.

**State** ``(V, e)``: the accumulator's gas volume ``V`` on a uniform grid of ``grid`` nodes
between the isotherm volumes of ``p_max`` and ``p_min`` (aligned so that the initial state is a
node; :class:`bench.optimum.model.QuasiStaticPlant` for the gas-temperature treatment), and the
engine state ``e`` (0 off: unfuelled, stopped or dragged; 1 on: running, fuel cut in overrun).
The value function between nodes is interpolated linearly.

**Controls per step** (every gear for the configurations that use one):

| config | clutches | engine | control variable |
|---|---|---|---|
| ``engine`` | C1 on, C2 off (C0 slips below idle) | on | gear; the P/M displacement is 0 |
| ``parallel`` | C1 on, C2 on | on | gear, P/M displacement on ``DISPLACEMENT_GRID`` (assist > 0, charge < 0) |
| ``hydraulic`` | C1 on, C2 on | off, dragged | gear; P/M torque meets the demand (braking: share ``REGEN_SHARES``, friction the rest) |
| ``hydraulic_held`` | C1 off, C2 on | off, held by its breakaway torque | gear; the same |
| ``hybrid`` | C1 off, C2 on | on | gear, engine speed on ``HYBRID_SPEEDS_RPM`` (torques 1 : beta : -(1 + beta)) |
| ``friction`` | C0 open | off, stopped | friction brakes only (demand <= 0) |
| ``standstill_off`` / ``standstill_idle`` / ``standstill_charge`` | C0 open | off / idling / idling with the P/M pumping | displacement (charge) |

Infeasible controls cost ``BIG`` (engine above WOT or its speed limit, the P/M beyond its
displacement or speed limit, the sun's reaction above the breakaway torque, the accumulator
outside ``[p_min, p_max]``, positive demand with nothing driving).

**Cost**: engine fuel (g) + the store energy the auxiliaries draw, at the accounting's price
+ ``restart_fuel_g`` per off -> on change. **End constraint** (hard, SAE J2711 charge
sustaining): the final gas volume at most the initial one, i.e. the accumulator ends at least
as full as it started, at the same temperature; everything else is infeasible.
"""  # noqa: E501 (the table)

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.accounting import GasCharge, exergy_j, fuel_per_joule_restored
from bench.optimum.model import BIG, QuasiStaticPlant, StepDemand
from plant.params import RPM_TO_RADPS, VehicleParams

DEFAULT_GRID = 201
MIN_GRID = 11
DISPLACEMENT_GRID = (-1.0, -0.7, -0.45, -0.25, 0.0, 0.25, 0.45, 0.7, 1.0)
REGEN_SHARES = (1.0, 0.5)
HYBRID_SPEEDS_RPM = (800.0, 1000.0, 1200.0, 1400.0, 1600.0, 1800.0)
STANDSTILL_CHARGE_GRID = (-1.0, -0.5, -0.25)
# Where the engine alone cannot give what a step asks in any gear, the schedule may deliver
# less (the engine at full torque) at a penalty per joule not delivered (about ten times what
# the engine's fuel for it would cost: the P/M's help is taken wherever it can be had); a cycle
# left more than SHORTFALL_LIMIT of its positive wheel work short is refused as one this bus
# cannot drive.
SHORTFALL_PENALTY_G_PER_J = 6e-4
SHORTFALL_LIMIT = 0.05

CONFIGS = (
    "standstill_off",
    "standstill_idle",
    "standstill_charge",
    "engine",
    "parallel",
    "hydraulic",
    "hydraulic_held",
    "hybrid",
    "friction",
)
CFG = {name: k for k, name in enumerate(CONFIGS)}


class OptimumError(ValueError):
    """The DP cannot be set up or has no feasible solution; the message says why."""


@dataclass(frozen=True)
class DpOptions:
    """What the DP may use. ``hydraulics=False``: no P/M (the conventional bus);
    ``engine_stop=False``: the engine never stops (no start-stop); ``hybrid=False``: no
    hybrid drive (to measure what it is worth)."""

    grid: int = DEFAULT_GRID
    hydraulics: bool = True
    engine_stop: bool = True
    hybrid: bool = True  # the speed coupling (C1 open, engine fuelled); False: never


@dataclass
class Rows:
    """Every control of one step, evaluated at the states (arrays: rows r x states n)."""

    on: np.ndarray  # (r,) engine state after the step
    config: np.ndarray  # (r,) config codes
    gear: np.ndarray  # (r,)
    cost: np.ndarray  # (r, n) g (BIG where infeasible)
    v_next: np.ndarray  # (r, n) m^3
    pm_torque: np.ndarray  # (r, n) N m on the P/M shaft
    pm_speed: np.ndarray  # (r,) rad/s
    engine_speed: np.ndarray  # (r,) rad/s
    engine_torque: np.ndarray  # (r, n) N m (brake torque; 0 when not fuelled)
    fuel: np.ndarray  # (r, n) engine fuel, g (cost minus the store's share)
    shortfall_j: np.ndarray  # (r,) wheel work the row leaves undelivered (J)


# How a row sets the P/M: not at all (C2 open or isolated), a displacement, a shaft torque.
_NO_PM, _PM_X, _PM_TORQUE = 0, 1, 2


class _RowSpec:
    """Scalar description of the rows of one step, collected before the vectorised part."""

    def __init__(self) -> None:
        self.cols: dict[str, list[float]] = {
            k: []
            for k in (
                "on",
                "config",
                "gear",
                "pm",
                "u",
                "w_pm",
                "w_e",
                "base",
                "var",
                "fuel",
                "store",
                "ok",
                "wot",
                "drag",
                "short",
            )
        }

    def add(
        self,
        on: int,
        config: str,
        gear: int,
        *,
        pm: int = _NO_PM,
        u: float = 0.0,
        w_pm: float = 0.0,
        w_e: float = 0.0,
        base: float = 0.0,
        var: bool = False,
        fuel: float = 0.0,
        store: float = 0.0,
        ok: bool = True,
        wot: float = 0.0,
        drag: float = 0.0,
        short: float = 0.0,
    ) -> None:
        """One control. ``var``: the engine torque is ``base - T_pm`` (engine and P/M on one
        shaft), its fuel looked up per state; otherwise the engine torque is ``base`` and its
        fuel ``fuel`` (g)."""
        c = self.cols
        for key, val in (
            ("on", on),
            ("config", CFG[config]),
            ("gear", gear),
            ("pm", pm),
            ("u", u),
            ("w_pm", w_pm),
            ("w_e", w_e),
            ("base", base),
            ("var", var),
            ("fuel", fuel),
            ("store", store),
            ("ok", ok),
            ("wot", wot),
            ("drag", drag),
            ("short", short),
        ):
            c[key].append(float(val))

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.array(v) for k, v in self.cols.items()}


@dataclass
class Trajectory:
    """The optimal schedule, one entry per step (arrays; SI)."""

    time_s: np.ndarray
    config: list[str]
    gear: np.ndarray
    engine_on: np.ndarray
    pm_torque_nm: np.ndarray
    pm_speed_radps: np.ndarray
    engine_speed_radps: np.ndarray
    engine_torque_nm: np.ndarray
    pressure_pa: np.ndarray  # at the start of each step, and one more at the end
    fuel_g: np.ndarray
    store_g: np.ndarray
    wheel_torque_nm: np.ndarray


@dataclass
class DpResult:
    """Figures and schedule of one DP run."""

    cycle: str
    dt_s: float
    grid: int
    distance_km: float
    fuel_g: float  # engine fuel including the restarts' extra
    aux_store_correction_g: float
    accumulator_correction_g: float
    objective_g: float
    restarts: int
    v_start_m3: float
    v_end_m3: float
    p_start_pa: float
    p_end_pa: float
    run_time_s: float
    trajectory: Trajectory
    options: DpOptions
    capped_time_s: float = 0.0
    shortfall_mj: float = 0.0
    positive_wheel_work_mj: float = 0.0
    # the recursion itself, for a closed-loop follower (bench.optimum.follower): the optimiser
    # and the value function (steps + 1, engine state, grid)
    optimiser: Optimiser | None = field(default=None, repr=False)
    value_g: np.ndarray | None = field(default=None, repr=False)

    @property
    def fuel_g_corrected(self) -> float:
        return self.fuel_g + self.aux_store_correction_g + self.accumulator_correction_g


class Optimiser:
    """One cycle, one vehicle: demand, grid and the step evaluation (module docstring)."""

    def __init__(
        self,
        params: VehicleParams,
        speed_mps: np.ndarray,
        grade_rad: np.ndarray,
        dt_s: float,
        options: DpOptions,
        initial_pressure_pa: float | None = None,
    ) -> None:
        if options.grid < MIN_GRID:
            raise OptimumError(
                f"--grid {options.grid}: too coarse; allowed >= {MIN_GRID} accumulator states"
            )
        self.plant = QuasiStaticPlant(params)
        self.options = options
        self.dt = dt_s
        self.demand: StepDemand = self.plant.demand(speed_mps, grade_rad, dt_s)
        q = self.plant
        acc = params.accumulator
        p0 = (
            0.5 * (acc.p_min_pa + acc.p_max_pa)
            if initial_pressure_pa is None
            else initial_pressure_pa
        )
        self.v0 = q.volume_at(p0)
        v_lo, v_hi = q.v_at_pmax, q.v_at_pmin
        dv = (v_hi - v_lo) / (options.grid - 1)
        i_lo = int(np.ceil((v_lo - self.v0) / dv - 1e-9))
        i_hi = int(np.floor((v_hi - self.v0) / dv + 1e-9))
        self.v_grid = self.v0 + dv * np.arange(i_lo, i_hi + 1)
        self.dv = dv
        self.p_grid = q.pressure(self.v_grid)
        self.restart_g = q.restart_g if options.engine_stop else 0.0
        self.gears = tuple(range(1, len(q.ratios) + 1))
        self._x_par = np.array(DISPLACEMENT_GRID if options.hydraulics else (0.0,))[:, None]
        self._x_charge = np.array(STANDSTILL_CHARGE_GRID)[:, None]
        self._hyb_w = np.array(HYBRID_SPEEDS_RPM) * RPM_TO_RADPS

    # ------------------------------------------------------------------ interpolation
    def positive_wheel_work_j(self) -> float:
        d = self.demand
        return float(np.sum(np.maximum(d.wheel_torque_nm * d.wheel_speed_radps, 0.0))) * self.dt

    def check_shortfall(self, short_j: np.ndarray) -> None:
        """Refuse the cycle when the schedule leaves more than ``SHORTFALL_LIMIT`` of the
        cycle's positive wheel work undelivered (``short_j``: per step, J)."""
        d = self.demand
        positive = self.positive_wheel_work_j()
        total = float(short_j.sum())
        if positive > 0.0 and total > SHORTFALL_LIMIT * positive:
            k = int(np.argmax(short_j))
            raise _unfollowable(self, k, float(d.wheel_torque_nm[k]), 100.0 * total / positive)

    def interp_rows(self, j_next: np.ndarray, on: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Next step's value (``j_next``: engine state x grid) for each row's engine state at
        the volumes ``v`` (r, n); BIG outside the grid."""
        n = self.v_grid.size
        x = (v - self.v_grid[0]) / self.dv
        out_of = (x < -1e-9) | (x > n - 1 + 1e-9)
        xc = np.clip(x, 0.0, n - 1.0)
        i = np.minimum(xc.astype(np.int64), n - 2)
        f = xc - i
        flat = j_next.ravel()
        base = (on * n)[:, None]
        val = flat[base + i] * (1.0 - f) + flat[base + i + 1] * f
        return np.where(out_of, BIG, val)

    # ------------------------------------------------------------------ one step
    def _pm(
        self, kind: np.ndarray, u: np.ndarray, w: np.ndarray, dp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """P/M shaft torque, flow out of the accumulator and feasibility of every row at the
        pressures ``dp`` (r, n): displacement rows forward, torque rows inverted."""
        q = self.plant
        want_t = kind == _PM_TORQUE
        x_inv, ok_inv = q.pm_inverse(np.where(want_t, u, 0.0), w, dp)
        x = np.where(want_t, x_inv, np.where(kind == _PM_X, u, 0.0))
        t, flow = q.pm_forward(x, w, dp)
        ok = np.where(want_t, ok_inv, np.abs(x) <= q.xmax(w))
        none = kind == _NO_PM
        return np.where(none, 0.0, np.where(want_t, u, t)), np.where(none, 0.0, flow), ok

    def evaluate(self, k: int, v: np.ndarray, p: np.ndarray) -> Rows:
        """Every control of step ``k`` at the states ``v`` (gas volumes) with pressures ``p``."""
        spec = self._spec(k)
        a = spec.arrays()
        q = self.plant
        dt = self.dt
        col = {key: a[key][:, None] for key in ("pm", "u", "w_pm", "w_e", "base", "wot", "drag")}
        kind = col["pm"].astype(np.int64)
        dp0 = (p - q.p_res)[None, :]
        _, flow, _ = self._pm(kind, col["u"], col["w_pm"], dp0)
        p_mid = 0.5 * (p[None, :] + q.pressure(v[None, :] + flow * dt))
        t_pm, flow, ok = self._pm(kind, col["u"], col["w_pm"], p_mid - q.p_res)
        var = a["var"][:, None] > 0.5
        need = col["base"] - t_pm
        t_e = np.where(var, np.maximum(need, col["drag"]), col["base"])
        ok = ok & (a["ok"][:, None] > 0.5) & (~var | (need <= col["wot"]))
        fuel_var = q.tables.fuel_gps(col["w_e"], t_e) * dt
        fuel = np.where(var, fuel_var, a["fuel"][:, None])
        cost = fuel + (a["store"] * dt * q.store_g_per_j)[:, None]
        cost = cost + (a["short"] * SHORTFALL_PENALTY_G_PER_J)[:, None]
        on = a["on"].astype(np.int64)
        return Rows(
            on=on,
            config=a["config"].astype(np.int64),
            gear=a["gear"].astype(np.int64),
            cost=np.where(ok, cost, BIG),
            v_next=np.where(ok, v[None, :] + flow * dt, v[None, :]),
            pm_torque=t_pm,
            pm_speed=a["w_pm"],
            engine_speed=a["w_e"],
            engine_torque=np.where(on[:, None] == 1, t_e, 0.0),
            fuel=fuel,
            shortfall_j=a["short"],
        )

    def _spec(self, k: int) -> _RowSpec:
        """The controls of step ``k`` (module docstring), scalar part."""
        q = self.plant
        d = self.demand
        dt = self.dt
        ww = float(d.wheel_speed_radps[k])
        t_w = float(d.wheel_torque_nm[k])
        alpha_w = float(d.wheel_accel_radps2[k])
        hyd = self.options.hydraulics
        stop = self.options.engine_stop
        rows = _RowSpec()
        w_i = q.w_idle
        if ww <= 1e-9:  # standstill: C0 open, the brakes hold the bus
            t_aux, store = q.aux_split(w_i, True, False)
            fuel = q.fuel_gps(w_i, t_aux) * dt
            rows.add(1, "standstill_idle", 0, w_e=w_i, base=t_aux, fuel=fuel, store=store)
            if stop:
                rows.add(0, "standstill_off", 0, store=q.aux_split(0.0, False, False)[1])
            if hyd:
                t_aux, store = q.aux_split(w_i, True, True)
                for x in STANDSTILL_CHARGE_GRID:
                    rows.add(
                        1,
                        "standstill_charge",
                        0,
                        pm=_PM_X,
                        u=x,
                        w_pm=w_i,
                        w_e=w_i,
                        base=t_aux,
                        var=True,
                        store=store,
                        wot=q.wot_nm(w_i),
                        drag=q.drag_nm(w_i),
                    )
            return rows
        if stop and t_w <= 0.0:  # engine stopped and decoupled: the friction brakes do it all
            rows.add(0, "friction", 0, store=q.aux_split(0.0, False, False)[1])
        beta = q.beta
        lc = q.lc
        engine_follows = False
        short_rows: list[tuple[int, float, float, float, float]] = []
        for gear in self.gears:
            w_c, t_c, alpha_c = q.carrier_demand(ww, t_w, alpha_w, gear)
            t_c_locked = t_c + q.j_locked_extra * alpha_c
            if w_c <= q.w_engine_max:
                # C1 locked, engine on (C0 slips below idle, the coupler at idle speed; braking
                # there C0 is open and the friction brakes take it all).
                w_e = max(w_c, w_i)
                t_load = max(t_c, 0.0) if w_c < w_i else t_c_locked
                wot, drag = q.wot_nm(w_e), q.drag_nm(w_e)
                t_aux, store = q.aux_split(w_e, True, False)
                need = t_load + t_aux
                t_e = max(need, drag)
                rows.add(
                    1,
                    "engine",
                    gear,
                    w_e=w_e,
                    base=t_e,
                    fuel=q.fuel_gps(w_e, t_e) * dt,
                    store=store,
                    ok=need <= wot,
                )
                engine_follows = engine_follows or need <= wot
                if need > wot and wot > t_aux:
                    # carrier power not delivered at full torque (slipping C0: at carrier speed)
                    short_rows.append((gear, w_e, wot, store, (need - wot) * w_c * dt))
                if hyd:
                    t_aux, store = q.aux_split(w_e, True, True)
                    for x in DISPLACEMENT_GRID:
                        if x == 0.0:
                            continue
                        rows.add(
                            1,
                            "parallel",
                            gear,
                            pm=_PM_X,
                            u=x,
                            w_pm=w_e,
                            w_e=w_e,
                            base=t_load + t_aux,
                            var=True,
                            store=store,
                            wot=wot,
                            drag=drag,
                        )
                if stop and hyd and w_c > 0.0:
                    # C1 and C2 on, the engine unfuelled and dragged at carrier speed.
                    turning = w_c >= w_i
                    t_aux, store = q.aux_split(w_c, turning, True)
                    req = t_c_locked - q.drag_nm(w_c) + t_aux
                    for share in (1.0,) if req > 0.0 else REGEN_SHARES:
                        rows.add(
                            0,
                            "hydraulic",
                            gear,
                            pm=_PM_TORQUE,
                            u=share * req,
                            w_pm=w_c,
                            w_e=w_c,
                            store=store,
                        )
            if stop and hyd:
                # C1 open, C2 on, the engine at rest: the sun's reaction is its breakaway torque.
                w_r = (1.0 + beta) / beta * w_c
                _, store = q.aux_split(0.0, False, True)
                if t_c > 0.0:
                    t_r = beta * t_c / (1.0 + beta - lc.mesh_driving)
                    if t_r / beta <= q.breakaway_nm:
                        rows.add(
                            0, "hydraulic_held", gear, pm=_PM_TORQUE, u=t_r, w_pm=w_r, store=store
                        )
                else:
                    t_r = max(beta * t_c / (1.0 + beta + lc.mesh_driven), -beta * q.breakaway_nm)
                    for share in REGEN_SHARES:
                        rows.add(
                            0,
                            "hydraulic_held",
                            gear,
                            pm=_PM_TORQUE,
                            u=share * t_r,
                            w_pm=w_r,
                            store=store,
                        )
            if hyd and self.options.hybrid and t_c > 0.0:
                # C1 open, C2 on, engine fuelled at a chosen speed: the speed coupling.
                t_s = t_c / (1.0 + beta)
                t_r = beta * t_s
                t_aux, store = q.aux_split(w_i, True, True)
                for w_e in self._hyb_w:
                    w_e = float(w_e)
                    if w_e > q.w_engine_max:
                        continue
                    w_r = ((1.0 + beta) * w_c - w_e) / beta
                    k_mesh = lc.mesh_driving if t_r * (w_r - w_e) > 0.0 else lc.mesh_driven
                    loss_w = k_mesh * abs(t_r * (w_r - w_c))
                    t_e = t_s + t_aux * w_i / w_e + loss_w / w_e
                    if t_e > q.wot_nm(w_e):
                        continue
                    rows.add(
                        1,
                        "hybrid",
                        gear,
                        pm=_PM_TORQUE,
                        u=t_r,
                        w_pm=w_r,
                        w_e=w_e,
                        base=t_e,
                        fuel=q.fuel_gps(w_e, t_e) * dt,
                        store=store,
                    )
        if not engine_follows:
            for gear, w_e, wot, store, short in short_rows:
                fuel = q.fuel_gps(w_e, wot) * dt
                rows.add(1, "engine", gear, w_e=w_e, base=wot, fuel=fuel, store=store, short=short)
        return rows


# ---------------------------------------------------------------------------------------------


def solve(
    opt: Optimiser,
    cycle_name: str,
    progress: Callable[[int, int], None] | None = None,
) -> DpResult:
    """Backward recursion over every step, then the forward pass from the initial state."""
    t0 = time.perf_counter()
    n_steps = opt.demand.speed_mps.size
    n = opt.v_grid.size
    restart = opt.restart_g
    j_all = np.empty((n_steps + 1, 2, n))
    end_ok = opt.v_grid <= opt.v0 + 1e-12 * max(opt.v0, 1.0)
    j_all[n_steps] = np.where(end_ok, 0.0, BIG)[None, :]
    total_work = 2 * n_steps
    for k in range(n_steps - 1, -1, -1):
        rows = opt.evaluate(k, opt.v_grid, opt.p_grid)
        tot = rows.cost + opt.interp_rows(j_all[k + 1], rows.on, rows.v_next)
        best_off = _min_rows(tot, rows.on == 0, n)
        best_on = _min_rows(tot, rows.on == 1, n)
        j_all[k, 0] = np.minimum(best_off, best_on + restart)
        j_all[k, 1] = np.minimum(best_off, best_on)
        if progress is not None:
            progress(n_steps - k, total_work)
    traj, restarts, v_end, short = _forward(opt, j_all, progress, n_steps, total_work)
    opt.check_shortfall(short)
    q = opt.plant
    gas = GasCharge.from_params(q.params)
    dx = exergy_j(gas, v_end) - exergy_j(gas, opt.v0)
    fuel = float(traj.fuel_g.sum())
    store = float(traj.store_g.sum())
    result = DpResult(
        cycle=cycle_name,
        dt_s=opt.dt,
        grid=n,
        distance_km=opt.demand.distance_m / 1000.0,
        fuel_g=fuel,
        aux_store_correction_g=store,
        accumulator_correction_g=-dx * fuel_per_joule_restored(q.bsfc_min),
        objective_g=float(j_all[0, _initial_engine(opt), _node(opt)]),
        restarts=restarts,
        v_start_m3=opt.v0,
        v_end_m3=v_end,
        p_start_pa=float(traj.pressure_pa[0]),
        p_end_pa=float(traj.pressure_pa[-1]),
        run_time_s=time.perf_counter() - t0,
        trajectory=traj,
        options=opt.options,
        capped_time_s=float(np.count_nonzero(short)) * opt.dt,
        shortfall_mj=float(short.sum()) / 1e6,
        positive_wheel_work_mj=opt.positive_wheel_work_j() / 1e6,
        optimiser=opt,
        value_g=j_all,
    )
    if result.objective_g >= BIG * 0.5:
        raise OptimumError(
            f"{cycle_name}: no schedule ends at least as charged as it started "
            f"({q.pressure_at(opt.v0) / 1e5:.0f} bar) within the limits"
        )
    return result


def _min_rows(tot: np.ndarray, mask: np.ndarray, n: int) -> np.ndarray:
    if not mask.any():
        return np.full(n, BIG)
    return tot[mask].min(axis=0)


def _node(opt: Optimiser) -> int:
    return round((opt.v0 - opt.v_grid[0]) / opt.dv)


def best_control(
    opt: Optimiser, value_g: np.ndarray, k: int, volume_m3: float, engine_on: int
) -> tuple[Rows, int]:
    """The DP's control of step ``k`` at the state (``volume_m3``, ``engine_on``): the rows of
    the step evaluated there and the index of the one minimising cost + value of the next step
    (the restart fuel added to an off -> on change)."""
    q = opt.plant
    rows = opt.evaluate(k, np.array([volume_m3]), np.array([q.pressure_at(volume_m3)]))
    tot = rows.cost[:, 0] + opt.interp_rows(value_g[k + 1], rows.on, rows.v_next)[:, 0]
    tot = tot + np.where((rows.on == 1) & (engine_on == 0), opt.restart_g, 0.0)
    return rows, int(np.argmin(tot))


def _initial_engine(opt: Optimiser) -> int:
    """The engine is off at key-on (the plant's reset); without start-stop it runs from the
    start (the conventional bus's one start is not an option to optimise)."""
    return 0 if opt.options.engine_stop else 1


def _forward(
    opt: Optimiser,
    j_all: np.ndarray,
    progress: Callable[[int, int], None] | None,
    n_steps: int,
    total_work: int,
) -> tuple[Trajectory, int, float, np.ndarray]:
    q = opt.plant
    v = opt.v0
    on = _initial_engine(opt)
    cols: dict[str, list[Any]] = {
        k: []
        for k in ("config", "gear", "on", "tpm", "wpm", "we", "te", "p", "fuel", "store", "short")
    }
    restarts = 0
    for k in range(n_steps):
        va = np.array([v])
        pa = np.array([q.pressure_at(v)])
        rows = opt.evaluate(k, va, pa)
        tot = rows.cost[:, 0] + opt.interp_rows(j_all[k + 1], rows.on, rows.v_next)[:, 0]
        tot = tot + np.where((rows.on == 1) & (on == 0), opt.restart_g, 0.0)
        r = int(np.argmin(tot))
        if tot[r] >= BIG * 0.5:
            raise OptimumError(f"forward pass: no feasible control at t = {k * opt.dt:g} s")
        started = on == 0 and rows.on[r] == 1
        restarts += int(started)
        fuel_restart = opt.restart_g if started else 0.0
        cols["config"].append(CONFIGS[int(rows.config[r])])
        cols["gear"].append(int(rows.gear[r]))
        cols["on"].append(int(rows.on[r]))
        cols["tpm"].append(float(rows.pm_torque[r, 0]))
        cols["wpm"].append(float(rows.pm_speed[r]))
        cols["we"].append(float(rows.engine_speed[r]))
        cols["te"].append(float(rows.engine_torque[r, 0]))
        cols["p"].append(float(pa[0]))
        cols["fuel"].append(float(rows.fuel[r, 0]) + fuel_restart)
        cols["store"].append(
            float(rows.cost[r, 0] - rows.fuel[r, 0])
            - float(rows.shortfall_j[r]) * SHORTFALL_PENALTY_G_PER_J
        )
        cols["short"].append(float(rows.shortfall_j[r]))
        v = float(rows.v_next[r, 0])
        on = int(rows.on[r])
        if progress is not None:
            progress(n_steps + k + 1, total_work)
    cols["p"].append(q.pressure_at(v))
    d = opt.demand
    traj = Trajectory(
        time_s=np.arange(n_steps + 1) * opt.dt,
        config=cols["config"],
        gear=np.array(cols["gear"]),
        engine_on=np.array(cols["on"], dtype=bool),
        pm_torque_nm=np.array(cols["tpm"]),
        pm_speed_radps=np.array(cols["wpm"]),
        engine_speed_radps=np.array(cols["we"]),
        engine_torque_nm=np.array(cols["te"]),
        pressure_pa=np.array(cols["p"]),
        fuel_g=np.array(cols["fuel"]),
        store_g=np.array(cols["store"]),
        wheel_torque_nm=d.wheel_torque_nm.copy(),
    )
    return traj, restarts, v, np.array(cols["short"])


def _unfollowable(
    opt: Optimiser, k: int, t_w: float, share_pct: float | None = None
) -> OptimumError:
    d = opt.demand
    v_kmh = float(d.speed_mps[k]) * 3.6
    a = float(d.wheel_accel_radps2[k]) * float(opt.plant.params.vehicle.tyre_radius_m)
    p_kw = t_w * float(d.wheel_speed_radps[k]) / 1000.0
    why = (
        "no state can follow it"
        if share_pct is None
        else f"the work not delivered on such steps is {share_pct:.1f} % of the cycle's "
        f"positive wheel work, allowed {100 * SHORTFALL_LIMIT:g} %"
    )
    return OptimumError(
        f"the cycle cannot be followed: at t = {k * opt.dt:g}-{(k + 1) * opt.dt:g} s "
        f"({v_kmh:.1f} km/h, {a:+.2f} m/s^2) it asks {p_kw:.0f} kW at the wheels, more than "
        f"the engine gives in any gear; {why}"
    )
