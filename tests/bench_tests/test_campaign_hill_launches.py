"""Hill launches of a heavy bus, the campaign trips that showed the hybrid falling behind the
conventional bus (500 trips of seed 12 at 98b4833; docs/campaign.md, Findings), run again
through the campaign's runner and judge. The rules are tested one by one in
tests/controller_tests/test_hill_launch_rules.py.

| trip | at 98b4833 | what happened |
|---|---|---|
| 0418 | 5.9 % short | crush load on +4.4 / +7.8 %: hydraulic launches from 310-326 bar at full pedal went on to 189 bar, 4.5-5.4 km/h behind at the handover |
| 0093 | 5.4 % short (at f02a23e) | crush load on +5.3 %: launches at 168-177 bar (below the P/M's launch pressure) waited 1.1 s from the accelerator for the engine: the crank first waited 0.45 s for C0, held locked at standstill for a hydraulic launch the P/M could not make |
| 0413 | 10.7 % short | crush load on +7.5 %: after hydraulic launches 4 km/h behind, 3 s of a locked C0 lugging the engine at 530-860 rpm (10 kN m at the wheels against the conventional bus's 15.5 kN m through C0 slip); with that fixed, a hydraulic launch at 170-178 bar that did not move the bus, standstill and hydraulic drive in turn every 0.3 s for 4.6 s |
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip


@pytest.mark.slow
def test_trip_0413_hill_launches_without_lugging_or_a_stalled_launch() -> None:
    verdict, _ = _campaign_trip(413)
    assert verdict.values["invariant_violations"] == 0
    assert verdict.values["engine_starts_per_km"] <= verdict.bounds["engine_starts_per_km"]
    # 10.7 % at 98b4833; 5.7 % with the rules (what is left: the crawl handover, docs/campaign.md
    # Findings)
    assert verdict.values["distance_dev_pct"] < 7.0


@pytest.mark.slow
def test_trip_0093_a_restart_at_standstill_does_not_wait_for_c0() -> None:
    verdict, _ = _campaign_trip(93)
    assert verdict.values["invariant_violations"] == 0
    assert verdict.values["unintended_stalls"] == 0
    # 5.4 % at f02a23e (C0 held locked at standstill below the P/M's launch pressure); 3.4 %
    # with C0 open there (what is left: the crawl handover, hydraulic launches at 178-225 bar)
    assert verdict.values["distance_dev_pct"] < 4.4


@pytest.mark.slow
def test_trip_0418_the_engine_takes_over_a_hydraulic_launch_it_outpowers() -> None:
    verdict, _ = _campaign_trip(418)
    assert verdict.values["invariant_violations"] == 0
    # 5.9 % at 98b4833; 2.6 % with the rules
    assert verdict.values["distance_dev_pct"] < 3.5


# The tables above are wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
