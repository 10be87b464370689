"""Where a closed-loop run loses against the DP: its corrected fuel split over the DP's steps.

Both runs are booked step by step on the DP's time grid with the same accounting:

- engine fuel (restarts included): the log's cumulative ``truth.fuel_mass_g``; the DP's own;
- the auxiliary store: the fall of ``truth.aux_store_energy_j`` over the step priced as
  :mod:`bench.aux_energy` prices an end deficit (``/ charge_efficiency x bsfc_min``); the DP's
  store draw at the same price;
- the accumulator: the fall of its exergy (:func:`bench.accounting.exergy_j` of the gas volume)
  priced as :mod:`bench.accounting` prices the end state; the same for the DP's volume.

Summed over the run each gives that run's corrected fuel (the terms telescope), so the split
partitions the gap exactly. Per phase of the cycle (standstill, traction: the wheels ask for
positive torque, braking and coasting) and per segment (a stop-to-stop trip with the standstill
after it).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.accounting import GasCharge, exergy_j, fuel_per_joule_restored
from bench.aux_energy import J_PER_KWH
from bench.optimum.dp import DpResult
from bench.runlog import RunLog

PHASES = ("standstill", "traction", "braking")


@dataclass(frozen=True)
class StepBook:
    """Corrected fuel per DP step (g), split into its three parts."""

    fuel_g: np.ndarray
    store_g: np.ndarray
    accumulator_g: np.ndarray

    @property
    def total_g(self) -> np.ndarray:
        return self.fuel_g + self.store_g + self.accumulator_g


def _exergy_price_g(params: Any, volumes_m3: np.ndarray) -> np.ndarray:
    """Fuel (g) charged for the exergy change between successive volumes."""
    gas = GasCharge.from_params(params)
    x = np.array([exergy_j(gas, float(v)) for v in volumes_m3])
    return -np.diff(x) * fuel_per_joule_restored(float(params.engine.min_bsfc_gpkwh))


def book_log(log: RunLog, params: Any, dt_s: float, n_steps: int) -> StepBook:
    """A closed-loop log booked on the DP's steps of ``dt_s`` (a whole number of log ticks)."""
    every = round(dt_s / log.dt_s)
    if abs(every * log.dt_s - dt_s) > 1e-9 or every < 1:
        raise ValueError(f"DP step {dt_s} s is not a whole number of log ticks ({log.dt_s} s)")
    idx = np.minimum(np.arange(n_steps + 1) * every, len(log.tick) - 1)
    fuel = np.asarray(log["truth.fuel_mass_g"], dtype=np.float64)[idx]
    store = np.asarray(log["truth.aux_store_energy_j"], dtype=np.float64)[idx]
    vol = np.asarray(log["truth.accumulator_gas_volume_m3"], dtype=np.float64)[idx]
    a = params.auxiliaries
    store_g = -np.diff(store) / a.charge_efficiency * params.engine.min_bsfc_gpkwh / J_PER_KWH
    return StepBook(np.diff(fuel), store_g, _exergy_price_g(params, vol))


def book_dp(dp: DpResult, params: Any) -> StepBook:
    """The DP's schedule booked the same way."""
    from bench.optimum.model import QuasiStaticPlant

    q = QuasiStaticPlant(params)
    tr = dp.trajectory
    vol = np.array([q.volume_at(float(p)) for p in tr.pressure_pa])
    vol[0], vol[-1] = dp.v_start_m3, dp.v_end_m3
    return StepBook(tr.fuel_g, tr.store_g, _exergy_price_g(params, vol))


def phases(dp: DpResult) -> np.ndarray:
    """Phase index (into :data:`PHASES`) of every DP step."""
    tr = dp.trajectory
    standing = np.array([c.startswith("standstill") for c in tr.config])
    return np.where(standing, 0, np.where(tr.wheel_torque_nm > 0.0, 1, 2))


def segments(dp: DpResult) -> np.ndarray:
    """Segment number of every DP step: a new one starts where the bus moves off."""
    standing = phases(dp) == 0
    starts = np.flatnonzero(~standing[1:] & standing[:-1]) + 1
    seg = np.zeros(standing.size, dtype=np.int64)
    seg[starts] = 1
    return np.cumsum(seg)


@dataclass
class Gap:
    """One closed-loop run against the DP, split by phase and by segment (grams)."""

    by_phase: dict[str, tuple[float, float]]  # phase -> (run g, DP g)
    by_segment: list[tuple[int, float, float, float, float]]  # (n, start s, end s, run g, DP g)
    total_run_g: float
    total_dp_g: float
    dp_config_time_s: dict[str, float]

    def worst_segments(self, n: int = 3) -> list[tuple[int, float, float, float, float]]:
        return sorted(self.by_segment, key=lambda s: s[4] - s[3])[:n]


def gap(dp: DpResult, run: StepBook, dp_book: StepBook) -> Gap:
    ph = phases(dp)
    seg = segments(dp)
    rt, dt_ = run.total_g, dp_book.total_g
    by_phase = {
        name: (float(rt[ph == k].sum()), float(dt_[ph == k].sum())) for k, name in enumerate(PHASES)
    }
    t = dp.trajectory.time_s
    by_seg = []
    for s in range(int(seg.max()) + 1):
        m = seg == s
        i = np.flatnonzero(m)
        by_seg.append(
            (s, float(t[i[0]]), float(t[i[-1] + 1]), float(rt[m].sum()), float(dt_[m].sum()))
        )
    counts = Counter(dp.trajectory.config)
    return Gap(
        by_phase=by_phase,
        by_segment=by_seg,
        total_run_g=float(rt.sum()),
        total_dp_g=float(dt_.sum()),
        dp_config_time_s={k: v * dp.dt_s for k, v in sorted(counts.items())},
    )
