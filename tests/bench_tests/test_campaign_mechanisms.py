"""Issue 12, the mechanisms the 100-trip robustness campaign of seed 12 found at 0f474f7 (84 of
100 trips passed), each with the campaign trip that showed it, run again here through the
campaign's own runner and judge (both buses, the trip's passengers, charge and temperature),
and where the mechanism is a single rule, a unit test of that rule. The mechanisms found and
not fixed yet are listed in docs/campaign.md (Findings).

| trip | what happened | fix |
|---|---|---|
| 0067 | 60 km/h cruise held at 54.5 km/h in 3rd: full-pedal 3 -> 4 line (55 km/h) above the governed speed | rev-limit upshift (``controller.gears``) |
| 0002 | hydraulic launches short of the demand by the P/M's friction (70 N m) | P/M loss feed-forward in hydraulic drive |
"""

from __future__ import annotations

from typing import Any

import pytest

from bench.campaign.generator import generate_trips
from bench.campaign.properties import judge
from bench.campaign.runner import run_trip
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.gears import GearSelector

KMH = 1.0 / 3.6


@pytest.fixture(scope="module")
def compiled() -> CompiledCalibration:
    return CompiledCalibration.from_calibration(load_calibration("baseline"))


def _campaign_trip(index: int) -> tuple[Any, Any]:
    """Trip ``index`` of seed 12, both runs, judged: (verdict, figures)."""
    from plant.params import load_vehicle_data

    _, table = load_vehicle_data("zk6126hg")
    spec = generate_trips(12, 1, start=index)[0]
    figures, _ = run_trip(
        spec,
        load_calibration("baseline"),
        load_calibration("conventional"),
        table,
        "zk6126hg",
        0.01,
    )
    return judge(figures), figures


def test_the_selector_upshifts_out_of_the_engine_governor(compiled: CompiledCalibration) -> None:
    """3rd gear at 54.5 km/h and full pedal: the schedule's line (55 km/h) is above what the
    governed engine reaches in 3rd; the selector must upshift anyway, and not before the rev
    limit at a part pedal that the schedule keeps in 3rd."""
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(54.5 * KMH, 1.0, 3, regen=False, ring_factor=0.0) == 4
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(40.0 * KMH, 1.0, 3, regen=False, ring_factor=0.0) == 3


@pytest.mark.slow
def test_trip_0067_a_60_kmh_cruise_reaches_60_kmh() -> None:
    verdict, figures = _campaign_trip(67)
    assert verdict.ok, (verdict.failed, verdict.values)
    assert figures["hybrid"]["trace_rms_kmh"] <= 1.0


@pytest.mark.slow
def test_trip_0002_hydraulic_launches_keep_up_with_the_conventional_bus() -> None:
    """Four hops on up to +7.7 % with the accumulator full: 1.08 % short at 0f474f7."""
    verdict, _ = _campaign_trip(2)
    assert verdict.ok, (verdict.failed, verdict.values)


# The campaign's module docstring table is wider than the line limit on purpose.
# ruff: noqa: E501
