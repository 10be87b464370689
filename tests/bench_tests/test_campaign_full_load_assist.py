"""Full power on a grade in engine drive: the campaign trips where the driver floors it and the
hybrid ended weaker than the conventional bus (500 trips of seed 12 with the crawl handover in;
docs/campaign.md, Findings), run again through the campaign's runner and judge. The rule,
controller/assist.py (the P/M adds the shortfall of the engine's full-load torque, C2
synchronised to the locked coupler), is tested guard by guard in
tests/controller_tests/test_full_load_assist.py.

| trip | before | what happened |
|---|---|---|
| 0467 | 2.70 % short, trace RMS over its bound | cruise at 59 km/h on +7.7 %, 3.4 t of passengers (vehicle-limited): both buses at full throttle in 2nd and 3rd, the hybrid's wheel torque 2 % lower (its engine carried the accessory store's recharge after the standstill, 10 kW against 7) with 230-260 bar in the accumulator doing nothing |
| 0324 | 2.09 % short, trace RMS over its bound | two cruises at 61-68 km/h on +7.3 %, 4.9 t of passengers: the same, twice |
| 0198 | 1.26 % short | three micro-trips on +1.9 .. +6.2 %, 4.1 t, cold gas: the same at each full-pedal climb |
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip


@pytest.mark.slow
@pytest.mark.parametrize("index", [467, 324, 198])
def test_a_charged_hybrid_at_full_pedal_is_not_weaker_than_the_conventional_bus(
    index: int,
) -> None:
    verdict, _ = _campaign_trip(index)
    assert verdict.vehicle_limited
    assert verdict.ok, verdict.failed


# The table above is wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
