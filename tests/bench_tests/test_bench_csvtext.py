"""The compiled CSV text (bench.csvtext) is what repr and str write, to the byte."""

from __future__ import annotations

import io
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from bench import csvtext, logio
from bench import cycles as cyc
from bench import simulate as sim
from bench.runlog import Channel, RunLog

EDGES = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.1,
    0.5,
    1e16,
    1e15,
    999999999999999.9,
    9999999999999998.0,
    1e-4,
    1e-5,
    0.00011,
    123.0,
    123.456,
    5e-324,
    -5e-324,
    sys.float_info.max,
    sys.float_info.min,
    2.225073858507201e-308,
    math.inf,
    -math.inf,
    math.nan,
    -math.nan,
    9007199254740993.0,
    1e22,
    1e23,
    2.0**63,
    2.0**-1074 * 3,
    0.3,
    2 / 3,
    1e300,
    1e-300,
    1e100,
    1.5e-7,
    4.35,
    2.5,
    1e21,
    123456789012345680.0,
]


def test_edge_cases_are_written_as_repr() -> None:
    assert csvtext.float_texts(np.array(EDGES)) == [repr(v) for v in EDGES]


@pytest.mark.parametrize("seed", range(3))
def test_random_bit_patterns_are_written_as_repr(seed: int) -> None:
    """Every exponent, subnormals, NaN payloads: uniformly random 64-bit patterns."""
    bits = np.random.default_rng(seed).integers(0, 2**64, size=200_000, dtype=np.uint64)
    values = bits.view(np.float64)
    assert csvtext.float_texts(values) == list(map(repr, values.tolist()))


def test_short_decimals_and_integral_values_are_written_as_repr() -> None:
    """The round-to-even and trailing-zero branches: values with few significant digits."""
    rng = np.random.default_rng(7)
    short = np.round(rng.uniform(-1e5, 1e5, size=100_000), 2)
    integral = np.arange(-50_000, 50_000, dtype=np.float64) * 125.0
    halves = (np.arange(1, 50_000) + 0.5) * 10.0 ** rng.integers(-8, 8, size=49_999)
    for values in (short, integral, halves):
        assert csvtext.float_texts(values) == list(map(repr, values.tolist()))


def test_integers_are_written_as_str() -> None:
    ints = np.array([0, 1, -1, 9, 10, -10, 2**62, -(2**63), 2**63 - 1], dtype=np.int64)
    text = csvtext.format_block([ints], [False])
    assert text.split("\n")[:-1] == [str(v) for v in ints.tolist()]


def _both(log: RunLog) -> tuple[str, str]:
    texts = []
    for compiled in (True, False):
        f = io.StringIO()
        logio._write_csv(log, f, compiled=compiled)
        texts.append(f.getvalue())
    return texts[0], texts[1]


def test_compiled_csv_writer_matches_the_reference_writer_on_mixed_channels() -> None:
    rng = np.random.default_rng(5)
    n = 3000
    log = RunLog(dt_s=0.01, tick=np.arange(n, dtype=np.int64), meta={"run": "x"})
    log.add(Channel("truth", "x_pa", "Pa", rng.normal(size=n) * 1e7))
    log.add(Channel("truth", "odd", "1", np.array(EDGES * (n // len(EDGES) + 1))[:n]))
    log.add(Channel("command", "few", "1", np.where(np.arange(n) % 9 == 0, -0.0, 0.25)))
    log.add(Channel("sensor", "gear", "1", np.arange(n) % 6, kind="int"))
    log.add(Channel("sensor", "on", "", np.arange(n) % 3 == 0, kind="bool"))
    fast, ref = _both(log)
    assert fast == ref


def test_compiled_csv_writer_matches_the_reference_writer_on_a_run_log(tmp_path: Path) -> None:
    setup = sim.prepare(cyc.cycle_head(cyc.cbd_cycle(), 60.0), baseline=False)
    log = sim.run_one(setup, setup.calibration, "hybrid", "baseline").loop.log
    fast, ref = _both(log)
    assert fast == ref
    # a real file takes the bytes through its buffer
    path = tmp_path / "log.csv"
    logio.write_log(log, path, "csv")
    assert path.read_bytes() == ref.encode("ascii")
