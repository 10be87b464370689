"""``hhb simulate`` as a library: set up plant, controller and driver, run hybrid and baseline,
compute the metrics and write the run directory.

Run directory (written into a temporary sibling ``.<name>.tmp-*`` and renamed into place at the
end, so an interrupted or failed run leaves nothing behind)::

    summary.json            metrics for automation (keys: see SUMMARY_KEYS)
    log.csv | log.mf4       time-series log of the hybrid run (bench.logio format)
    baseline_log.csv|.mf4   the same for the conventional baseline (unless --no-baseline)
    baseline_start_stop_log.csv|.mf4   the same for the conventional bus with start-stop
    log.log|.asc|.blf       with --format can-log instead: each run's bus traffic as a CAN log
    baseline_log.log|...    (bench.can.logs; the controllers then read and write through the DBC)
    results.txt             the results table printed on stdout
    figures/*.png           the paper's figures 12-16 and the mode timeline (bench.figures)

Nothing inside the directory depends on the wall clock except the wall-time figures
(``wall_time_s``, ``realtime_factor`` in ``summary.json``, the real-time factor in
``results.txt``); the logs are bit-identical on repeat.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

from bench import logio
from bench.accounting import GasCharge
from bench.aux_energy import AUX_CORRECTION_TEXT, AUX_SUMMARY_KEYS, add_aux_fields
from bench.closed_loop import LoopResult, run_closed_loop
from bench.cycles import Cycle, resample
from bench.driver import Driver, DriverParams, PedalMap, RoadLoad
from bench.metrics import Limits, RunMetrics, compute_metrics, saving_invalid_reason
from bench.runlog import RunLog

DEFAULT_CALIBRATION = "baseline"
BASELINE_CALIBRATION = "conventional"
START_STOP_CALIBRATION = "conventional_start_stop"
DEFAULT_VEHICLE = "zk6126hg"

# The keys the issue requires of summary.json, in order (more follow them).
SUMMARY_KEYS: tuple[str, ...] = (
    "cycle",
    "calibration",
    "duration_s",
    "distance_km",
    "fuel_l_per_100km",
    "fuel_l_per_100km_corrected",
    "baseline_fuel_l_per_100km",
    "fuel_saving_pct",
    "saving_invalid_reason",
    "baseline_start_stop_fuel_l_per_100km",
    "fuel_saving_vs_start_stop_pct",
    "saving_vs_start_stop_invalid_reason",
    "braking_energy_wheel_mj",
    "regen_energy_to_accumulator_mj",
    "regen_recovery_pct",
    "trace_rms_kmh",
    "trace_max_kmh",
    "trace_outside_tolerance_pct",
    "energy_closure_residual_pct",
    "mode_time_s",
    "clutch_engagements",
    "engine_starts",
    "invariant_violations",
    "wall_time_s",
    "realtime_factor",
)

FUEL_CORRECTION_TEXT = (
    "fuel_corrected = fuel - dX_acc * bsfc_min / eta_pump, dX_acc = accumulator exergy end - "
    "start (the work the stored gas and oil can deliver to the reservoir down to p_min at "
    "ambient temperature, real-gas), bsfc_min = the engine's best BSFC, eta_pump = 0.85: the "
    "fuel the engine at its best point would burn to restore the start state through the P/M"
)


class SimulationError(RuntimeError):
    """A run that cannot be set up (bad vehicle, calibration or step); the message says why."""


@dataclass
class Setup:
    """Everything loaded and validated before any output is created."""

    cycle: Cycle
    vehicle_name: str
    params: Any
    calibration_name: str
    calibration: Any
    baseline_name: str | None
    baseline_calibration: Any | None
    dt_s: float
    start_stop_name: str | None = None
    start_stop_calibration: Any | None = None
    consistency: list[str] = field(default_factory=list)


@dataclass
class RunOutcome:
    label: str
    calibration_name: str
    loop: LoopResult
    metrics: RunMetrics
    wall_time_s: float
    # {trigger: {SOURCE: {DEST: count}}} of the declared transitions that fired (hhb coverage)
    transitions_fired: dict[str, dict[str, dict[str, int]]] = field(default_factory=dict)


@dataclass
class SimulationResult:
    setup: Setup
    hybrid: RunOutcome
    baseline: RunOutcome | None
    summary: dict[str, Any]
    start_stop: RunOutcome | None = None


# --------------------------------------------------------------------------------------------
# Setup


def _label(name_or_path: str) -> str:
    p = Path(name_or_path)
    return p.stem if p.suffix else name_or_path


def prepare(
    cycle: Cycle,
    calibration: str = DEFAULT_CALIBRATION,
    vehicle: str = DEFAULT_VEHICLE,
    dt_s: float = 0.01,
    baseline: bool = True,
    baseline_calibration: str = BASELINE_CALIBRATION,
    start_stop_calibration: str | None = START_STOP_CALIBRATION,
) -> Setup:
    """Load vehicle and calibrations and check the step; raise on any problem.

    With ``baseline``, the conventional bus runs too, and (unless ``start_stop_calibration`` is
    None) the conventional bus with start-stop."""
    from controller.calibration import load_calibration
    from plant.params import load_vehicle

    params = load_vehicle(vehicle)
    cal = load_calibration(calibration)
    base = load_calibration(baseline_calibration) if baseline else None
    ss_name = start_stop_calibration if baseline else None
    ss = load_calibration(ss_name) if ss_name is not None else None
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise SimulationError(f"--dt-ms: step {dt_s * 1000:g} ms must be positive")
    period = float(cal.timing.period_s)
    ratio = period / dt_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise SimulationError(
            f"--dt-ms {dt_s * 1000:g}: the controller period {period * 1000:g} ms "
            f"(calibration timing.period_s) must be a whole multiple of the bench step; "
            f"allowed: {period * 1000:g} ms or an integer fraction of it"
        )
    return Setup(
        cycle=cycle,
        vehicle_name=_label(vehicle),
        params=params,
        calibration_name=_label(calibration),
        calibration=cal,
        baseline_name=_label(baseline_calibration) if baseline else None,
        baseline_calibration=base,
        dt_s=dt_s,
        consistency=consistency_problems(cal, params),
        start_stop_name=_label(ss_name) if ss_name is not None else None,
        start_stop_calibration=ss,
    )


def road_load(params: Any) -> RoadLoad:
    """The driver's (and the demand figure's) road-load model, from the vehicle parameters."""
    v = params.vehicle
    m = float(v.test_mass_kg)
    return RoadLoad(
        mass_kg=m,
        equivalent_mass_kg=m + float(v.wheel_inertia_kgm2) / float(v.tyre_radius_m) ** 2,
        crr=float(v.rolling_resistance_coefficient),
        cd_a_m2=float(v.drag_coefficient) * float(v.frontal_area_m2),
        air_density_kgpm3=float(v.air_density_kgpm3),
        g_mps2=float(v.gravity_mps2),
    )


def pedal_map(cal: Any) -> PedalMap:
    """What the pedals ask for, per the calibration: the driver learns the bus's pedal map."""
    r = float(cal.vehicle.wheel_radius_m)
    m = float(cal.vehicle.test_mass_kg)
    pm = cal.pedal_map
    return PedalMap(
        speed_mps=[s / 3.6 for s in pm.speed_axis_kmh],
        pedal_axis=list(pm.pedal_axis),
        drive_force_n=[[tq / r for tq in row] for row in pm.wheel_torque_nm],
        brake_pedal_axis=list(cal.braking.pedal_axis),
        brake_force_n=[m * d for d in cal.braking.decel_mps2],
    )


def limits(params: Any) -> Limits:
    return Limits(
        beta=float(params.planetary.beta),
        accumulator_precharge_pa=float(params.accumulator.precharge_pa),
        accumulator_min_pa=float(params.accumulator.p_min_pa),
        accumulator_max_pa=float(params.accumulator.p_max_pa),
        accumulator_relief_pa=float(params.accumulator.relief_pa),
        engine_max_speed_radps=float(params.engine.max_speed_rpm) * math.pi / 30.0,
        pm_max_speed_radps=float(params.pump_motor.max_speed_rpm) * math.pi / 30.0,
        n_gears=len(params.driveline.gear_ratios),
        friction_brake_max_nm=float(params.driveline.friction_brake_max_torque_nm),
        fuel_density_g_per_l=float(params.engine.fuel_density_g_per_l),
        bsfc_min_g_per_kwh=float(params.engine.min_bsfc_gpkwh),
        fuel_lhv_j_per_g=float(params.engine.fuel_lhv_j_per_g),
        gas=GasCharge.from_params(params),
    )


def consistency_problems(cal: Any, params: Any) -> list[str]:
    """Where the calibration's vehicle knowledge disagrees with the plant's parameters."""
    out: list[str] = []
    cv = cal.vehicle

    def close(name: str, a: float, b: float, rel: float = 1e-6) -> None:
        if not math.isclose(float(a), float(b), rel_tol=rel, abs_tol=1e-12):
            out.append(f"calibration vehicle.{name} = {a!r}, plant parameters say {b!r}")

    close("test_mass_kg", cv.test_mass_kg, params.vehicle.test_mass_kg)
    close("wheel_radius_m", cv.wheel_radius_m, params.vehicle.tyre_radius_m)
    close("wheel_inertia_kgm2", cv.wheel_inertia_kgm2, params.vehicle.wheel_inertia_kgm2)
    close("final_drive_ratio", cv.final_drive_ratio, params.driveline.final_drive_ratio)
    if list(map(float, cv.gear_ratios)) != list(map(float, params.driveline.gear_ratios)):
        out.append(
            f"calibration vehicle.gear_ratios = {list(cv.gear_ratios)}, plant parameters say "
            f"{list(params.driveline.gear_ratios)}"
        )
    close("planetary_ratio", cv.planetary_ratio, params.planetary.beta)
    close(
        "pm_displacement_cc",
        cv.pm_displacement_cc,
        float(params.pump_motor.displacement_m3_per_rev) * 1e6,
    )
    close("pm_max_speed_rpm", cv.pm_max_speed_rpm, params.pump_motor.max_speed_rpm)
    close("engine_idle_speed_rpm", cv.engine_idle_speed_rpm, params.engine.idle_speed_rpm)
    close("engine_max_speed_rpm", cv.engine_max_speed_rpm, params.engine.max_speed_rpm)
    close(
        "friction_brake_max_torque_nm",
        cv.friction_brake_max_torque_nm,
        params.driveline.friction_brake_max_torque_nm,
    )
    acc = cal.accumulator
    close("precharge_bar", acc.precharge_bar * 1e5, params.accumulator.precharge_pa)
    close("min_pressure_bar", acc.min_pressure_bar * 1e5, params.accumulator.p_min_pa)
    close("max_pressure_bar", acc.max_pressure_bar * 1e5, params.accumulator.p_max_pa)
    close("relief_pressure_bar", acc.relief_pressure_bar * 1e5, params.accumulator.relief_pa)
    return out


# --------------------------------------------------------------------------------------------
# Running


def run_one(
    setup: Setup,
    cal: Any,
    label: str,
    calibration_name: str,
    progress: Callable[[str, int, int], None] | None = None,
    driver_params: DriverParams | None = None,
    wrap_controller: Callable[[Any], Any] | None = None,
    plant_reset: Mapping[str, Any] | None = None,
    reference_plant: bool = False,
) -> RunOutcome:
    """One closed-loop run of ``setup.cycle`` with calibration ``cal``; wall time includes
    building plant, controller and driver, the loop, logging and the log's assembly.

    ``wrap_controller(controller)`` returns what the loop talks to instead of the supervisory
    controller itself (a fault injector, say: :mod:`bench.replay.closed_loop_faults`).
    ``plant_reset`` are keyword arguments of ``Plant.reset`` (initial accumulator pressure,
    ambient temperature; default: mid-charge at 300 K). The plant is the compiled
    :class:`plant.fast.FastPlant`; ``reference_plant`` runs the pure-Python
    :class:`plant.Plant` instead (bit-identical logs, ``tests/test_fast_plant.py``)."""
    import plant as plant_pkg
    from controller import SupervisoryController
    from controller.coverage import TransitionCounter
    from plant import fast as plant_fast

    t0 = time.perf_counter()
    trace = resample(setup.cycle, setup.dt_s)
    plant_cls = plant_pkg.Plant if reference_plant else plant_fast.FastPlant
    plant = plant_cls(setup.params)
    m0 = plant.reset(**(plant_reset or {}))
    controller = SupervisoryController(cal)
    # called only when a transition fires: nothing on the per-tick path
    fired = TransitionCounter()
    controller.add_transition_listener(fired)
    if wrap_controller is not None:
        controller = wrap_controller(controller)
    controller.reset()
    driver = Driver(trace, road_load(setup.params), pedal_map(cal), driver_params or DriverParams())
    every = round(float(cal.timing.period_s) / setup.dt_s)
    meta = {
        "cycle": setup.cycle.name,
        "cycle_source": setup.cycle.source,
        "calibration": calibration_name,
        "vehicle": setup.vehicle_name,
        "run": label,
        "dt_s": repr(setup.dt_s),
        "controller_period_s": repr(float(cal.timing.period_s)),
    }
    mode_enum = _mode_enum()
    cb = None
    if progress is not None:

        def cb(k: int, n: int) -> None:
            progress(label, k, n)

    loop = run_closed_loop(
        trace,
        plant,
        m0,
        controller,
        driver,
        truth_fields=tuple(plant_pkg.TRUTH_FIELDS),
        measurement_fields=tuple(f.name for f in dataclasses.fields(type(m0))),
        mode_enum=mode_enum,
        diag_fields=_diag_fields(),
        units=dict(plant_pkg.TRUTH_UNITS),
        controller_every=every,
        meta=meta,
        progress=cb,
    )
    wall = time.perf_counter() - t0
    metrics = compute_metrics(
        loop.log, limits(setup.params), wall_time_s=wall, fault_flags=_fault_flags()
    )
    return RunOutcome(label, calibration_name, loop, metrics, wall, fired.as_dict())


def _fault_flags() -> dict[str, int]:
    try:
        from controller.modes import Fault
    except ImportError:  # pragma: no cover - depends on the controller package layout
        return {}
    return {str(f.name): int(f) for f in Fault if int(f)}


def _diag_fields() -> tuple[str, ...]:
    from controller.signals import Diagnostics

    return tuple(f.name for f in dataclasses.fields(Diagnostics))


def _mode_enum() -> type[IntEnum] | None:
    try:
        from controller.modes import Mode
    except ImportError:  # the loop then takes the enum from the first diagnostics record
        return None
    return Mode if isinstance(Mode, type) and issubclass(Mode, IntEnum) else None


def simulate(
    setup: Setup,
    progress: Callable[[str, int, int], None] | None = None,
    driver_params: DriverParams | None = None,
    soc_regression_runs: int = 0,
    wrap_controller: Callable[[Any], Any] | None = None,
) -> SimulationResult:
    """Hybrid run, then (unless disabled) the conventional baseline and the conventional bus
    with start-stop; summary assembled. ``soc_regression_runs`` N > 0 adds the SAE J2711
    regression over N initial accumulator states (``soc_regression`` in the summary).
    ``wrap_controller`` is applied to every run's controller (see :func:`run_one`)."""
    hybrid = run_one(
        setup,
        setup.calibration,
        "hybrid",
        setup.calibration_name,
        progress,
        driver_params,
        wrap_controller,
    )
    base = None
    if setup.baseline_calibration is not None and setup.baseline_name is not None:
        base = run_one(
            setup,
            setup.baseline_calibration,
            "baseline",
            setup.baseline_name,
            progress,
            driver_params,
            wrap_controller,
        )
    ss = None
    if setup.start_stop_calibration is not None and setup.start_stop_name is not None:
        ss = run_one(
            setup,
            setup.start_stop_calibration,
            "baseline_start_stop",
            setup.start_stop_name,
            progress,
            driver_params,
            wrap_controller,
        )
    summary = build_summary(setup, hybrid, base, ss)
    # What the plant would let any controller recover from this run's braking (a few tenths of
    # a second; kept out of build_summary, which every tuning evaluation calls).
    from bench.regen_ceiling import regen_ceilings

    m = hybrid.metrics
    ceiling = regen_ceilings(
        hybrid.loop.log, setup.params, m.braking_energy_wheel_mj, m.regen_recovery_pct
    )
    baselines = {k: summary.pop(k) for k in ("baseline", "baseline_start_stop")}
    summary["regen_ceiling"] = ceiling.as_dict()
    summary.update(_accounts(setup, hybrid, base, ss, summary, baselines))
    if soc_regression_runs:
        summary["soc_regression"] = _soc_regression(
            setup, soc_regression_runs, summary, progress, driver_params
        )
    summary.update(baselines)  # the details first, the baselines' last
    return SimulationResult(setup, hybrid, base, summary, ss)


def _accounts(
    setup: Setup,
    hybrid: RunOutcome,
    base: RunOutcome | None,
    ss: RunOutcome | None,
    summary: dict[str, Any],
    baselines: dict[str, Any],
) -> dict[str, Any]:
    """Where the saving comes from (:mod:`bench.breakdown`) and the physics cross-checks of
    every run (:mod:`bench.physics_checks`)."""
    from bench.breakdown import RunFigures, saving_breakdown
    from bench.physics_checks import physics_checks

    rho = float(setup.params.engine.fuel_density_g_per_l)
    h_fig = RunFigures.from_metrics(summary, rho)
    out: dict[str, Any] = {}
    for key, run, metrics in (
        ("saving_breakdown_pct", base, baselines["baseline"]),
        ("saving_breakdown_vs_start_stop_pct", ss, baselines["baseline_start_stop"]),
    ):
        if run is not None:
            out[key] = saving_breakdown(
                hybrid.loop.log,
                h_fig,
                run.loop.log,
                RunFigures.from_metrics(metrics, rho),
                setup.params,
            )
    out["physics_checks"] = {
        label: physics_checks(run.loop.log, setup.params).as_dict()
        for label, run in (("hybrid", hybrid), ("baseline", base), ("baseline_start_stop", ss))
        if run is not None
    }
    return out


def _soc_regression(
    setup: Setup,
    n: int,
    summary: dict[str, Any],
    progress: Callable[[str, int, int], None] | None,
    driver_params: DriverParams | None,
) -> dict[str, Any]:
    """``--soc-regression N`` (:mod:`bench.soc_regression`): the hybrid from N initial states."""
    from bench.soc_regression import soc_regression

    def run_from(p: float) -> dict[str, Any]:
        out = run_one(
            setup,
            setup.calibration,
            f"hybrid from {p / 1e5:.0f} bar",
            setup.calibration_name,
            progress,
            driver_params,
            plant_reset={"accumulator_pressure_pa": p},
        )
        m = out.metrics.as_dict()
        add_aux_fields(m, out.loop.log, setup.params)
        return m

    acc = setup.params.accumulator
    return soc_regression(
        n,
        run_from,
        float(acc.p_min_pa),
        float(acc.p_max_pa),
        summary,
        float(setup.params.engine.fuel_density_g_per_l),
        float(setup.params.engine.min_bsfc_gpkwh),
    ).as_dict()


def saving_pct(hybrid_corrected: float, baseline: dict[str, Any] | None) -> float | None:
    """Fuel saving (%) of the corrected hybrid fuel against a baseline's corrected fuel (the
    baselines' stores are corrected the same way; the conventional bus's never change)."""
    if baseline is None:
        return None
    fuel = baseline["fuel_l_per_100km_corrected"]
    return (1.0 - hybrid_corrected / fuel) * 100.0 if fuel > 0 else None


def build_summary(
    setup: Setup,
    hybrid: RunOutcome,
    base: RunOutcome | None,
    start_stop: RunOutcome | None = None,
) -> dict[str, Any]:
    """summary.json: the issue's keys first, then details (hybrid and baselines in full)."""
    h = hybrid.metrics.as_dict()
    add_aux_fields(h, hybrid.loop.log, setup.params)
    b = base.metrics.as_dict() if base is not None else None
    if b is not None and base is not None:
        b["transitions_fired"] = base.transitions_fired
        add_aux_fields(b, base.loop.log, setup.params)
    ss = start_stop.metrics.as_dict() if start_stop is not None else None
    if ss is not None and start_stop is not None:
        add_aux_fields(ss, start_stop.loop.log, setup.params)
    base_fuel = b["fuel_l_per_100km_corrected"] if b is not None else None
    ss_fuel = ss["fuel_l_per_100km_corrected"] if ss is not None else None
    # A saving is reported only where the comparison is fair (same trip driven, no fault
    # latched): otherwise it is null and the reason says why.
    invalid = saving_invalid_reason(h, b)
    saving = saving_pct(h["fuel_l_per_100km_corrected"], b) if invalid is None else None
    invalid_ss = saving_invalid_reason(h, ss) if ss is not None else None
    saving_ss = (
        saving_pct(h["fuel_l_per_100km_corrected"], ss)
        if ss is not None and invalid_ss is None
        else None
    )
    s: dict[str, Any] = {
        "cycle": setup.cycle.name,
        "calibration": setup.calibration_name,
        "duration_s": h["duration_s"],
        "distance_km": h["distance_km"],
        "fuel_l_per_100km": h["fuel_l_per_100km"],
        "fuel_l_per_100km_corrected": h["fuel_l_per_100km_corrected"],
        "baseline_fuel_l_per_100km": base_fuel,
        "fuel_saving_pct": saving,
        "saving_invalid_reason": invalid,
        "baseline_start_stop_fuel_l_per_100km": ss_fuel,
        "fuel_saving_vs_start_stop_pct": saving_ss,
        "saving_vs_start_stop_invalid_reason": invalid_ss,
        "braking_energy_wheel_mj": h["braking_energy_wheel_mj"],
        "regen_energy_to_accumulator_mj": h["regen_energy_to_accumulator_mj"],
        "regen_recovery_pct": h["regen_recovery_pct"],
        "trace_rms_kmh": h["trace_rms_kmh"],
        "trace_max_kmh": h["trace_max_kmh"],
        "trace_outside_tolerance_pct": h["trace_outside_tolerance_pct"],
        "energy_closure_residual_pct": h["energy_closure_residual_pct"],
        "mode_time_s": h["mode_time_s"],
        "clutch_engagements": h["clutch_engagements"],
        "engine_starts": h["engine_starts"],
        "invariant_violations": h["invariant_violations"],
        "wall_time_s": h["wall_time_s"],
        "realtime_factor": h["realtime_factor"],
        # details
        "vehicle": setup.vehicle_name,
        "cycle_source": setup.cycle.source,
        "dt_ms": setup.dt_s * 1000.0,
        "baseline_calibration": setup.baseline_name,
        "baseline_start_stop_calibration": setup.start_stop_name,
        "gear_changes": h["gear_changes"],
        "fuel_g": h["fuel_g"],
        "accumulator_energy_change_mj": h["accumulator_energy_change_mj"],
        "accumulator_internal_energy_change_mj": h["accumulator_internal_energy_change_mj"],
        "accumulator_correction_g": h["accumulator_correction_g"],
        "net_energy_change_pct": h["net_energy_change_pct"],
        "charge_sustaining": h["charge_sustaining"],
        "trace_outside_envelope_pct": h["trace_outside_envelope_pct"],
        "invariant_detail": h["invariant_detail"],
        "faults_first_s": h["faults_first_s"],
        "clutch_lock_events": h["clutch_lock_events"],
        "transitions_fired": hybrid.transitions_fired,
        "fuel_correction": FUEL_CORRECTION_TEXT,
        **{k: h[k] for k in AUX_SUMMARY_KEYS},
        "aux_store_correction": AUX_CORRECTION_TEXT,
        "calibration_vehicle_mismatches": list(setup.consistency),
        "cycle_warnings": list(setup.cycle.warnings),
        "baseline": b,
        "baseline_start_stop": ss,
    }
    return s


# --------------------------------------------------------------------------------------------
# Output


def results_table(summary: dict[str, Any]) -> str:
    """The short table printed on stdout and kept as results.txt: the hybrid and each baseline
    that ran, side by side, then the savings (and the saving breakdown when there is one)."""

    def f(x: Any, fmt: str) -> str:
        if x is None or (isinstance(x, float) and not math.isfinite(x)):
            return "-"
        return format(x, fmt)

    runs: list[tuple[str, dict[str, Any]]] = [(f"hybrid ({summary['calibration']})", summary)]
    for key, cal_key, label in (
        ("baseline", "baseline_calibration", "baseline"),
        ("baseline_start_stop", "baseline_start_stop_calibration", "start-stop"),
    ):
        if summary.get(key):
            runs.append((f"{label} ({summary.get(cal_key)})", summary[key]))
    if len(runs) == 1:
        runs.append(("baseline", {}))
    spec: list[tuple[str, str, str]] = [
        ("fuel [l/100 km]", "fuel_l_per_100km", ".2f"),
        ("fuel, corrected [l/100 km]", "fuel_l_per_100km_corrected", ".2f"),
        ("accumulator exergy change [MJ]", "accumulator_energy_change_mj", ".3f"),
        ("distance [km]", "distance_km", ".3f"),
        ("braking energy at wheels [MJ]", "braking_energy_wheel_mj", ".2f"),
        ("regen to accumulator [MJ]", "regen_energy_to_accumulator_mj", ".2f"),
        ("regen recovery [%]", "regen_recovery_pct", ".1f"),
        ("trace RMS [km/h]", "trace_rms_kmh", ".2f"),
        ("trace max [km/h]", "trace_max_kmh", ".2f"),
        ("outside +-3.2 km/h [%]", "trace_outside_tolerance_pct", ".2f"),
        ("energy closure residual [%]", "energy_closure_residual_pct", ".3f"),
        ("engine starts", "engine_starts", "d"),
        ("gear changes", "gear_changes", "d"),
        ("invariant violations", "invariant_violations", "d"),
        ("real-time factor", "realtime_factor", ".0f"),
    ]
    rows = [(name, *(f(r.get(key), fmt) for _, r in runs)) for name, key, fmt in spec]
    head = (
        f"cycle {summary['cycle']} ({summary['duration_s']:.0f} s, "
        f"{summary['distance_km']:.2f} km), vehicle {summary['vehicle']}, "
        f"step {summary['dt_ms']:g} ms"
    )
    w0 = max(len(r[0]) for r in rows)
    widths = [max(len(label), *(len(r[i + 1]) for r in rows)) for i, (label, _) in enumerate(runs)]
    lines = [
        head,
        "  ".join([f"{'':<{w0}}", *(f"{c:>{w}}" for (c, _), w in zip(runs, widths, strict=True))]),
    ]
    lines += [
        "  ".join([f"{r[0]:<{w0}}", *(f"{x:>{w}}" for x, w in zip(r[1:], widths, strict=True))])
        for r in rows
    ]
    for label, r in runs:
        faults = r.get("faults_first_s")
        if faults:
            first = ", ".join(
                f"{k} at {v:.2f} s" for k, v in sorted(faults.items(), key=lambda kv: kv[1])
            )
            lines.append(f"{label.split(' ')[0]} run latched faults: {first}")
    ceiling = summary.get("regen_ceiling")
    if ceiling:
        lines.append(
            f"regen recovery the plant allows for this braking: {ceiling['run_gear_pct']:.1f} % "
            f"in the run's gears, {ceiling['per_event_pct']:.1f} % with the best plan per "
            "braking event (hindsight; bench.regen_ceiling)"
        )
    if summary["fuel_saving_pct"] is not None:
        lines.append(
            f"fuel saving (corrected hybrid vs baseline): {summary['fuel_saving_pct']:.1f} %"
        )
    else:
        lines.append(
            f"fuel saving: - ({summary.get('saving_invalid_reason') or 'no baseline run'})"
        )
    if summary.get("saving_vs_start_stop_invalid_reason"):
        lines.append(
            "fuel saving vs start-stop baseline: - "
            f"({summary['saving_vs_start_stop_invalid_reason']})"
        )
    if summary.get("fuel_saving_vs_start_stop_pct") is not None:
        lines.append(
            "fuel saving (corrected hybrid vs start-stop baseline): "
            f"{summary['fuel_saving_vs_start_stop_pct']:.1f} %"
        )
    for key, against in (
        ("saving_breakdown_pct", "baseline"),
        ("saving_breakdown_vs_start_stop_pct", "start-stop baseline"),
    ):
        parts = summary.get(key)
        if parts:
            from bench.breakdown import TERMS

            lines.append(f"where the saving against the {against} comes from [points]:")
            lines += [f"  {text:<52} {parts[k]:+7.2f}" for k, text in TERMS]
            lines.append(f"  {'sum':<52} {parts['total']:+7.2f}")
    checks = summary.get("physics_checks")
    if checks:
        lines.append(
            "physics cross-checks (model on the logged operating points vs booked): "
            + "; ".join(
                f"{run} P/M loss {c['pm_loss_error_pct']:+.3f} %, fuel map "
                f"{c['fuel_map_error_pct']:+.4f} %"
                for run, c in checks.items()
            )
        )
    reg = summary.get("soc_regression")
    if reg:
        lines.append(
            f"SAE J2711 regression over {len(reg['initial_pressure_bar'])} initial states: "
            f"zero-change fuel {reg['zero_change_fuel_l_per_100km']:.2f} l/100 km "
            f"({reg['zero_change_vs_corrected_pct']:+.1f} % against the corrected "
            f"{reg['corrected_fuel_l_per_100km']:.2f}), r^2 {reg['r_squared']:.3f}"
        )
    return "\n".join(lines) + "\n"


def default_out_dir(cycle_name: str, root: Path = Path("runs")) -> Path:
    """``runs/<cycle>-<UTC timestamp>`` (the wall clock only names the directory)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    base = root / f"{cycle_name}-{stamp}"
    out = base
    k = 2
    while out.exists():
        out = root / f"{base.name}-{k}"
        k += 1
    return out


def check_out_dir(out: Path) -> None:
    """Refuse an existing non-empty directory or a file before any work is done."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SimulationError(f"--out {out}: exists and is not an empty directory; choose another")


def _log_name(stem: str, fmt: str) -> str:
    return f"{stem}.{fmt}"


def write_outputs(
    result: SimulationResult,
    out: Path,
    fmt: logio.Format = "csv",
    figures: bool = True,
    log_writer: Callable[[RunLog, Path, str], str] | None = None,
) -> list[str]:
    """Write the run directory atomically (temporary sibling, renamed at the end).

    Returns notes for the user (e.g. figures skipped). On any error or interrupt the temporary
    directory is removed and ``out`` is left as it was. ``log_writer(log, directory, stem)``
    writes each run's log in another format instead (a CAN log) and returns its file name.
    """
    notes: list[str] = []
    check_out_dir(out)
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = _make_temp_dir(parent, out.name)
    try:
        summary = dict(result.summary)

        def write(log: RunLog, stem: str) -> str:
            if log_writer is not None:
                return log_writer(log, tmp, stem)
            logio.write_log(log, tmp / _log_name(stem, fmt), fmt)
            return _log_name(stem, fmt)

        files = {"log": write(result.hybrid.loop.log, "log")}
        if result.baseline is not None:
            files["baseline_log"] = write(result.baseline.loop.log, "baseline_log")
        if result.start_stop is not None:
            files["baseline_start_stop_log"] = write(
                result.start_stop.loop.log, "baseline_start_stop_log"
            )
        figs: list[str] = []
        if figures:
            try:
                from bench.figures import write_figures

                paths = write_figures(
                    result.hybrid.loop.log,
                    tmp / "figures",
                    road_load(result.setup.params),
                    float(result.setup.params.vehicle.tyre_radius_m),
                    f"{result.setup.cycle.name}, hybrid bus (calibration "
                    f"{result.setup.calibration_name})",
                )
                paths += _waterfalls(summary, tmp / "figures")
                figs = [f"figures/{p.name}" for p in paths]
            except ImportError as exc:  # matplotlib missing: the run itself is still useful
                notes.append(f"figures skipped: {exc}")
        summary["files"] = {**files, "figures": figs}
        (tmp / "summary.json").write_text(
            json.dumps(_jsonable(summary), indent=2, sort_keys=False) + "\n", encoding="utf-8"
        )
        (tmp / "results.txt").write_text(results_table(summary), encoding="utf-8")
        if out.exists():
            out.rmdir()  # empty (checked above); rename needs the name free
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return notes


WATERFALL_FILES = {
    "saving_breakdown_pct": ("saving_waterfall.png", "the conventional baseline"),
    "saving_breakdown_vs_start_stop_pct": (
        "saving_waterfall_start_stop.png",
        "the conventional bus with start-stop",
    ),
}


def _waterfalls(summary: dict[str, Any], folder: Path) -> list[Path]:
    """The waterfall figure of each saving breakdown in the summary."""
    from bench.breakdown import write_waterfall

    out = []
    for key, (name, against) in WATERFALL_FILES.items():
        parts = summary.get(key)
        if parts:
            title = (
                f"{summary['cycle']}: where the saving against {against} comes from "
                f"({parts['total']:.1f} %, bench.breakdown)"
            )
            out.append(write_waterfall(parts, folder / name, title))
    return out


def _make_temp_dir(parent: Path, name: str) -> Path:
    """A fresh hidden sibling directory (os.mkdir honours the umask, unlike mkdtemp's 0700)."""
    for i in range(10000):
        tmp = parent / f".{name}.tmp-{os.getpid()}-{i}"
        try:
            tmp.mkdir()
        except FileExistsError:
            continue
        return tmp
    raise SimulationError(f"cannot create a temporary directory beside {parent / name}")


def _jsonable(x: Any) -> Any:
    """NaN and inf are not JSON: write them as null."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    return x
