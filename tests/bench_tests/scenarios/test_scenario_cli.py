"""``hhb scenario run / new / schema`` (acceptance 1 of the scenario-files issue)."""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bench.cli import scenario as scenario_cli
from controller.scenario_file import scenario_paths

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "scenarios"


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hhb")
    sub = parser.add_subparsers(dest="command", required=True)
    scenario_cli.add_commands(sub)
    args = parser.parse_args(argv)
    code: int = args.handler(args)
    return code


def test_the_example_folder_passes_with_one_junit_testcase_per_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    junit = tmp_path / "out" / "scenarios.xml"
    assert run(["scenario", "run", str(EXAMPLES), "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    files = scenario_paths([EXAMPLES])
    assert out.count("PASS  ") == len(files)
    assert f"{len(files)} passed, 0 failed, 0 malformed" in out
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None
    cases = suite.findall("testcase")
    assert len(cases) == len(files) == int(suite.get("tests", "-1"))
    assert {c.get("file") for c in cases} == {p.as_posix() for p in files}
    assert suite.get("failures") == "0" and suite.get("errors") == "0"


def test_a_wrong_mode_fails_naming_step_expected_and_actual(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = EXAMPLES / "faults" / "sensor_missing.toml"
    text = src.read_text(encoding="utf-8")
    wrong = text.replace(
        'expect = { mode = "HYDRAULIC_DRIVE", faults = [] }',
        'expect = { mode = "ENGINE_DRIVE", faults = [] }',
        1,
    )
    assert wrong != text
    bad = tmp_path / "wrong.toml"
    bad.write_text(wrong, encoding="utf-8")
    junit = tmp_path / "j.xml"
    assert run(["scenario", "run", str(bad), str(src), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert f"FAIL  {bad}" in out
    assert f"PASS  {src}" in out
    assert (
        "step 1 (hydraulic launch), tick 80 (t = 0.80 s): mode: expected ENGINE_DRIVE, "
        "actual HYDRAULIC_DRIVE" in out
    )
    # the frames around the failing tick: five before, the failing one marked, five after
    frames = [line for line in out.splitlines() if line.startswith("  ") and " | " in line]
    ticks = [int(line.split()[1 if line.lstrip().startswith(">") else 0]) for line in frames[1:]]
    assert ticks == list(range(75, 86))
    assert any(line.lstrip().startswith(">    80") for line in frames)
    failure = ET.parse(junit).getroot().find("testsuite/testcase/failure")
    assert failure is not None
    assert failure.get("type") == "mode"
    assert "expected mode ENGINE_DRIVE, actual HYDRAULIC_DRIVE" in failure.get("message", "")


MALFORMED = {
    "unknown_field.toml": (
        'name = "m"\n[[steps]]\nticks = 2\ncolour = "red"\n',
        "colour: unknown field",
    ),
    "unknown_mode.toml": (
        'name = "m"\n[[steps]]\nticks = 2\nexpect = { mode = "HYDRO_DRIVE" }\n',
        "expect.mode: unknown mode 'HYDRO_DRIVE'; allowed: OFF",
    ),
    "negative_duration.toml": ('name = "m"\n[[steps]]\nseconds = -0.5\n', "seconds = -0.5"),
    "unknown_input.toml": (
        'name = "m"\n[[steps]]\nticks = 2\ninputs = { throttle_pedal = 0.3 }\n',
        "unknown input 'throttle_pedal'",
    ),
    "empty_steps.toml": ('name = "m"\nsteps = []\n', "steps = []: List should have at least 1"),
}


def test_malformed_files_exit_2_with_a_clear_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, (text, _) in MALFORMED.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    good = tmp_path / "good.toml"
    good.write_text((EXAMPLES / "key_off" / "standstill.toml").read_text(encoding="utf-8"))
    good.write_text(good.read_text().replace('"../', f'"{EXAMPLES.as_posix()}/'))
    junit = tmp_path / "j.xml"
    assert run(["scenario", "run", str(tmp_path), "--junit", str(junit)]) == 2
    out = capsys.readouterr().out
    for name, (_, message) in MALFORMED.items():
        assert f"ERROR {tmp_path / name}" in out
        assert f"{tmp_path / name}: " in out and message in out, name
    assert f"PASS  {good}" in out  # the well-formed file still ran
    errors = ET.parse(junit).getroot().findall("testsuite/testcase/error")
    assert len(errors) == len(MALFORMED)


def test_no_scenario_file_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["scenario", "run", str(tmp_path)]) == 2
    assert run(["scenario", "run", str(tmp_path / "nosuch.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_new_writes_a_commented_template_that_passes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(["scenario", "new", "My first test", "--dir", str(tmp_path)]) == 0
    path = tmp_path / "my_first_test.toml"
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# Scenario file")
    assert 'name = "My first test"' in text
    assert run(["scenario", "run", str(path)]) == 0
    assert run(["scenario", "new", "My first test", "--dir", str(tmp_path)]) == 2
    assert path.read_text(encoding="utf-8") == text
    assert "not overwritten" in capsys.readouterr().err


def test_results_file_holds_transitions_and_mode_time(tmp_path: Path) -> None:
    import json

    results = tmp_path / "r.json"
    path = EXAMPLES / "01_hydraulic_launch_dynamic_start_engine_drive.toml"
    assert run(["scenario", "run", str(path), "--results", str(results)]) == 0
    (entry,) = json.loads(results.read_text())["scenarios"]
    fired = entry["transitions_fired"]
    assert fired["hydraulic_launch"] == {"STANDSTILL": {"HYDRAULIC_DRIVE": 1}}
    assert fired["key_switched_on"] == {"OFF": {"STANDSTILL": 1}}
    assert sum(entry["mode_time_s"].values()) == pytest.approx(entry["ticks"] * 0.01)
    assert "TTTTT" in entry["condition_vectors"]["hydraulic_launch"]  # 5 conditions, all held


def test_calibration_flag_replaces_each_scenarios_own(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = EXAMPLES / "01_hydraulic_launch_dynamic_start_engine_drive.toml"
    assert run(["scenario", "run", str(path)]) == 0
    # the conventional bus has no hydraulics: no hydraulic launch, the scenario fails
    assert run(["scenario", "run", str(path), "--calibration", "conventional"]) == 1
    assert f"FAIL  {path}" in capsys.readouterr().out
    assert run(["scenario", "run", str(path), "--calibration", str(tmp_path / "no.toml")]) == 2
