"""`hhb simulate` end to end with the real plant and controller: outputs, repeatability, refusal,
interruption, and whole-cycle runs (marked slow)."""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bench_helpers import shared_cycle
from test_bench_cli import run

from bench import cycles as cyc
from bench import logio
from bench import simulate as sim
from bench.figures import FIGURE_FILES
from controller.calibration import load_calibration
from plant.params import load_vehicle

ROOT = Path(__file__).resolve().parents[2]

# One CBD micro-trip (7 s idle, 0.89 m/s^2 to 20 mph, cruise, braking, 8 s idle): 48 s.
TRIP = "time_s,speed_mph\n0,0\n7,0\n17.05,20\n32,20\n36.5,0\n48,0\n"


def trip_file(tmp_path: Path) -> Path:
    p = tmp_path / "trip.csv"
    p.write_text(TRIP, encoding="utf-8")
    return p


def test_calibrations_agree_with_the_plant_parameters() -> None:
    params = load_vehicle("zk6126hg")
    for name in ("baseline", "conventional", "conventional_start_stop"):
        assert sim.consistency_problems(load_calibration(name), params) == []


def test_cli_end_to_end_and_byte_identical_repeat(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trip = trip_file(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    assert run(["simulate", "--cycle", str(trip), "--out", str(a)]) == 0
    out = capsys.readouterr().out
    assert "fuel [l/100 km]" in out and "fuel saving" in out and f"wrote {a}/" in out
    # the repeat in a separate process with another hash seed: nothing may depend on either
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "bench.cli", "simulate", "--cycle", str(trip), "--out", str(b)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    for name in ("log.csv", "baseline_log.csv", "baseline_start_stop_log.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    # no temporary siblings left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "trip.csv"]

    summary = json.loads((a / "summary.json").read_text(encoding="utf-8"))
    for key in sim.SUMMARY_KEYS:
        assert key in summary, key
    assert summary["cycle"] == "trip"
    assert summary["calibration"] == "baseline"
    assert summary["duration_s"] == pytest.approx(48.0)
    assert summary["distance_km"] == pytest.approx(
        cyc.statistics(cyc.load_cycle_csv(trip)).distance_km, rel=0.03
    )
    assert summary["baseline_fuel_l_per_100km"] > 0
    assert isinstance(summary["fuel_saving_pct"], float)
    assert isinstance(summary["mode_time_s"], dict) and summary["mode_time_s"]
    assert sum(summary["mode_time_s"].values()) == pytest.approx(48.01, abs=0.011)
    assert set(summary["clutch_engagements"]) == {"c0", "c1", "c2"}
    assert summary["invariant_violations"] == 0, summary["invariant_detail"]
    assert summary["energy_closure_residual_pct"] <= 0.5
    assert summary["realtime_factor"] > 0
    # the baselines' fuel is corrected like the hybrid's (their auxiliary store)
    b = summary["baseline"]
    assert b["fuel_l_per_100km_corrected"] == summary["baseline_fuel_l_per_100km"]
    assert b["fuel_l_per_100km_corrected"] == pytest.approx(b["fuel_l_per_100km"], rel=0.01)
    ceiling = summary["regen_ceiling"]  # what the plant allows bounds what the run recovered
    assert ceiling["simulated_pct"] == summary["regen_recovery_pct"]
    assert summary["regen_recovery_pct"] <= ceiling["per_tick_pct"] < 100.0
    assert ceiling["per_event_pct"] <= ceiling["per_tick_pct"]
    assert "the plant allows" in (a / "results.txt").read_text(encoding="utf-8")

    for name in FIGURE_FILES:
        data = (a / "figures" / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, name
    # three runs, both savings, and where each saving comes from (issue 11, items 3 and 5)
    ss = summary["baseline_start_stop"]
    assert summary["baseline_start_stop_fuel_l_per_100km"] == ss["fuel_l_per_100km_corrected"]
    assert summary["baseline_start_stop_calibration"] == "conventional_start_stop"
    assert ss["engine_starts"] >= 2  # stopped at the first stop and restarted by the starter
    assert isinstance(summary["fuel_saving_vs_start_stop_pct"], float)
    results = (a / "results.txt").read_text(encoding="utf-8")
    assert "vs start-stop baseline" in results and "start-stop (conventional_start_stop)" in results
    for key, saving, png in (
        ("saving_breakdown_pct", "fuel_saving_pct", "saving_waterfall.png"),
        (
            "saving_breakdown_vs_start_stop_pct",
            "fuel_saving_vs_start_stop_pct",
            "saving_waterfall_start_stop.png",
        ),
    ):
        parts = summary[key]
        assert abs(parts["total"] - summary[saving]) <= 0.1, parts
        data = (a / "figures" / png).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, png
        assert f"figures/{png}" in summary["files"]["figures"]
    for run_name, checks in summary["physics_checks"].items():
        assert checks["ok"], (run_name, checks)

    log = logio.read_log(a / "log.csv")
    assert log.channels["diag.mode"].value_names is not None
    # the summary's fuel is the integral of the logged fuel rate plus the engine starts' extra
    # fuel, booked at each firing (the audit agrees with itself)
    rate_g = float(np.sum(log["truth.engine_fuel_rate_gps"][1:]) * log.dt_s)
    restart_g = float(log["truth.restart_fuel_g"][-1] - log["truth.restart_fuel_g"][0])
    assert restart_g == pytest.approx(summary["engine_starts"] * 2.0)
    assert summary["fuel_g"] == pytest.approx(rate_g + restart_g, rel=0.01)
    assert log.meta["cycle"] == "trip"
    assert "wall" not in json.dumps(log.meta)  # nothing wall-clock inside the log


def test_mf4_log(tmp_path: Path) -> None:
    pytest.importorskip("asammdf", reason="MDF4 needs the optional extra 'mdf' (asammdf)")
    out = tmp_path / "m"
    assert (
        run(
            [
                "simulate",
                "--cycle",
                str(trip_file(tmp_path)),
                "--out",
                str(out),
                "--no-baseline",
                "--format",
                "mf4",
            ]
        )
        == 0
    )
    log = logio.read_log(out / "log.mf4")
    assert "sensor.vehicle_speed_mps" in log.channels
    assert not (out / "baseline_log.mf4").exists()
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["baseline_fuel_l_per_100km"] is None and summary["fuel_saving_pct"] is None


def test_existing_output_directory_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    (out / "keep.txt").write_text("mine", encoding="utf-8")
    assert run(["simulate", "--cycle", str(trip_file(tmp_path)), "--out", str(out)]) == 2
    assert "not an empty directory" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_bad_step_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    assert (
        run(["simulate", "--cycle", str(trip_file(tmp_path)), "--out", str(out), "--dt-ms", "3"])
        == 2
    )
    assert "whole multiple" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("where", ["simulate", "write_figures"])
def test_interrupt_leaves_no_files(
    where: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    if where == "simulate":
        monkeypatch.setattr(sim, "run_one", boom)
    else:
        import bench.figures

        monkeypatch.setattr(bench.figures, "write_figures", boom)
    out = tmp_path / "o"
    trip = trip_file(tmp_path)
    assert run(["simulate", "--cycle", str(trip), "--out", str(out), "--no-baseline"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trip.csv"]


@pytest.mark.slow
def test_default_cycle_whole_run() -> None:
    """The built-in default (CBD) with its baseline: clean, closed, on the trace."""
    setup = sim.prepare(cyc.cbd_cycle())
    s = sim.simulate(setup).summary
    for key in sim.SUMMARY_KEYS:
        assert key in s
    assert s["invariant_violations"] == 0, s["invariant_detail"]
    assert s["baseline"]["invariant_violations"] == 0, s["baseline"]["invariant_detail"]
    assert s["energy_closure_residual_pct"] <= 0.5
    assert s["trace_rms_kmh"] <= 1.5
    assert s["baseline"]["trace_rms_kmh"] <= 1.5
    assert s["distance_km"] == pytest.approx(3.219, rel=0.01)
    # a 12-13 t diesel bus on CBD burns tens of litres per 100 km
    assert 25.0 < s["baseline_fuel_l_per_100km"] < 90.0
    assert_aux_demand_met(s)


def assert_aux_demand_met(s: dict[str, Any]) -> None:
    """Issue 11, acceptance 1: the auxiliary energy delivered equals the demand integrated over
    the key-on time within 0.1 %, in every run of the summary."""
    for r in (s, s["baseline"], s["baseline_start_stop"]):
        demand = r["aux_energy_demand_mj"]
        assert demand > 0.0
        assert abs(r["aux_energy_delivered_mj"] - demand) <= 1e-3 * demand, r
        assert r["aux_store_correction_g"] == pytest.approx(
            r["aux_store_deficit_mj"] * 1e6 / 0.80 * 200.0 / 3.6e6
        )


# Issue 4, acceptance 2: (cycle, minimum saving %, minimum regen recovery %, maximum trace RMS).
ACCEPTANCE = {
    "manhattan": (20.0, 60.0, 1.0),
    "ocbc": (0.0, None, 1.5),
    "hd_udds": (0.0, None, 1.5),
    "cbd": (0.0, None, 1.5),
}


@functools.cache
def _reference_summary(name: str) -> dict[str, Any]:
    """One hybrid + baseline run per reference cycle, shared by the tests below."""
    setup = sim.prepare(cyc.load_cycle_csv(shared_cycle(name), warn=False))
    summary: dict[str, Any] = sim.simulate(setup).summary
    return summary


def _report(s: dict[str, Any]) -> str:
    report = ", ".join(
        f"{k}={s[k]:.4g}" if isinstance(s[k], float) else f"{k}={s[k]}"
        for k in sim.SUMMARY_KEYS
        if not isinstance(s[k], dict)
    )
    bad = {k: v for k, v in s["invariant_detail"].items() if v}
    bad_base = {k: v for k, v in s["baseline"]["invariant_detail"].items() if v}
    return (
        report + f"; faults {s['faults_first_s']}; invariants {bad}; baseline invariants {bad_base}"
    )


@pytest.mark.slow
@pytest.mark.shared
@pytest.mark.parametrize("name", sorted(ACCEPTANCE))
def test_acceptance_on_reference_cycle(name: str) -> None:
    """Hybrid vs baseline on the reference cycles, with the shipped calibrations."""
    min_saving, _, max_rms = ACCEPTANCE[name]
    s = _reference_summary(name)
    report = _report(s)
    assert s["invariant_violations"] == 0, report
    assert s["baseline"]["invariant_violations"] == 0, report
    assert s["energy_closure_residual_pct"] <= 0.5, report
    assert s["trace_rms_kmh"] <= max_rms, report
    assert s["fuel_saving_pct"] > min_saving, report
    assert_aux_demand_met(s)
    # issue 11: the saving against the start-stop bus (what the hydraulics buy beyond stopping
    # the engine) is positive; each saving's breakdown sums to it; the loss laws hold on the
    # logged operating points (P/M loss within 1 %, fuel map within 0.5 %)
    assert s["baseline_start_stop"]["invariant_violations"] == 0, report
    assert s["fuel_saving_vs_start_stop_pct"] > 0.0, report
    for key, saving in (
        ("saving_breakdown_pct", "fuel_saving_pct"),
        ("saving_breakdown_vs_start_stop_pct", "fuel_saving_vs_start_stop_pct"),
    ):
        assert abs(s[key]["total"] - s[saving]) <= 0.1, (key, s[key])
    for run_name, checks in s["physics_checks"].items():
        assert abs(checks["pm_loss_error_pct"]) <= 1.0, (run_name, checks)
        assert abs(checks["fuel_map_error_pct"]) <= 0.5, (run_name, checks)


@pytest.mark.slow
@pytest.mark.shared
@pytest.mark.xfail(
    strict=True,
    reason="issue 4 open: Manhattan regen recovery is 53.0 % (issue 11 losses; issue 12 and 13 "
    "rules, 2026-12-17), the target is 60 %, about the plant's hindsight per-event ceiling for "
    "this braking (benchmarks/regen_ceiling.py)",
)
def test_manhattan_regen_recovery_target() -> None:
    """Issue 4, acceptance 2: at least 60 % of the wheel braking energy reaches the accumulator."""
    _, min_regen, _ = ACCEPTANCE["manhattan"]
    s = _reference_summary("manhattan")
    assert min_regen is not None
    assert s["regen_recovery_pct"] >= min_regen, _report(s)


def test_grade_reaches_the_plant_and_the_driver_copes(tmp_path: Path) -> None:
    p = tmp_path / "hill.csv"
    p.write_text(
        "time_s,speed_mph,grade_pct\n0,0,3\n7,0,3\n17.05,20,3\n32,20,3\n36.5,0,-2\n48,0,-2\n",
        encoding="utf-8",
    )
    setup = sim.prepare(cyc.load_cycle_csv(p), calibration="conventional", baseline=False)
    out = sim.run_one(setup, setup.calibration, "hybrid", "conventional")
    log = out.loop.log
    assert log["truth.grade_rad"][1000] == pytest.approx(np.arctan(0.03))
    assert log["truth.grade_rad"][4700] == pytest.approx(np.arctan(-0.02))
    assert out.metrics.trace.rms_kmh < 1.0
    assert out.metrics.invariant_violations == 0


def test_default_output_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    trip = trip_file(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert run(["simulate", "--cycle", str(trip), "--no-baseline"]) == 0
    (made,) = (tmp_path / "runs").iterdir()
    assert made.name.startswith("trip-") and made.name.endswith("Z")
    assert (made / "summary.json").is_file() and (made / "log.csv").is_file()
