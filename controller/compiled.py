"""A calibration converted once into what the per-step code uses: SI floats, tick counts, tuples.

The pydantic :class:`~controller.calibration.Calibration` lives at the file boundary; the
controller's 10 ms loop reads this flat, slotted record instead (plain attribute reads, no
validation, no unit conversion per step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from controller.calibration import (
    Accumulator,
    Braking,
    Calibration,
    Clutches,
    Control,
    EngineStart,
    FaultReaction,
    Faults,
    Hydraulics,
    Shift,
    Vehicle,
)

RPM: Final = math.pi / 30.0  # rad/s per rpm
BAR: Final = 1.0e5  # Pa per bar
KMH: Final = 1.0 / 3.6  # m/s per km/h
G_MPS2: Final = 9.81


def _bisect_right(xs: tuple[float, ...], x: float) -> int:
    """``bisect.bisect_right(xs, x)``, its algorithm step for step: compiled, it compares
    unboxed floats instead of calling the C function through a Python object."""
    lo = 0
    hi = len(xs)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


def interp1(xs: tuple[float, ...], ys: tuple[float, ...], x: float) -> float:
    """Piecewise-linear interpolation, clamped at the ends (xs strictly increasing)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = _bisect_right(xs, x)
    x0 = xs[i - 1]
    y0 = ys[i - 1]
    return y0 + (ys[i] - y0) * (x - x0) / (xs[i] - x0)


def interp2(
    xs: tuple[float, ...],
    ys: tuple[float, ...],
    z: tuple[tuple[float, ...], ...],
    x: float,
    y: float,
) -> float:
    """Bilinear interpolation of z[row x][column y], clamped at the edges."""
    if x <= xs[0]:
        return interp1(ys, z[0], y)
    if x >= xs[-1]:
        return interp1(ys, z[-1], y)
    i = _bisect_right(xs, x)
    x0 = xs[i - 1]
    a = interp1(ys, z[i - 1], y)
    b = interp1(ys, z[i], y)
    return a + (b - a) * (x - x0) / (xs[i] - x0)


def _ticks(seconds: float, period_s: float) -> int:
    return max(0, round(seconds / period_s))


# --- the conversion, one function per calibration section (SI units, tick counts) ---------


def _vehicle_fields(v: Vehicle) -> dict[str, Any]:
    """Vehicle knowledge: masses and inertias (kg, kg m^2), ratios, speeds (rad/s), torques (N m),
    the engine's curves on its speed axis."""
    r = v.wheel_radius_m
    return dict(
        mass_eq_kg=v.test_mass_kg + v.wheel_inertia_kgm2 / (r * r),
        wheel_radius_m=r,
        final_drive=v.final_drive_ratio,
        gear_ratios=tuple(v.gear_ratios),
        n_gears=len(v.gear_ratios),
        eta_driveline=v.gearbox_efficiency * v.final_drive_efficiency,
        beta=v.planetary_ratio,
        k_pm_nm_per_pa=v.pm_displacement_cc * 1e-6 / (2.0 * math.pi),
        pm_max_speed_radps=v.pm_max_speed_rpm * RPM,
        pm_inertia_kgm2=v.pm_inertia_kgm2,
        pm_lag_s=v.pm_displacement_lag_s,
        engine_inertia_kgm2=v.engine_inertia_kgm2,
        # what the P/M turns with C0, C1 and C2 locked: engine, coupler and its own rotor
        hd_inertia_kgm2=v.engine_inertia_kgm2 + v.coupler_inertia_kgm2 + v.pm_inertia_kgm2,
        accessory_w=v.accessory_power_w,
        idle_radps=v.engine_idle_speed_rpm * RPM,
        engine_max_radps=v.engine_max_speed_rpm * RPM,
        firing_radps=v.engine_firing_speed_rpm * RPM,
        stall_radps=v.engine_stall_speed_rpm * RPM,
        breakaway_nm=v.engine_breakaway_torque_nm,
        engine_axis_radps=tuple(x * RPM for x in v.engine_speed_axis_rpm),
        wot_nm=tuple(v.engine_wot_torque_nm),
        drag_nm=tuple(v.engine_drag_torque_nm),
        reservoir_pa=v.reservoir_pressure_bar * BAR,
        brake_max_nm=v.friction_brake_max_torque_nm,
        c0_capacity_nm=v.c0_capacity_nm,
    )


def _strategy_fields(a: Accumulator, h: Hydraulics, dt: float) -> dict[str, Any]:
    """Accumulator and strategy pressures (Pa), the hydraulic, start-stop and hybrid switches,
    their speeds (m/s), torques (N m) and delays (ticks of ``dt`` s)."""
    return dict(
        p_min_pa=a.min_pressure_bar * BAR,
        p_max_pa=a.max_pressure_bar * BAR,
        p_motoring_off_pa=(a.min_pressure_bar + h.motoring_cutoff_margin_bar) * BAR,
        p_pumping_off_pa=(a.max_pressure_bar - h.pumping_cutoff_margin_bar) * BAR,
        p_restart_pa=h.restart_min_pressure_bar * BAR,
        p0v0_j=a.precharge_bar * BAR * a.gas_volume_l * 1e-3,
        takeover_min_stretch_s=h.takeover_min_stretch_s,
        engine_min_run_ticks=_ticks(h.engine_min_run_s, dt),
        p_crank_pa=h.crank_min_pressure_bar * BAR,
        p_launch_pa=h.launch_min_pressure_bar * BAR,
        p_launch_exit_pa=h.launch_exit_pressure_bar * BAR,
        hydraulics=h.enabled,
        start_stop=h.enabled and h.start_stop_enabled,
        # without hydraulics, start-stop stops the engine at standstill and the electric
        # starter restarts it (the conventional start-stop bus)
        starter_start_stop=h.start_stop_enabled and not h.enabled,
        engine_stop_delay_ticks=_ticks(h.engine_stop_delay_s, dt),
        hd_max_mps=h.hydraulic_drive_max_speed_kmh * KMH,
        hd_enter_max_mps=(h.hydraulic_drive_max_speed_kmh - h.hydraulic_drive_speed_hysteresis_kmh)
        * KMH,
        hd_max_torque_fraction=h.hydraulic_drive_max_torque_fraction,
        hd_handover_margin=h.hydraulic_drive_handover_margin,
        hd_enter_torque_fraction=h.hydraulic_drive_enter_torque_fraction,
        crank_ring_nm=h.crank_ring_torque_nm,
        dyn_start_throttle=h.dynamic_start_throttle,
        hybrid=h.enabled and h.hybrid_enabled,
        p_hybrid_enter_pa=h.hybrid_enter_pressure_bar * BAR,
        p_hybrid_exit_pa=h.hybrid_exit_pressure_bar * BAR,
        hybrid_min_mps=h.hybrid_min_speed_kmh * KMH,
        hybrid_max_mps=h.hybrid_max_speed_kmh * KMH,
        hybrid_max_engine_nm=h.hybrid_max_engine_torque_nm,
        hybrid_min_engine_nm=h.hybrid_min_engine_torque_nm,
        hybrid_torque_hyst_nm=h.hybrid_torque_hysteresis_nm,
        hybrid_speed_hyst_mps=h.hybrid_speed_hysteresis_kmh * KMH,
        hybrid_shift_margin_mps=h.hybrid_shift_margin_kmh * KMH,
        hybrid_dwell_ticks=_ticks(h.hybrid_min_dwell_s, dt),
        hybrid_min_gear=h.hybrid_min_gear,
        assist=h.enabled and h.full_load_assist,
        p_assist_enter_pa=h.assist_enter_pressure_bar * BAR,
        p_assist_min_pa=h.assist_min_pressure_bar * BAR,
        assist_min_nm=h.assist_min_torque_nm,
        assist_release_ticks=_ticks(h.assist_release_s, dt),
    )


def _pedal_fields(cal: Calibration, dt: float) -> dict[str, Any]:
    """Pedal thresholds (fraction), standstill hold (N m, ticks), the pedal map (m/s, fraction ->
    wheel N m) and the operating line (N m -> rad/s)."""
    p = cal.pedals
    v = cal.vehicle
    return dict(
        accel_on=p.accel_on,
        accel_off=p.accel_off,
        brake_on=p.brake_on,
        brake_off=p.brake_off,
        stop_mps=p.stop_speed_kmh * KMH,
        hold_nm=p.standstill_hold_torque_nm,
        launch_hold_nm=p.launch_hold_torque_nm,
        launch_gain_min_mps2=p.launch_gain_min_mps2,
        launch_hold_ticks=_ticks(p.launch_hold_timeout_s, dt),
        pm_speed_axis_mps=tuple(x * KMH for x in cal.pedal_map.speed_axis_kmh),
        pm_pedal_axis=tuple(cal.pedal_map.pedal_axis),
        pm_torque_nm=tuple(tuple(row) for row in cal.pedal_map.wheel_torque_nm),
        # the most the full pedal asks of the bus on the flat: the acceleration estimate's limit
        drive_accel_max_mps2=max(max(row) for row in cal.pedal_map.wheel_torque_nm)
        / (v.wheel_radius_m * (v.test_mass_kg + v.wheel_inertia_kgm2 / v.wheel_radius_m**2)),
        ol_torque_nm=tuple(cal.operating_line.engine_torque_axis_nm),
        ol_speed_radps=tuple(x * RPM for x in cal.operating_line.engine_speed_rpm),
    )


def _shift_fields(sh: Shift, dt: float) -> dict[str, Any]:
    """Shift schedule speeds (m/s, rows as in the calibration), the gap between shifts (ticks) and
    the P/M speed margin (fraction)."""
    return dict(
        up_mps=tuple((row[0] * KMH, row[1] * KMH) for row in sh.upshift_speed_kmh),
        down_mps=tuple((row[0] * KMH, row[1] * KMH) for row in sh.downshift_speed_kmh),
        regen_down_mps=tuple(x * KMH for x in sh.regen_downshift_speed_kmh),
        shift_gap_ticks=_ticks(sh.min_time_between_shifts_s, dt),
        pm_speed_margin=sh.pm_speed_margin,
    )


def _braking_fields(b: Braking, dt: float) -> dict[str, Any]:
    """Braking: the pedal's deceleration table (m/s^2), tier intensities (fraction of g), speeds
    (m/s), torques (N m), dwell (ticks) and the C1 open/relock speeds (rad/s)."""
    return dict(
        brake_pedal_axis=tuple(b.pedal_axis),
        brake_decel_mps2=tuple(b.decel_mps2),
        z1=b.z1,
        z2=b.z2,
        z_half_hyst=b.z_hysteresis / 2.0,
        regen_min_mps=b.regen_min_speed_kmh * KMH,
        regen_enter_mps=b.regen_enter_speed_kmh * KMH,
        reaction_margin=b.reaction_margin,
        min_regen_ring_nm=b.min_regen_ring_torque_nm,
        tier_dwell_ticks=_ticks(b.min_dwell_s, dt),
        high_tier_while_c1_locked=b.high_tier_while_c1_locked,
        high_tier_while_c1_locked_min_mps=b.high_tier_while_c1_locked_min_speed_kmh * KMH,
        c1_open_min_radps=b.c1_open_min_speed_rpm * RPM,
        c1_relock_radps=b.c1_relock_speed_rpm * RPM,
        regen_stop_horizon_s=b.regen_stop_horizon_s,
        overrun_hold_ticks=_ticks(b.overrun_fuel_hold_s, dt),
        overrun_min_radps=b.overrun_fuel_min_speed_rpm * RPM,
    )


def _clutch_fields(c: Clutches, dt: float) -> dict[str, Any]:
    """Clutch sequencing: slip tolerance and launch speed (rad/s), release pressure (Pa), timeouts
    and dwell (ticks), launch gain and the coupled-below-idle torque (N m)."""
    return dict(
        slip_tol_radps=c.slip_tolerance_rpm * RPM,
        lock_timeout_ticks=max(1, _ticks(c.lock_timeout_s, dt)),
        release_pa=c.release_pressure_bar * BAR,
        release_timeout_ticks=max(1, _ticks(c.release_timeout_s, dt)),
        launch_radps=c.launch_engine_speed_rpm * RPM,
        launch_gain=c.launch_torque_gain,
        mode_dwell_ticks=_ticks(c.min_mode_dwell_s, dt),
        coupled_min_nm=c.coupled_below_idle_min_torque_nm,
        coupled_fire_radps=c.coupled_fire_min_speed_rpm * RPM,
    )


def _control_fields(ct: Control) -> dict[str, Any]:
    """Control-law gains: bandwidths (rad/s), displacement limits (fraction), integral gain, hybrid
    speed gain (N m per rad/s)."""
    return dict(
        pm_bw=ct.pm_speed_bandwidth_radps,
        engine_bw=ct.engine_speed_bandwidth_radps,
        sync_x_max=ct.sync_max_displacement,
        pm_loss_x=ct.pm_loss_feedforward,
        pm_ki=ct.pm_speed_integral_gain,
        engine_ki=ct.engine_speed_integral_gain_nm_per_rad,
        hybrid_gain=ct.hybrid_speed_gain_nm_per_radps,
        accel_filter_s=ct.acceleration_filter_s,
    )


def _engine_start_fields(es: EngineStart, dt: float) -> dict[str, Any]:
    """Engine start: crank timeout and retry pause (ticks), attempts, starter speed limit
    (rad/s)."""
    return dict(
        crank_timeout_ticks=max(1, _ticks(es.crank_timeout_s, dt)),
        max_attempts=es.max_attempts,
        retry_pause_ticks=_ticks(es.retry_pause_s, dt),
        starter_limit_radps=es.starter_speed_limit_rpm * RPM,
    )


def _fault_fields(f: Faults, dt: float) -> dict[str, Any]:
    """Fault detection: debounces (ticks), limits (Pa, rad/s), per-tick rate limits (m/s, rad/s, Pa
    per tick of ``dt`` s) and the frozen-signal windows and tolerances (m/s, Pa, fraction)."""
    return dict(
        range_ticks=max(1, _ticks(f.range_debounce_s, dt)),
        missing_ticks=max(1, _ticks(f.missing_debounce_s, dt)),
        frozen_ticks=max(2, _ticks(f.frozen_time_s, dt)),
        implausible_ticks=max(1, _ticks(f.implausible_debounce_s, dt)),
        overpressure_pa=f.overpressure_bar * BAR,
        overpressure_ticks=max(1, _ticks(f.overpressure_debounce_s, dt)),
        pm_overspeed_radps=f.pm_overspeed_rpm * RPM,
        pm_overspeed_ticks=max(1, _ticks(f.pm_overspeed_debounce_s, dt)),
        max_dv_mps=f.max_vehicle_accel_mps2 * dt,
        max_dw_engine_radps=f.max_engine_accel_radps2 * dt,
        max_dp_pa=f.max_pressure_rate_bar_per_s * BAR * dt,
        frozen_min_mps=f.frozen_min_speed_kmh * KMH,
        frozen_min_x=f.frozen_min_displacement,
        frozen_tol_mps=f.frozen_speed_tolerance_kmh * KMH,
        frozen_evidence_mps=f.frozen_speed_evidence_kmh * KMH,
        frozen_tol_pa=f.frozen_pressure_tolerance_bar * BAR,
    )


def _fault_reaction_fields(fr: FaultReaction, dt: float) -> dict[str, Any]:
    """Fault reaction: clutch retries, back-off, degrade and heal times (ticks), latch
    occurrences."""
    return dict(
        clutch_retries=fr.clutch_retries,
        clutch_backoff_ticks=_ticks(fr.clutch_retry_backoff_s, dt),
        degrade_ticks=_ticks(fr.degrade_time_s, dt),
        clutch_latch_occurrences=fr.clutch_latch_occurrences,
        heal_ticks=max(1, _ticks(fr.sensor_heal_time_s, dt)),
        sensor_latch_occurrences=fr.sensor_latch_occurrences,
    )


@dataclass(frozen=True, slots=True)
class CompiledCalibration:
    """SI values and tick counts derived from a Calibration (see its fields for meaning)."""

    source: Calibration
    dt_s: float
    # vehicle knowledge
    mass_eq_kg: float
    wheel_radius_m: float
    final_drive: float
    gear_ratios: tuple[float, ...]
    n_gears: int
    eta_driveline: float
    beta: float
    k_pm_nm_per_pa: float  # ring torque per unit displacement per Pa: V_g / (2 pi)
    pm_max_speed_radps: float
    pm_inertia_kgm2: float
    pm_lag_s: float
    engine_inertia_kgm2: float
    hd_inertia_kgm2: float
    accessory_w: float
    idle_radps: float
    engine_max_radps: float
    firing_radps: float
    stall_radps: float
    breakaway_nm: float
    engine_axis_radps: tuple[float, ...]
    wot_nm: tuple[float, ...]
    drag_nm: tuple[float, ...]
    reservoir_pa: float
    brake_max_nm: float
    c0_capacity_nm: float
    # accumulator and strategy pressures
    p_min_pa: float
    p_max_pa: float
    p_motoring_off_pa: float  # p_min + margin: motoring modes end below
    p_pumping_off_pa: float  # p_max - margin: regeneration ends at or above
    p_restart_pa: float
    p_crank_pa: float
    p_launch_pa: float
    p0v0_j: float
    takeover_min_stretch_s: float
    engine_min_run_ticks: int
    p_launch_exit_pa: float
    hydraulics: bool
    start_stop: bool
    starter_start_stop: bool
    engine_stop_delay_ticks: int
    hd_max_mps: float
    hd_enter_max_mps: float
    hd_max_torque_fraction: float
    hd_handover_margin: float
    hd_enter_torque_fraction: float
    crank_ring_nm: float
    dyn_start_throttle: float
    hybrid: bool
    p_hybrid_enter_pa: float
    p_hybrid_exit_pa: float
    hybrid_min_mps: float
    hybrid_max_mps: float
    hybrid_max_engine_nm: float
    hybrid_min_engine_nm: float
    hybrid_torque_hyst_nm: float
    hybrid_speed_hyst_mps: float
    hybrid_shift_margin_mps: float
    hybrid_dwell_ticks: int
    hybrid_min_gear: int
    assist: bool
    p_assist_enter_pa: float
    p_assist_min_pa: float
    assist_min_nm: float
    assist_release_ticks: int
    # pedals
    accel_on: float
    accel_off: float
    brake_on: float
    brake_off: float
    stop_mps: float
    hold_nm: float
    launch_hold_nm: float
    launch_gain_min_mps2: float
    launch_hold_ticks: int
    # tables
    pm_speed_axis_mps: tuple[float, ...]
    pm_pedal_axis: tuple[float, ...]
    pm_torque_nm: tuple[tuple[float, ...], ...]
    drive_accel_max_mps2: float
    ol_torque_nm: tuple[float, ...]
    ol_speed_radps: tuple[float, ...]
    up_mps: tuple[tuple[float, float], ...]
    down_mps: tuple[tuple[float, float], ...]
    regen_down_mps: tuple[float, ...]
    shift_gap_ticks: int
    pm_speed_margin: float
    # braking
    brake_pedal_axis: tuple[float, ...]
    brake_decel_mps2: tuple[float, ...]
    z1: float
    z2: float
    z_half_hyst: float
    regen_min_mps: float
    regen_enter_mps: float
    reaction_margin: float
    min_regen_ring_nm: float
    tier_dwell_ticks: int
    high_tier_while_c1_locked: bool
    high_tier_while_c1_locked_min_mps: float
    c1_open_min_radps: float
    c1_relock_radps: float
    regen_stop_horizon_s: float
    overrun_hold_ticks: int
    overrun_min_radps: float
    # clutches
    slip_tol_radps: float
    lock_timeout_ticks: int
    release_pa: float
    release_timeout_ticks: int
    launch_radps: float
    launch_gain: float
    mode_dwell_ticks: int
    coupled_min_nm: float
    coupled_fire_radps: float
    # control
    pm_bw: float
    engine_bw: float
    sync_x_max: float
    pm_loss_x: float
    pm_ki: float
    engine_ki: float
    hybrid_gain: float
    accel_filter_s: float
    # engine start
    crank_timeout_ticks: int
    max_attempts: int
    retry_pause_ticks: int
    starter_limit_radps: float
    # faults
    range_ticks: int
    missing_ticks: int
    frozen_ticks: int
    implausible_ticks: int
    overpressure_pa: float
    overpressure_ticks: int
    pm_overspeed_radps: float
    pm_overspeed_ticks: int
    max_dv_mps: float  # per tick
    max_dw_engine_radps: float  # per tick
    max_dp_pa: float  # per tick
    frozen_min_mps: float
    frozen_min_x: float
    frozen_tol_mps: float
    frozen_evidence_mps: float
    frozen_tol_pa: float
    # fault reaction
    clutch_retries: int
    clutch_backoff_ticks: int
    degrade_ticks: int
    clutch_latch_occurrences: int
    heal_ticks: int
    sensor_latch_occurrences: int

    @classmethod
    def from_calibration(cls, cal: Calibration) -> CompiledCalibration:
        """Convert a validated calibration: one group of fields per calibration section."""
        dt = cal.timing.period_s
        return cls(
            source=cal,
            dt_s=dt,
            **_vehicle_fields(cal.vehicle),
            **_strategy_fields(cal.accumulator, cal.hydraulics, dt),
            **_pedal_fields(cal, dt),
            **_shift_fields(cal.shift, dt),
            **_braking_fields(cal.braking, dt),
            **_clutch_fields(cal.clutches, dt),
            **_control_fields(cal.control),
            **_engine_start_fields(cal.engine_start, dt),
            **_fault_fields(cal.faults, dt),
            **_fault_reaction_fields(cal.fault_reaction, dt),
        )

    # --- small helpers used by guards and mode functions (plain floats) ----------------------

    def overall_ratio(self, gear: int) -> float:
        """Carrier (gearbox input) speed per wheel speed, 0 in neutral."""
        if 1 <= gear <= self.n_gears:
            return self.gear_ratios[gear - 1] * self.final_drive
        return 0.0

    def upshift_mps(self, gear: int, pedal: float) -> float:
        """The schedule's speed for the upshift out of ``gear`` (1 .. n_gears - 1) at this
        accelerator pedal (clamped to 0 .. 1), m/s."""
        p = 0.0 if pedal < 0.0 else (1.0 if pedal > 1.0 else pedal)
        lo, hi = self.up_mps[gear - 1]
        return lo + (hi - lo) * p

    def downshift_mps(self, gear: int, pedal: float) -> float:
        """The schedule's speed for the downshift out of ``gear`` (2 .. n_gears) at this
        accelerator pedal (clamped to 0 .. 1), m/s."""
        p = 0.0 if pedal < 0.0 else (1.0 if pedal > 1.0 else pedal)
        lo, hi = self.down_mps[gear - 2]
        return lo + (hi - lo) * p

    def drag_nm_at(self, speed_radps: float) -> float:
        """Estimated motoring drag magnitude at that speed (breakaway when stopped)."""
        if speed_radps < 1.0:
            return self.breakaway_nm
        return interp1(self.engine_axis_radps, self.drag_nm, speed_radps)

    def accessory_nm_at(self, speed_radps: float, running: bool) -> float:
        """Estimated belt torque of the accessories on the crank (magnitude): their power over
        the speed once the engine fires or turns at idle speed or above (below idle a running
        engine's belt turns slower, the torque stays that of idle); none while it is spun
        unfuelled below idle."""
        if speed_radps >= self.idle_radps:
            return self.accessory_w / speed_radps
        return self.accessory_w / self.idle_radps if running else 0.0

    def wot_nm_at(self, speed_radps: float) -> float:
        return interp1(self.engine_axis_radps, self.wot_nm, speed_radps)

    def decel_demand_mps2(self, brake_pedal: float) -> float:
        return interp1(self.brake_pedal_axis, self.brake_decel_mps2, brake_pedal)

    def gearbox_input_radps(self, speed_mps: float, gear: int) -> float:
        """Gearbox input speed (the carrier's speed with C0 locked) for a vehicle speed, 0 in
        neutral."""
        return speed_mps / self.wheel_radius_m * self.overall_ratio(gear)

    def engine_runs_coupled(self, gearbox_input_radps: float, carrier_demand_nm: float) -> bool:
        """Whether the engine may run coupled to the wheels (C1 and C0 locked) at this gearbox
        input speed: at idle speed or above, or below it under enough demand (lugging)."""
        return (
            gearbox_input_radps >= self.idle_radps - self.slip_tol_radps
            or carrier_demand_nm >= self.coupled_min_nm
        )

    def turned_engine_nm(self, speed_radps: float, running: bool) -> float:
        """Carrier torque the P/M spends turning the engine with C1 locked (magnitude): its
        drag and the accessories' belt torque (accessory_nm_at)."""
        return self.drag_nm_at(speed_radps) + self.accessory_nm_at(speed_radps, running)

    def lug_limited(self, gearbox_input_radps: float, carrier_demand_nm: float) -> bool:
        """Whether the engine locked to the gearbox input (C0 locked) below the launch speed
        gives less torque at full throttle than it would through a slipping C0 held at the
        launch speed (the launch law's ceiling, 0.9 x its full torque there) for this demand:
        then C0 slips, as the conventional bus launches. A crush-loaded bus on +7.5 %, handed
        from hydraulic drive to the engine at 4.4 km/h in 1st, lugged the locked engine at
        530-860 rpm for 3 s (10.1 kN m at the wheels) while the conventional bus, slipping C0
        with the engine at 1,000 rpm, had 15.5 kN m (campaign trip-12-0413)."""
        if gearbox_input_radps >= self.launch_radps:
            return False
        ask = self.launch_gain * carrier_demand_nm
        slip = self.engine_drive_nm(gearbox_input_radps)
        return self.wot_nm_at(gearbox_input_radps) < (ask if ask < slip else slip)

    def wheel_torque_demand_nm(self, speed_mps: float, accel_pedal: float) -> float:
        return interp2(
            self.pm_speed_axis_mps, self.pm_pedal_axis, self.pm_torque_nm, speed_mps, accel_pedal
        )

    def pm_max_ring_nm(self, pressure_pa: float) -> float:
        """Ring torque at full displacement for this accumulator pressure."""
        dp = pressure_pa - self.reservoir_pa
        return self.k_pm_nm_per_pa * dp if dp > 0.0 else 0.0

    def pm_drive_nm(self, pressure_pa: float, engine_speed_radps: float) -> float:
        """The carrier torque hydraulic drive can give at this pressure: the P/M at full
        displacement less its own friction (pm_loss_feedforward) and the drag of the unfuelled
        engine it turns (as the hydraulic-drive law feeds them forward)."""
        return self.pm_max_ring_nm(pressure_pa) * (1.0 - self.pm_loss_x) - self.drag_nm_at(
            engine_speed_radps
        )

    def engine_drive_nm(self, gearbox_input_radps: float) -> float:
        """The carrier torque the engine can give at this gearbox input speed: at full throttle
        with C0 locked from the launch speed up, below it through a slipping C0 with the engine
        held at the launch speed (the launch law's ceiling, 0.9 x its full torque there)."""
        if gearbox_input_radps >= self.launch_radps:
            return self.wot_nm_at(gearbox_input_radps)
        return 0.9 * self.wot_nm_at(self.launch_radps)

    def pm_launch_capable(self, pressure_pa: float) -> bool:
        """The P/M at this pressure, from rest in 1st gear, gives at least the launch hold
        torque at the wheels (launch_hold_torque_nm: what holds the design grade with a crush
        load) beyond the engine's breakaway drag and its own friction."""
        ratio = self.overall_ratio(1) * self.eta_driveline
        return self.pm_drive_nm(pressure_pa, 0.0) * ratio >= self.launch_hold_nm

    def operating_speed_radps(self, engine_torque_nm: float) -> float:
        return interp1(self.ol_torque_nm, self.ol_speed_radps, engine_torque_nm)
