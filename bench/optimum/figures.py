"""Figures of ``hhb optimum``: the DP's schedule against the rule-based run (matplotlib Agg).

| file | content |
|---|---|
| ``optimum_pressure.png`` | cycle speed; accumulator pressure over time, DP and rule-based |
| ``optimum_modes.png`` | the DP's configuration and the rule-based mode over time |
| ``optimum_engine_points.png`` | engine operating points (fuelled) on the engine's BSFC map |

matplotlib is the optional extra ``plot`` (as for :mod:`bench.figures`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from bench.figures import _pyplot
from bench.optimum.dp import CONFIGS
from bench.optimum.model import QuasiStaticPlant

RPM_PER_RADPS = 30.0 / math.pi
FILES = ("optimum_pressure.png", "optimum_modes.png", "optimum_engine_points.png")


def _channel(log: Any, name: str) -> np.ndarray | None:
    ch = None if log is None else log.channels.get(name)
    return None if ch is None else np.asarray(ch.values, dtype=np.float64)


def write_figures(r: Any, folder: Path) -> list[Path]:
    """The three figures of the module docstring for an :class:`bench.optimum.run.OptimumRun`."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    dp = r.dp
    tr = dp.trajectory
    log = r.rule_log
    t_dp = tr.time_s
    title = f"{dp.cycle}: DP (grid {dp.options.grid}, {dp.dt_s:g} s)"
    if r.rule_based is not None:
        title += f" vs rule-based ({r.calibration})"
    paths = []

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    v_t = _channel(log, "driver.target_speed_mps")
    t_log = None if log is None else log.time_s
    if v_t is not None and t_log is not None:
        ax1.plot(t_log, v_t * 3.6, lw=0.8, color="k")
    ax1.set_ylabel("speed [km/h]")
    ax2.plot(t_dp, tr.pressure_pa / 1e6, lw=1.0, label="DP")
    p_rb = _channel(log, "sensor.accumulator_pressure_pa")
    if p_rb is not None and t_log is not None:
        ax2.plot(t_log, p_rb / 1e6, lw=0.8, label="rule-based")
    ax2.set_ylabel("accumulator [MPa]")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper right", fontsize=8)
    ax1.set_title(title, fontsize=9)
    paths.append(_save(fig, folder / FILES[0], plt))

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    codes = {name: k for k, name in enumerate(CONFIGS)}
    ax1.step(t_dp[:-1], [codes[c] for c in tr.config], where="post", lw=0.8)
    ax1.set_yticks(range(len(CONFIGS)), CONFIGS, fontsize=7)
    ax1.set_title(f"{title}: DP configuration (top), rule-based mode (bottom)", fontsize=9)
    mode = None if log is None else log.channels.get("diag.mode")
    if mode is not None and t_log is not None:
        vals = np.asarray(mode.values, dtype=np.int64)
        ax2.step(t_log, vals, where="post", lw=0.8, color="C1")
        names = mode.value_names or {}
        if names:
            ks = sorted(names)
            ax2.set_yticks(ks, [names[k] for k in ks], fontsize=7)
    ax2.set_xlabel("time [s]")
    paths.append(_save(fig, folder / FILES[1], plt))

    fig, ax = plt.subplots(figsize=(8, 6))
    q = QuasiStaticPlant(r.params)
    tb = q.tables
    w = tb.w[tb.w > 0.9 * q.w_idle]
    tq = np.linspace(20.0, float(tb.wot.max()), 120)
    fuel = np.array([[tb.engine.fuel_rate_gps(float(x), float(y)) for y in tq] for x in w])
    with np.errstate(divide="ignore", invalid="ignore"):
        bsfc = fuel * 3.6e6 / (tq[None, :] * w[:, None])
    wot = np.interp(w, tb.w, tb.wot)
    bsfc = np.where(tq[None, :] <= wot[:, None], bsfc, np.nan)
    cs = ax.contour(
        w * RPM_PER_RADPS, tq, bsfc.T, levels=[205, 210, 220, 240, 260, 300, 350], linewidths=0.6
    )
    ax.clabel(cs, fontsize=7, fmt="%d")
    ax.plot(w * RPM_PER_RADPS, wot, color="k", lw=1.0)
    on = tr.engine_on & (tr.engine_torque_nm > 0.0)
    ax.scatter(tr.engine_speed_radps[on] * RPM_PER_RADPS, tr.engine_torque_nm[on], s=4, label="DP")
    w_rb = _channel(log, "sensor.engine_speed_radps")
    t_rb = _channel(log, "truth.engine_torque_nm")
    f_rb = _channel(log, "truth.engine_fuel_rate_gps")
    if w_rb is not None and t_rb is not None and f_rb is not None:
        sel = (f_rb > 0.0) & (t_rb > 0.0)
        step = max(1, round(dp.dt_s / log.dt_s))
        idx = np.flatnonzero(sel)[::step]
        ax.scatter(w_rb[idx] * RPM_PER_RADPS, t_rb[idx], s=3, alpha=0.4, label="rule-based")
    ax.set_xlabel("engine speed [rpm]")
    ax.set_ylabel("engine torque [N m]")
    ax.set_title(f"{title}: fuelled engine points on the BSFC map [g/kWh]", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    paths.append(_save(fig, folder / FILES[2], plt))
    return paths


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
