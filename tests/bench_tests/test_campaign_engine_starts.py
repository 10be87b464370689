"""Issue 12, the campaign's engine-starts property: the mechanisms the 500-trip campaign of seed 12
found (20 trips over the bound), each with a campaign trip that showed it and now passes, run again through the
campaign's own runner and judge (both buses, the trip's passengers, charge and temperature).
The rules themselves are held to the tick in
``tests/controller_tests/test_engine_stop_restart_rules.py``; docs/campaign.md (Findings) has
the figures.

| trip | what happened | fix |
|---|---|---|
| 0058 | CBD window on -5.4 %, a steady 35 km/h: the driver alternates brake and accelerator; each brake tap cut the fuel (regeneration tier), each accelerator tap restarted the engine: 18 starts in 0.95 km (bound 7.9) | overrun fuel hold (``controller.fuel_hold``) |
| 0224 | creep at 2.6-7.8 km/h: engine drive on a C0 launch reached the launch pressure and handed over to hydraulic drive, which clamped C0 across the launch slip; the jolt made the driver brake, the engine stopped and was cranked again (11 starts in 0.36 km) | ``c0_locked`` on ``engine_to_hydraulic`` |
| 0325, 0404 | a dynamic start from a C1-open braking tier pumped the accumulator just above the launch pressure; the driver eased off 0.3-2 s after the start and engine drive stopped the engine for 1.3-3.3 s of hydraulic drive, then restarted it (15.3 and 10.3 starts/km, bounds 12.2 and 8.15) | ``engine_ran_long_enough`` (5 s) and ``hydraulic_stretch_worth_a_stop`` on ``engine_to_hydraulic`` |
| 0172 | hops with dips, no stop: the same stop-restart in each dip (42.4 starts/km, bound 39.7) | the same |
"""

from __future__ import annotations

from typing import Any

import pytest
from test_campaign_mechanisms import _campaign_trip  # seed-12 trip, both runs, judged


def _starts_ok(index: int) -> Any:
    verdict, figures = _campaign_trip(index)
    assert "engine_starts_per_km" not in verdict.failed, (
        verdict.values["engine_starts_per_km"],
        verdict.bounds["engine_starts_per_km"],
    )
    return verdict, figures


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
def test_trip_0325_no_stop_and_restart_right_after_a_dynamic_start() -> None:
    """A Manhattan window (needs ../shared/cycles): 15.3 starts/km at 50e47ec (bound 12.2)."""
    _starts_ok(325)


@pytest.mark.slow
def test_trip_0404_no_stop_and_restart_right_after_a_dynamic_start() -> None:
    """An HD-UDDS window (needs ../shared/cycles): 10.25 starts/km at 50e47ec (bound 8.15)."""
    _starts_ok(404)


@pytest.mark.slow
def test_trip_0172_hops_with_dips_start_the_engine_once_per_dip() -> None:
    """Generated hops (no shared file): 42.4 starts/km and 1.5 % short at 50e47ec."""
    verdict, _ = _starts_ok(172)
    assert [p for p in verdict.failed if p != "distance_dev_pct"] == [], verdict.values


@pytest.mark.slow
def test_trip_0172_distance_within_its_bound() -> None:
    """1.05 % short with the crawl bridge (i18a): at 50.2 s hydraulic drive downshifted 3 -> 2
    at 9 km/h with the pedal rising, the bridge drove 0.8 s in 2nd and engine drive shifted 2 ->
    1 (0.4 s in neutral); the selector now goes on to 1st while still in neutral (i19c)."""
    verdict, _ = _campaign_trip(172)
    assert "distance_dev_pct" not in verdict.failed, verdict.values["distance_dev_pct"]


# The module docstring's table is wider than the line limit on purpose.
# ruff: noqa: E501
