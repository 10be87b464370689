"""Issue 12, the crawl bridge's C0 release (docs/campaign.md, "Launch handovers of hops on
hills (i19c)", still open (2)): hydraulic drive hands over to the crawl bridge at 1-4 km/h
with C0 locked at full pressure. Commanded straight to its slip capacity, C0's pressure fell at
its fill rate only toward that capacity, just below where the locked clutch breaks away, so
the unfuelled engine turned at the gearbox input for about 0.55 s (0063 at 54.2 s: 20 -> 2.2
bar) before the coupler could spin up to the fire speed; and once fired, the engine's launch
torque came in behind a C0 still kept at 0.6 of the P/M's share for a spin-up it no longer
needed. Now ``pm_bridge_launch`` lets C0 go to the launch floor until it slips (0.36 s) and
gives the running engine the P/M's full share.

At 8e8f360: 0093 1.75 %, 0352 1.53 % short of the conventional bus (0063 2.54 %); with the
fix 1.44 % and 1.09 % (0063 2.24 %).
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip  # seed-12 trip, both runs, judged


@pytest.mark.parametrize(("index", "bound_pct"), [(93, 1.6), (352, 1.3)])
def test_the_bridge_lets_c0_go_without_waiting_for_its_slip_capacity(
    index: int, bound_pct: float
) -> None:
    """Crush-loaded / heavy hops on +5-7 % handed over to the bridge at a crawl."""
    verdict, _ = _campaign_trip(index)
    assert verdict.values["distance_dev_pct"] <= bound_pct
