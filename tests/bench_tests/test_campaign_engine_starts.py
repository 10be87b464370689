"""Issue 12, the campaign's engine-starts property: the mechanisms the 500-trip campaign of seed 12
found (20 trips over the bound), each with a campaign trip that showed it, run again through the
campaign's own runner and judge (both buses, the trip's passengers, charge and temperature).
The rules themselves are held to the tick in
``tests/controller_tests/test_engine_stop_restart_rules.py``; docs/campaign.md (Findings) has
the figures.

| trip | what happened | fix |
|---|---|---|
| 0058 | CBD window on -5.4 %, a steady 35 km/h: the driver alternates brake and accelerator; each brake tap cut the fuel (regeneration tier), each accelerator tap restarted the engine: 18 starts in 0.95 km (bound 7.9) | overrun fuel hold (``controller.overrun``) |
| 0224 | creep at 2.6-7.8 km/h: engine drive on a C0 launch reached the launch pressure and handed over to hydraulic drive, which clamped C0 across the launch slip; the jolt made the driver brake, the engine stopped and was cranked again (11 starts in 0.36 km) | ``c0_locked`` on ``engine_to_hydraulic`` |
| 0404 | HD-UDDS window, crush load: hydraulic drive entered in neutral mid-downshift at full pedal (demand read as 0) and ended 0.4 s later; hydraulic drive entered after brake taps and right after starts, ended by the rising pedal (16 starts in 0.97 km, bound 7.9) | ``hydraulic_demand_ok`` false in neutral, ``engine_run_dwell_elapsed`` on ``engine_to_hydraulic``, ``engine_not_running`` on ``brake_released_hydraulic``, the overrun hold |
| 0325 | Manhattan window: the demand swinging across the hydraulic-drive entry and exit lines stopped the engine 0.46 s after a start (7 starts in 0.39 km, bound 4.8) | ``engine_run_dwell_elapsed``, the overrun hold |
"""

from __future__ import annotations

from typing import Any

import pytest
from test_campaign_mechanisms import _campaign_trip  # seed-12 trip, both runs, judged

from bench.campaign.generator import DEFAULT_REFERENCE_DIR


def _starts_ok(index: int) -> Any:
    verdict, figures = _campaign_trip(index)
    assert "engine_starts_per_km" not in verdict.failed, (
        verdict.values["engine_starts_per_km"],
        verdict.bounds["engine_starts_per_km"],
    )
    return verdict, figures


def _needs(file: str) -> None:
    if not (DEFAULT_REFERENCE_DIR / file).is_file():
        pytest.skip(
            f"{DEFAULT_REFERENCE_DIR / file} absent (../shared/cycles not beside the repository)"
        )


@pytest.mark.slow
def test_trip_0058_brake_taps_at_a_steady_speed_downhill_do_not_stop_the_engine() -> None:
    """The built-in CBD cycle: needs nothing from ../shared."""
    verdict, _ = _starts_ok(58)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0224_creep_stays_in_engine_drive_on_its_c0_launch() -> None:
    verdict, _ = _starts_ok(224)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0404_no_hydraulic_drive_from_neutral_or_right_after_a_start() -> None:
    _needs("hd_udds.csv")
    verdict, _ = _starts_ok(404)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0325_the_engine_runs_its_minimum_time_before_hydraulic_drive() -> None:
    _needs("manhattan.csv")
    verdict, _ = _starts_ok(325)
    assert verdict.ok, (verdict.failed, verdict.values)


# The module docstring's table is wider than the line limit on purpose.
# ruff: noqa: E501
