"""``hhb coverage``: a small case with a known answer, and the scenario folder's figures."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from bench.cli import coverage as coverage_cli
from bench.scenarios.coverage import CoverageInputError, coverage_report, load_sources
from controller.machine import declared_edges

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "scenarios"

# Key on (the stand-in holds key_on = true from the first tick), 10 ticks of standstill, key
# off for 5 ticks: key_switched_on OFF -> STANDSTILL and key_switched_off STANDSTILL -> OFF.
KEY_CYCLE = """
name = "key cycle"
[[steps]]
ticks = 10
expect = { mode = "STANDSTILL" }
[[steps]]
ticks = 5
inputs = { key_on = false }
expect = { mode = "OFF", transitions = ["key_switched_off"] }
"""


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hhb")
    sub = parser.add_subparsers(dest="command", required=True)
    coverage_cli.add_commands(sub)
    args = parser.parse_args(argv)
    code: int = args.handler(args)
    return code


def test_a_key_cycle_and_a_run_merge_to_the_known_answer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "key_cycle.toml").write_text(KEY_CYCLE, encoding="utf-8")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    summary = {
        "mode_time_s": {"STANDSTILL": 2.0, "ENGINE_DRIVE": 6.0},
        "transitions_fired": {
            "key_switched_on": {"OFF": {"STANDSTILL": 1}},
            "engine_launch": {"STANDSTILL": {"ENGINE_DRIVE": 3}},
        },
    }
    (run_dir / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    out_json = tmp_path / "cov.json"
    argv = ["coverage", str(tmp_path / "key_cycle.toml"), str(run_dir), "--json", str(out_json)]
    assert run(argv) == 0
    text = capsys.readouterr().out
    report = json.loads(out_json.read_text(encoding="utf-8"))
    tr = report["transitions"]
    assert tr["declared"] == len(declared_edges()) == 97
    assert tr["exercised"] == 3
    counts = {
        (r["trigger"], r["source"], r["dest"]): r["count"] for r in tr["counts"] if r["count"]
    }
    assert counts == {
        ("key_switched_on", "OFF", "STANDSTILL"): 2,  # one in the scenario, one in the run
        ("key_switched_off", "STANDSTILL", "OFF"): 1,
        ("engine_launch", "STANDSTILL", "ENGINE_DRIVE"): 3,
    }
    never = {(r["trigger"], r["source"]) for r in tr["never_exercised"]}
    assert len(never) == 97 - 3
    assert ("key_switched_off", "ENGINE_DRIVE") in never
    assert "  key_switched_off: ENGINE_DRIVE -> OFF" in text
    # time per mode: 10 ticks standstill, 5 off (0.01 s each), plus the run's
    times = report["mode_time_s"]
    assert times["STANDSTILL"]["time_s"] == pytest.approx(2.10)
    assert times["OFF"]["time_s"] == pytest.approx(0.05)
    assert times["ENGINE_DRIVE"]["share_pct"] == pytest.approx(100 * 6.0 / 8.15)
    # conditions (from the scenario only): key_on seen true (tick 1) and false (in OFF after
    # the key off), key_off false (standing) and true; no fault ever in force; hydraulic launch
    # never tried with the accelerator pressed
    cond = report["conditions"]["by_transition"]
    assert cond["key_switched_on"] == {"key_on": "shown"}
    assert cond["key_switched_off"] == {"key_off": "shown"}
    assert cond["fault_to_limp_home"] == {"fault_active": "never seen true (the row never fired)"}
    assert cond["hydraulic_launch"]["accel_pressed"] == "the other conditions never held together"
    assert cond["engine_fired"]["engine_running"] == "row never evaluated"
    assert report["conditions"]["transitions_fully_shown"] == 2


def test_the_scenario_folder_takes_every_declared_transition_and_condition(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert run(["coverage", str(EXAMPLES), "--format", "json", "--fail-under", "100"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["transitions"]["exercised"] == report["transitions"]["declared"]
    cond = report["conditions"]
    assert cond["transitions_fully_shown_pct"] >= 90.0, cond["not_shown"]


def test_fail_under_and_unreadable_sources(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "key_cycle.toml").write_text(KEY_CYCLE, encoding="utf-8")
    assert run(["coverage", str(tmp_path / "key_cycle.toml"), "--fail-under", "50"]) == 1
    bad = tmp_path / "summary.json"
    bad.write_text(json.dumps({"mode_time_s": {}}), encoding="utf-8")
    assert run(["coverage", str(bad)]) == 2
    assert "no transitions_fired" in capsys.readouterr().err
    bad.write_text(json.dumps({"transitions_fired": {"stopped": {"OFF": {"STANDSTILL": 1}}}}))
    with pytest.raises(CoverageInputError, match="stopped OFF -> STANDSTILL is not a declared"):
        load_sources([bad])
    assert coverage_report([])["transitions"]["exercised"] == 0
