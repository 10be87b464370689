"""The closed loop with the compiled plant logs what it logs with the pure-Python plant.

Issue 14, item 3: the speed work must not change a log. Rather than pinning digests of today's
controller (which moves), each run here is made twice in the same process, with
``plant.fast.FastPlant`` (what ``hhb simulate`` uses) and with the reference ``plant.Plant``
(``run_one(..., reference_plant=True)``, which also takes the bench's tuple-packing path for
the truth record), over 120 s: every channel of every group and the CSV log file must be
identical to the byte, and so must the run's metrics (wall time aside).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from bench_helpers import shared_cycle

from bench import cycles as cyc
from bench import logio
from bench import simulate as sim

SECONDS = 120.0


def _metrics(outcome: sim.RunOutcome) -> dict[str, object]:
    d = dataclasses.asdict(outcome.metrics)
    for key in ("wall_time_s", "realtime_factor"):
        d.pop(key, None)
    return d


def _assert_same_run(
    cycle: cyc.Cycle, calibration: str, tmp_path: Path, dt_s: float = 0.01
) -> None:
    setup = sim.prepare(
        cyc.cycle_head(cycle, SECONDS), calibration=calibration, dt_s=dt_s, baseline=False
    )
    fast = sim.run_one(setup, setup.calibration, "hybrid", calibration)
    ref = sim.run_one(setup, setup.calibration, "hybrid", calibration, reference_plant=True)
    a, b = fast.loop.log, ref.loop.log
    assert a.channels.keys() == b.channels.keys()
    for name, ch in a.channels.items():
        other = b.channels[name]
        assert ch.values.dtype == other.values.dtype, name
        assert ch.values.tobytes() == other.values.tobytes(), f"{calibration}: {name} differs"
        assert (ch.unit, ch.kind, ch.value_names) == (other.unit, other.kind, other.value_names)
    assert _metrics(fast) == _metrics(ref)
    assert fast.transitions_fired == ref.transitions_fired
    paths = [tmp_path / f"{calibration}-{tag}.csv" for tag in ("fast", "ref")]
    for log, path in zip((a, b), paths, strict=True):
        logio.write_log(log, path, "csv")
    assert paths[0].read_bytes() == paths[1].read_bytes()


@pytest.mark.parametrize("calibration", ["baseline", "conventional_start_stop"])
def test_compiled_plant_logs_identically_on_the_built_in_cbd(
    calibration: str, tmp_path: Path
) -> None:
    _assert_same_run(cyc.cbd_cycle(), calibration, tmp_path)


@pytest.mark.shared
@pytest.mark.parametrize("name", ["manhattan", "ocbc"])
def test_compiled_plant_logs_identically_on_reference_cycles(name: str, tmp_path: Path) -> None:
    cycle = cyc.load_cycle_csv(shared_cycle(name), warn=False)
    _assert_same_run(cycle, "baseline", tmp_path)


def test_compiled_plant_logs_identically_with_commands_held_between_controller_ticks(
    tmp_path: Path,
) -> None:
    # a 5 ms bench tick under the 10 ms controller: the compiled plant's step logs the held
    # commands on the ticks the controller does not run (FastPlant.row_stepper)
    _assert_same_run(cyc.cbd_cycle(), "baseline", tmp_path, dt_s=0.005)
