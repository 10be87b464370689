"""Issue 12, the crawl handover (docs/campaign.md, Findings: "Engine fired coupled below its
stall speed at a crawl", "Crawl handover on hills costs distance"): hydraulic drive ending at
a crawl on a hill fired the engine coupled at 350-480 rpm (stall speed 500 rpm) as its
downshift engaged the next gear, and it stalled on the next load step (0030, 0295, 0352), or
engine drive opened C0 and cranked the engine with no drive for 0.5-1.6 s (0352, 0187).

The rules: no engine is fired coupled below ``clutches.coupled_fire_min_speed_rpm`` (550 rpm,
1.1 x the stall speed): ``guards.carrier_fires_coupled`` on ``hydraulic_drive_ends`` and
``hydraulic_drive_outpowered``, ``dynamic_start_out_of_reach`` below it, engine drive's
fire-coupled branch and ``c0_launch``'s dead-engine branch. And the crawl bridge: engine drive
holds C2 (``ENGINE_DRIVE_BRIDGED``) while the engine does not yet drive coupled and the bus
moves; ``controller.launch.pm_bridge_launch`` lets C0 slip carrying the demand while the P/M
spins the coupler and the unfuelled engine up, the engine is fuelled at the floor and fires
behind the slipping C0, and both drive until C0 locks.

The campaign trips run through the campaign's own runner and judge; at f02a23e 0030, 0295 and
0352 stall (1, 2, 1 unintended stalls) and 0187 is 1.12 % short of the conventional bus.
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip  # seed-12 trip, both runs, judged


@pytest.mark.parametrize("index", [30, 295, 352])
def test_no_engine_stalls_at_a_crawl_handover(index: int) -> None:
    """Hops with dips to 3-8 km/h on +4.5-6.8 %, heavy buses: no unintended stall."""
    verdict, _ = _campaign_trip(index)
    assert verdict.values["unintended_stalls"] == 0


def test_a_creep_drained_on_a_hill_keeps_its_distance() -> None:
    """0187: a creep on +6.7 % drains the accumulator at 2.9 km/h; the P/M drives on while
    the engine is started (1.12 % short of the conventional bus at f02a23e)."""
    verdict, _ = _campaign_trip(187)
    assert verdict.values["distance_dev_pct"] <= 1.0
