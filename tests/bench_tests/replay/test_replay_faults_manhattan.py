"""Issue 5, acceptance 6: faults injected into the controller's inputs inside the bench's closed
loop on Manhattan are detected within the calibration's debounce time and drive limp home
(C2 open, P/M at zero, engine drive only), with no invariant violation from the onset on
(before it, the run is the fault-free one, whose own violations are the bench's business);
issue 12: and they recover as docs/faults.md says (a missing signal heals once valid again).

Windows are chosen from a fault-free reference run, where each fault's detection is possible
(the frozen-pressure check needs the P/M displacing with C2 locked, for example), and before the
reference run latches any fault of its own. Each fault gets a run of its own, cut 30 s after
its window, because a latched fault holds until the key cycles.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench import cycles
from bench import simulate as sim
from bench.metrics import invariant_violations
from bench.replay.closed_loop_faults import run_with_faults
from bench.replay.inject import parse_injection
from bench.runlog import Channel, RunLog
from controller.modes import Fault, Mode

pytestmark = [pytest.mark.slow, pytest.mark.shared]

REFERENCE_S = 120.0


def _cut(cycle: cycles.Cycle, end_s: float) -> cycles.Cycle:
    m = cycle.time_s <= end_s
    return dataclasses.replace(
        cycle, time_s=cycle.time_s[m], speed_mps=cycle.speed_mps[m], grade_rad=cycle.grade_rad[m]
    )


@pytest.fixture(scope="module")
def reference(manhattan: Path) -> dict[str, Any]:
    cycle = cycles.resolve_cycle(str(manhattan), warn=False)
    setup = sim.prepare(_cut(cycle, REFERENCE_S), calibration="baseline", baseline=False)
    fr = run_with_faults(setup, [])
    return {"cycle": cycle, "log": fr.log, "cal": setup.calibration, "metrics": fr.metrics}


def _invariants_from(log: RunLog, k0: int, setup: sim.Setup) -> dict[str, int]:
    """The bench's invariant counts over the log from tick index ``k0`` on."""
    part = RunLog(dt_s=log.dt_s, tick=log.tick[k0:], meta=log.meta)
    for ch in log.channels.values():
        part.add(Channel(ch.group, ch.name, ch.unit, ch.values[k0:], ch.kind, ch.value_names))
    return invariant_violations(part, sim.limits(setup.params))


def _first_run(ok: np.ndarray, length: int, t: np.ndarray, after_s: float) -> float:
    """Start time of the first stretch of ``length`` consecutive True after ``after_s``."""
    ok = ok & (t >= after_s)
    run = 0
    for k, v in enumerate(ok.tolist()):
        run = run + 1 if v else 0
        if run == length:
            return float(t[k - length + 1])
    pytest.fail(f"no {length}-frame stretch for the injection in the first {REFERENCE_S} s")


def _window(ref: dict[str, Any], case: str) -> tuple[str, float, str]:
    log, cal = ref["log"], ref["cal"]
    t = log.time_s
    period = cal.timing.period_s
    f = cal.faults
    if case == "stuck_pressure":
        # What the frozen-pressure check needs: P/M displacing with C2 locked and turning.
        ok = (
            (np.abs(log["command.pm_displacement_cmd"]) >= f.frozen_min_displacement)
            & log["sensor.c2_locked"]
            & (np.abs(log["sensor.pm_speed_radps"]) > 10.0)
        )
        t0 = _first_run(ok, round((f.frozen_time_s + 0.5) / period), t, 5.0)
        return (
            f"accumulator_pressure_pa:stuck@{t0:.2f}..{t0 + 5:.2f}",
            f.frozen_time_s,
            "SENSOR_FROZEN",
        )
    if case == "speed_dropout":
        t0 = _first_run(log["sensor.vehicle_speed_mps"] > 5.0, 200, t, 20.0)
        return (
            f"vehicle_speed_mps:dropout@{t0:.2f}..{t0 + 2:.2f}",
            f.missing_debounce_s,
            "SENSOR_MISSING",
        )
    t0 = _first_run(log["sensor.engine_running"] & (log["sensor.accel_pedal"] > 0.1), 100, t, 40.0)
    return (
        f"engine_speed_radps:nan@{t0:.2f}..{t0 + 0.5:.2f}",
        f.missing_debounce_s,
        "SENSOR_MISSING",
    )


@pytest.mark.parametrize("case", ["stuck_pressure", "speed_dropout", "engine_nan_burst"])
def test_injected_fault_is_detected_within_debounce_and_drives_limp_home(
    reference: dict[str, Any], case: str
) -> None:
    spec, debounce_s, fault = _window(reference, case)
    inj = parse_injection(spec)
    ref_faults = reference["log"]["diag.fault_codes"]
    assert not ref_faults[reference["log"].time_s <= inj.end_s].any(), "reference run faulted"
    setup = sim.prepare(
        _cut(reference["cycle"], inj.end_s + 30.0), calibration="baseline", baseline=False
    )
    fr = run_with_faults(setup, [inj])
    (o,) = fr.outcomes
    assert o["detected"] and o["inside_window"], o
    assert o["new_faults"] == [fault]
    # Within the debounce time the calibration states (to a float rounding of the tick time).
    assert o["latency_s"] <= debounce_s + 1e-9, (o["latency_s"], debounce_s)
    # The documented response (docs/faults.md): limp home at once, for as long as the fault's
    # condition lasts and its heal time after; then, healed, back to driving.
    assert o["mode_at_detection"] == "LIMP_HOME"
    log = fr.log
    dt = log.dt_s
    k = int(np.searchsorted(log.time_s, o["detected_at_s"] - 1e-9))
    k0 = int(np.searchsorted(log.time_s, inj.start_s - 1e-9))
    k_end = int(np.searchsorted(log.time_s, inj.end_s - 1e-9))
    mode = log["diag.mode"]
    bit = int(getattr(Fault, fault))
    limp = mode[k:] == Mode.LIMP_HOME
    n_limp = int(np.argmin(limp)) if not limp.all() else limp.size  # the first stretch
    assert k + n_limp >= k_end, "left limp home while the fault was still injected"
    stretch = slice(k, k + n_limp)
    assert (log["command.c2_capacity_cmd"][stretch] == 0.0).all()
    assert (log["command.pm_displacement_cmd"][stretch] == 0.0).all()
    assert not log["diag.fault_codes"][: round(inj.start_s / dt)].any()
    # Engine drive only, and the bus still follows the trace; no invariant violated.
    assert log["sensor.engine_running"][k + 200 : k + n_limp].all()
    heal_s = reference["cal"].fault_reaction.sensor_heal_time_s
    if fault == "SENSOR_MISSING":
        # healable, and the signal is valid again after the window: healed within the heal
        # time (plus the mode's dwell), the fault kept in the memory, nothing latched
        k_heal = k_end + round((heal_s + 0.5) / dt)
        assert k + n_limp <= k_heal, (k + n_limp, k_heal)
        assert not log["diag.fault_codes"][k_heal:].any()
        assert not log["diag.latched_faults"].any()
        assert (log["diag.fault_memory"][k_heal:] & bit).all()
    else:
        # frozen pressure: healed only once the pressure is seen to move again; in limp home
        # the P/M is idle, so it may stay confirmed: either way never latched by one occurrence
        assert not log["diag.latched_faults"].any()
    # Up to the onset the run is the fault-free one; from the onset on, nothing is violated.
    after = {k: v for k, v in _invariants_from(log, k0, setup).items() if v}
    assert not after, (after, "whole run:", fr.metrics.invariant_detail)
    assert fr.metrics.trace.rms_kmh < 3.0
    # The controller saw the fault; the log keeps the true sensor values.
    assert fr.controller.seen and not np.isnan(log["sensor.vehicle_speed_mps"]).any()


@pytest.mark.parametrize("case", ["stuck_pressure", "speed_dropout", "engine_nan_burst"])
def test_hhb_replay_inject_reports_the_same_detection_open_loop(
    reference: dict[str, Any], case: str, tmp_path: Path
) -> None:
    """`hhb replay --inject` on the fault-free Manhattan log: the report's detection time,
    fault and mode; open loop, so it agrees with the closed loop up to the detection."""
    import json

    from bench import logio
    from bench.cli import main

    spec, debounce_s, fault = _window(reference, case)
    log = tmp_path / "manhattan_120s.mf4"
    logio.write_log(reference["log"], log, "mf4")
    out = tmp_path / "out"
    assert main(["replay", str(log), "--inject", spec, "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    (o,) = report["injections"]
    assert o["detected"] and o["new_faults"] == [fault]
    assert o["latency_s"] <= debounce_s + 1e-9
    assert o["mode_at_detection"] == "LIMP_HOME"
    assert o["commands_at_detection"]["pm_displacement_cmd"] == 0.0
    assert o["commands_at_detection"]["c2_capacity_cmd"] == 0.0
    assert "detected at t =" in (out / "report.txt").read_text()
