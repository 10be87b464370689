"""``hhb optimum`` as a library: checks, the DP, the rule-based run beside it, the output folder.

Output folder (written into a hidden temporary sibling and renamed into place at the end, as
``hhb simulate`` does: a refused or interrupted run leaves nothing behind)::

    optimum.json     the DP's figures and optimal trajectories, the rule-based run's figures
    figures/optimum_pressure.png       accumulator pressure over time, DP and rule-based
    figures/optimum_modes.png          configuration over time, DP and rule-based mode
    figures/optimum_engine_points.png  engine operating points on the BSFC map

Refused before anything is created (:class:`bench.optimum.dp.OptimumError`, one line naming the
flag): a grid coarser than :data:`bench.optimum.dp.MIN_GRID`; a step that is neither a whole
multiple nor a whole fraction of the cycle's sample step (a cycle given by breakpoints, such as
the built-in CBD, has none); a cycle the engine and P/M cannot follow in any gear (found by the
recursion before any output exists).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.aux_energy import add_aux_fields
from bench.cycles import Cycle, resample
from bench.optimum.dp import DEFAULT_GRID, DpOptions, DpResult, Optimiser, OptimumError, solve
from bench.simulate import _jsonable, _make_temp_dir, check_out_dir, prepare, run_one

DEFAULT_DT_S = 0.5
MAX_DT_S = 5.0
RULE_BASED_DT_S = 0.01

END_CONSTRAINT_TEXT = (
    "hard: the accumulator's final gas volume at most the initial one on the wall-temperature "
    "isotherm (ends at least as charged as it started; SAE J2711 charge sustaining); the "
    "auxiliary store's deficit is priced as bench.aux_energy prices it"
)
GAS_TEMPERATURE_TEXT = (
    "isothermal at the wall temperature: the state is the gas volume and its pressure the "
    "plant's BWR isotherm (the accounting's exergy measure); the heat lost between a fast "
    "charge and a later discharge (tau = 40 s in the plant) is left out, which favours the DP"
)


def cycle_step_s(cycle: Cycle) -> float | None:
    """The cycle's sample step (s) when its samples are evenly spaced, else None."""
    d = np.diff(cycle.time_s)
    if d.size == 0:
        return None
    step = float(d[0])
    if np.all(np.abs(d - step) <= 1e-9 * max(step, 1.0)):
        return step
    return None


def check_dt(cycle: Cycle, dt_s: float) -> None:
    """Refuse a step that does not sit on the cycle's samples (module docstring)."""
    if not (math.isfinite(dt_s) and 0.0 < dt_s <= MAX_DT_S):
        raise OptimumError(f"--dt-s {dt_s:g}: allowed (0, {MAX_DT_S:g}] s")
    step = cycle_step_s(cycle)
    if step is None:
        return
    for ratio in (dt_s / step, step / dt_s):
        if ratio >= 1.0 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6:
            return
    raise OptimumError(
        f"--dt-s {dt_s:g}: the cycle {cycle.name} is sampled every {step:g} s; the DP step "
        f"must be a whole multiple or a whole fraction of it (e.g. {step:g}, {step / 2:g}, "
        f"{2 * step:g} s)"
    )


@dataclass
class OptimumRun:
    """The DP result and, unless skipped, the rule-based run of the same cycle and plant."""

    dp: DpResult
    cycle: Cycle
    vehicle: str
    calibration: str
    rule_based: dict[str, Any] | None
    rule_log: Any | None
    params: Any


def optimise(
    cycle: Cycle,
    vehicle: str = "zk6126hg",
    dt_s: float = DEFAULT_DT_S,
    grid: int = DEFAULT_GRID,
    options: DpOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
    params: Any | None = None,
) -> tuple[DpResult, Any]:
    """The DP alone (checks first); returns the result and the vehicle parameters."""
    from plant.params import load_vehicle

    check_dt(cycle, dt_s)
    opts = options or DpOptions(grid=grid)
    p = params if params is not None else load_vehicle(vehicle)
    trace = resample(cycle, dt_s)
    opt = Optimiser(p, trace.speed_mps, trace.grade_rad, dt_s, opts)
    return solve(opt, cycle.name, progress), p


def rule_based_run(cycle: Cycle, calibration: str, vehicle: str) -> tuple[dict[str, Any], Any]:
    """The supervisory controller's closed-loop run (10 ms) of the same cycle and plant, with
    the bench's accounting (``fuel_l_per_100km_corrected``, store correction included)."""
    setup = prepare(cycle, calibration=calibration, vehicle=vehicle, baseline=False)
    out = run_one(setup, setup.calibration, "hybrid", setup.calibration_name)
    m = out.metrics.as_dict()
    add_aux_fields(m, out.loop.log, setup.params)
    return m, out.loop.log


def run(
    cycle: Cycle,
    calibration: str = "baseline",
    vehicle: str = "zk6126hg",
    dt_s: float = DEFAULT_DT_S,
    grid: int = DEFAULT_GRID,
    rule_based: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> OptimumRun:
    """Check everything, run the DP, then (``rule_based``) the closed loop beside it."""
    if rule_based:  # load the calibration before the long part: a bad file fails at once
        from controller.calibration import load_calibration

        load_calibration(calibration)
    dp, params = optimise(cycle, vehicle, dt_s, grid, progress=progress)
    rb, log = rule_based_run(cycle, calibration, vehicle) if rule_based else (None, None)
    return OptimumRun(dp, cycle, _label(vehicle), _label(calibration), rb, log, params)


def _label(name_or_path: str) -> str:
    p = Path(name_or_path)
    return p.stem if p.suffix else name_or_path


def litres_per_100km(grams: float, density_g_per_l: float, distance_km: float) -> float:
    return grams / density_g_per_l * 100.0 / distance_km if distance_km > 0 else math.nan


def summary(r: OptimumRun) -> dict[str, Any]:
    """optimum.json (units in the names; speeds rad/s, torques N m, pressures Pa)."""
    dp = r.dp
    tr = dp.trajectory
    rho = float(r.params.engine.fuel_density_g_per_l)
    km = dp.distance_km
    config_time = Counter(tr.config)
    out: dict[str, Any] = {
        "cycle": dp.cycle,
        "vehicle": r.vehicle,
        "dt_s": dp.dt_s,
        "grid": dp.options.grid,
        "grid_nodes": dp.grid,
        "distance_km": km,
        "fuel_l_per_100km": litres_per_100km(dp.fuel_g_corrected, rho, km),
        "fuel_g": dp.fuel_g,
        "fuel_g_corrected": dp.fuel_g_corrected,
        "fuel_l_per_100km_uncorrected": litres_per_100km(dp.fuel_g, rho, km),
        "aux_store_correction_g": dp.aux_store_correction_g,
        "accumulator_correction_g": dp.accumulator_correction_g,
        "engine_starts": dp.restarts,
        "end_state": {
            "accumulator_pressure_pa": dp.p_end_pa,
            "accumulator_pressure_start_pa": dp.p_start_pa,
            "gas_volume_m3": dp.v_end_m3,
            "gas_volume_start_m3": dp.v_start_m3,
            "engine_on": bool(tr.engine_on[-1]) if tr.engine_on.size else False,
        },
        "end_constraint": END_CONSTRAINT_TEXT,
        "gas_temperature": GAS_TEMPERATURE_TEXT,
        "fuel_l_per_100km_meaning": (
            "engine fuel (restarts included) + the auxiliary store's deficit + the accumulator's "
            "exergy change, priced as bench.accounting and bench.aux_energy price a run's: the "
            "same accounting as the rule-based run's fuel_l_per_100km_corrected"
        ),
        "demand_capped_s": dp.capped_time_s,
        "demand_capped_meaning": (
            "time on which the schedule delivers less than the cycle asks: where the engine "
            "alone cannot give it in any gear the DP may run the engine at full torque at a "
            "penalty of 0.6 g per kJ not delivered (bench.optimum.dp.SHORTFALL_PENALTY_G_PER_J)"
            " instead of taking the P/M's help; demand_shortfall_mj is the work not delivered, "
            "a cycle above 5 % of its positive wheel work is refused"
        ),
        "demand_shortfall_mj": dp.shortfall_mj,
        "demand_shortfall_pct": 100.0 * dp.shortfall_mj / dp.positive_wheel_work_mj
        if dp.positive_wheel_work_mj > 0
        else 0.0,
        "config_time_s": {k: v * dp.dt_s for k, v in sorted(config_time.items())},
        "hybrid_drive_time_s": config_time.get("hybrid", 0) * dp.dt_s,
        "run_time_s": dp.run_time_s,
        "trajectories": {
            "time_s": tr.time_s[:-1].tolist(),
            "mode": list(tr.config),
            "gear": tr.gear.tolist(),
            "pm_torque_nm": tr.pm_torque_nm.tolist(),
            "pm_speed_radps": tr.pm_speed_radps.tolist(),
            "engine_speed_radps": tr.engine_speed_radps.tolist(),
            "engine_torque_nm": tr.engine_torque_nm.tolist(),
            "engine_on": tr.engine_on.tolist(),
            "accumulator_pressure_pa": tr.pressure_pa[:-1].tolist(),
            "fuel_g": tr.fuel_g.tolist(),
        },
    }
    rb = r.rule_based
    if rb is not None:
        corrected = rb["fuel_l_per_100km_corrected"]
        out["rule_based"] = {
            "calibration": r.calibration,
            "fuel_l_per_100km_corrected": corrected,
            "fuel_l_per_100km": rb["fuel_l_per_100km"],
            "fuel_g": rb["fuel_g"],
            "accumulator_correction_g": rb["accumulator_correction_g"],
            "aux_store_correction_g": rb["aux_store_correction_g"],
            "engine_starts": rb["engine_starts"],
            "mode_time_s": rb["mode_time_s"],
            "trace_rms_kmh": rb["trace_rms_kmh"],
        }
        out["gap_pct"] = 100.0 * (corrected / out["fuel_l_per_100km"] - 1.0)
    return out


def write(
    r: OptimumRun, out: Path, figures: bool = True, notes: list[str] | None = None
) -> list[str]:
    """Write the output folder atomically (module docstring); returns notes for the user."""
    notes = [] if notes is None else notes
    check_out_dir(out)
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = _make_temp_dir(parent, out.name)
    try:
        s = summary(r)
        figs: list[str] = []
        if figures:
            try:
                from bench.optimum.figures import write_figures

                figs = [f"figures/{p.name}" for p in write_figures(r, tmp / "figures")]
            except ImportError as exc:
                notes.append(f"figures skipped: {exc}")
        s["files"] = {"figures": figs}
        (tmp / "optimum.json").write_text(
            json.dumps(_jsonable(s), indent=1) + "\n", encoding="utf-8"
        )
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return notes


class Progress:
    """``done/total`` with the elapsed time and an ETA, on one rewritten line of ``stream``."""

    def __init__(self, stream: Any, label: str, every_s: float = 0.5) -> None:
        self.stream = stream
        self.label = label
        self.every_s = every_s
        self.t0 = time.perf_counter()
        self._last = -1.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if done < total and now - self._last < self.every_s:
            return
        self._last = now
        el = now - self.t0
        eta = el * (total - done) / done if done else math.nan
        self.stream.write(
            f"\r{self.label}: {100.0 * done / total:5.1f} % ({done}/{total} step evaluations), "
            f"{el:.1f} s, ETA {eta:.1f} s "
        )
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
