"""Issue 12, launches and crawl handovers of hops on grades (docs/campaign.md, Findings: "Launch
handovers on hills (i19c)"). Campaign trips of seed 12 again through the campaign's own runner
and judge; each test fails at the crawl handover's merge (e478bdd).

| mechanism | trips | rule |
|---|---|---|
| the engine's C0 launch stronger than the P/M and hydraulic drive still on: the handover waited for the engine to give 1.1 x the P/M's net torque (about 228 bar at 400 rpm in 1st), and the earlier handover had given 0062 a stall, which the crawl handover (the floor and the bridge) now prevents | 0062 (+6.8 %, crush load: trace RMS 2.49 against 2.31 km/h) | ``hydraulics.hydraulic_drive_handover_margin`` 1.0 (about 248 bar) |
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip  # seed-12 trip, both runs, judged


@pytest.mark.slow
def test_trip_0062_an_earlier_hill_handover_keeps_the_trace_without_a_stall() -> None:
    """+6.8 % hops with dips, crush load, 340 bar: the P/M launches on to 248 bar (228 with
    the 1.1 margin, 2.49 km/h trace RMS against a bound of 2.31); no engine stalls at the
    earlier handover (the crawl handover's floor)."""
    verdict, _ = _campaign_trip(62)
    assert verdict.values["unintended_stalls"] == 0
    assert "trace_rms_kmh" not in verdict.failed, (
        verdict.values["trace_rms_kmh"],
        verdict.bounds["trace_rms_kmh"],
    )


# The module docstring's table is wider than the line limit on purpose.
# ruff: noqa: E501
