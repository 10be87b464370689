"""Drive cycles: CSV loading, validation messages, units, grade, resampling, the built-in CBD."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from bench_helpers import shared_cycle

from bench import cycles as cyc


def write(tmp_path: Path, text: str, name: str = "trace.csv") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


GOOD = "time_s,speed_kmh\n0,0\n1,3.6\n2,7.2\n3,7.2\n4,0\n"


def test_loads_units(tmp_path: Path) -> None:
    c = cyc.load_cycle_csv(write(tmp_path, GOOD))
    np.testing.assert_allclose(c.speed_mps, [0, 1, 2, 2, 0])
    np.testing.assert_allclose(c.time_s, [0, 1, 2, 3, 4])
    c = cyc.load_cycle_csv(write(tmp_path, "time_s,speed_mps\n0,0\n1,2\n", "b.csv"))
    np.testing.assert_allclose(c.speed_mps, [0, 2])
    c = cyc.load_cycle_csv(write(tmp_path, "Time (s),Speed (mph)\n0,0\n5,10\n", "c.csv"))
    np.testing.assert_allclose(c.speed_mps, [0, 4.4704])  # 0.9 m/s^2
    assert c.name == "c"


def test_time_offset_is_removed_and_comments_skipped(tmp_path: Path) -> None:
    c = cyc.load_cycle_csv(write(tmp_path, "# a comment\ntime_s,speed_kmh\n\n10,0\n11,3.6\n"))
    np.testing.assert_allclose(c.time_s, [0, 1])


def test_column_map_and_grade(tmp_path: Path) -> None:
    text = "zeit,v,steigung\n0,0,0\n1,1,2\n2,2,-3\n"
    c = cyc.load_cycle_csv(
        write(tmp_path, text),
        columns=cyc.ColumnMap(
            time="zeit", speed="v", speed_unit="mps", grade="steigung", grade_unit="pct"
        ),
    )
    np.testing.assert_allclose(c.speed_mps, [0, 1, 2])
    np.testing.assert_allclose(c.grade_rad, [0, math.atan(0.02), math.atan(-0.03)])
    c = cyc.load_cycle_csv(write(tmp_path, "time_s,speed_kmh,grade_deg\n0,0,1\n1,1,1\n", "g.csv"))
    np.testing.assert_allclose(c.grade_rad, [math.radians(1)] * 2)


@pytest.mark.parametrize(
    ("text", "row", "column", "phrase"),
    [
        ("time_s,speed_kmh\n0,0\n1,abc\n2,3\n", 3, "speed_kmh", "'abc' is not a number"),
        ("time_s,speed_kmh\n0,0\n2,1\n1,3\n", 4, "time_s", "strictly increasing"),
        ("time_s,speed_kmh\n0,0\n1,1\n1,3\n", 4, "time_s", "does not increase"),
        ("time_s,speed_kmh\n0,0\n1,-2\n2,3\n", 3, "speed_kmh", "negative"),
        ("time_s,foo\n0,0\n1,2\n", 1, "speed_kmh", "missing speed column"),
        ("speed_kmh\n0\n2\n", 1, "time_s", "missing time column"),
        ("", 1, "time_s", "empty"),
        ("\n\n", 1, "time_s", "empty"),
        ("time_s,speed_kmh\n0,0\n1\n", 3, "speed_kmh", "missing cell"),
        ("time_s,speed_kmh\n0,0\n1,nan\n", 3, "speed_kmh", "not finite"),
        ("time_s,speed\n0,0\n1,1\n", 1, "speed", "unit unknown"),
        ("time_s,speed_kmh,grade_pct\n0,0,0\n1,1,40\n", 3, "grade_pct", "outside"),
        ("time_s,speed_kmh\n0,0\n", 3, "time_s", "at least two samples"),
    ],
)
def test_malformed_cycle_names_file_row_and_column(
    tmp_path: Path, text: str, row: int, column: str, phrase: str
) -> None:
    p = write(tmp_path, text)
    with pytest.raises(cyc.CycleError) as info:
        cyc.load_cycle_csv(p)
    msg = str(info.value)
    assert str(p) in msg
    assert f"row {row}" in msg
    assert f"column {column!r}" in msg
    assert phrase in msg


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(cyc.CycleError, match="no such cycle file"):
        cyc.load_cycle_csv(tmp_path / "nope.csv")


def test_input_file_not_modified(tmp_path: Path) -> None:
    p = write(tmp_path, GOOD)
    before = p.read_bytes()
    cyc.load_cycle_csv(p)
    assert p.read_bytes() == before


def test_high_acceleration_warns_and_is_kept(tmp_path: Path) -> None:
    p = write(tmp_path, "time_s,speed_kmh\n0,0\n1,20\n2,20\n")  # 5.6 m/s^2
    with pytest.warns(cyc.CycleWarning, match=r"row 3, column 'speed_kmh'.*\+5\.56 m/s\^2"):
        c = cyc.load_cycle_csv(p)
    assert len(c.warnings) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = cyc.load_cycle_csv(p, warn=False)  # no warning raised, note kept
    assert quiet.warnings == c.warnings
    ok = cyc.load_cycle_csv(write(tmp_path, GOOD, "ok.csv"))  # 1 m/s^2: no warning
    assert ok.warnings == ()


def test_resample_hits_breakpoints_and_covers_duration() -> None:
    c = cyc.cycle_from_arrays("x", np.array([0.0, 1.0, 2.5]), np.array([0.0, 1.0, 1.0]))
    r = cyc.resample(c, 0.01)
    assert r.n_ticks == 251
    assert r.speed_mps[100] == pytest.approx(1.0)
    assert r.speed_mps[50] == pytest.approx(0.5)
    assert r.speed_mps[-1] == 1.0
    assert cyc.resample(c, 0.3).n_ticks == 9  # floor(2.5 / 0.3) + 1


def test_statistics_closed_form() -> None:
    # 10 s idle, 10 s ramp to 10 m/s, 10 s cruise, 10 s ramp down: 250 m in 40 s.
    c = cyc.cycle_from_arrays("x", np.array([0, 10, 20, 30, 40.0]), np.array([0, 0, 10, 10, 0.0]))
    s = cyc.statistics(c)
    assert s.duration_s == 40.0
    assert s.distance_km == pytest.approx(0.2)
    assert s.max_speed_kmh == pytest.approx(36.0)
    assert s.mean_speed_kmh == pytest.approx(200 / 40 * 3.6)
    assert s.idle_share == pytest.approx(10 / 40, abs=0.01)
    assert s.stops == 1
    assert s.max_accel_mps2 == pytest.approx(1.0)


def test_cbd_definition() -> None:
    c = cyc.cbd_cycle()
    s = cyc.statistics(c)
    assert s.duration_s == 560.0  # 14 x 40 s
    assert s.distance_km == pytest.approx(2 * 1.609344, rel=1e-9)  # 2.0 mi
    assert s.max_speed_kmh == pytest.approx(20 * 1.609344)  # 20 mph
    assert s.stops == 14
    # Each micro-trip starts with 7 s idle at rest.
    r = cyc.resample(c, 0.01)
    for k in range(14):
        seg = r.speed_mps[k * 4000 : k * 4000 + 700]
        assert np.all(seg == 0.0)
        assert r.speed_mps[k * 4000 + 710] > 0.0
    assert s.max_accel_mps2 == pytest.approx(0.89)


def test_resolve_builtin_and_unknown() -> None:
    assert cyc.resolve_cycle("CBD").name == "cbd"
    with pytest.raises(cyc.CycleError, match="not a built-in cycle"):
        cyc.resolve_cycle("nosuchcycle")


@pytest.mark.shared
def test_cbd_matches_shared_reference() -> None:
    """Built-in CBD vs ../shared/cycles/cbd.csv (ADVISOR's CYC_CBD14, 1 Hz).

    Tolerances: total distance within 1 %; 14 micro-trips, each of them 1/7 mi within 1 %, its
    cruise at 20 mph within 0.01 km/h; and, aligned on each micro-trip's start, the speed within
    the J2711 driver tolerance of 3.2 km/h at every sample (ADVISOR's acceleration is curved,
    ours constant at the published mean rate). The reference also has a 20 s lead-in idle and a
    39.6 s micro-trip period, which the published 560 s definition does not, so absolute time is
    not compared.
    """
    ref = cyc.load_cycle_csv(shared_cycle("cbd"))
    ours = cyc.cbd_cycle()
    s_ref, s_ours = cyc.statistics(ref), cyc.statistics(ours)
    assert s_ours.distance_km == pytest.approx(s_ref.distance_km, rel=0.01)
    assert s_ref.stops == s_ours.stops == 14
    assert s_ours.max_speed_kmh == pytest.approx(s_ref.max_speed_kmh, abs=0.01)
    t, v = ref.time_s, ref.speed_mps
    starts = [i for i in range(1, len(v)) if v[i] > 0 and v[i - 1] == 0]
    ends = [i for i in range(1, len(v)) if v[i] == 0 and v[i - 1] > 0]
    assert len(starts) == len(ends) == 14
    trip_t, trip_v = ours.time_s[:6], ours.speed_mps[:6]  # first micro-trip breakpoints
    worst = 0.0
    for i, j in zip(starts, ends, strict=True):
        t0 = t[i] - v[i] / (v[i + 1] - v[i])  # back-extrapolated start of the acceleration
        sel = (t >= t0 - 2.0) & (t <= t0 + 34.0)
        model = np.interp(t[sel] - t0 + cyc.CBD_IDLE_S, trip_t, trip_v)
        worst = max(worst, float(np.max(np.abs(model - v[sel]))) * 3.6)
        dist = float(np.sum(0.5 * (v[i - 1 : j] + v[i : j + 1]) * np.diff(t[i - 1 : j + 1])))
        assert dist == pytest.approx(1609.344 / 7, rel=0.01)
    assert worst <= 3.2


def test_reference_cycles_are_the_builtin_then_each_csv_by_name(tmp_path: Path) -> None:
    assert [label for label, _ in cyc.reference_cycles(tmp_path / "absent")] == ["cbd (built-in)"]
    for name in ("b.csv", "a.csv"):
        (tmp_path / name).write_text("time_s,speed_kmh\n0,0\n10,20\n20,0\n", encoding="utf-8")
    (tmp_path / "notes.txt").write_text("not a cycle\n", encoding="utf-8")
    items = cyc.reference_cycles(tmp_path)
    assert [label for label, _ in items] == ["cbd (built-in)", "a.csv", "b.csv"]
    assert items[1][1].speed_mps.max() == pytest.approx(20 / 3.6)
