"""Issue 12, a handover to a lugged engine (docs/campaign.md, Findings): hydraulic drive (or its
dynamic start) hands over to engine drive at a crawl in 1st with the engine already running
and C0 locked, 560 rpm at full pedal. Engine drive's crawl bridge ended there (C0 locked, the
engine running) and the full-load assist began only at the launch speed, so C2 was let go;
C0 launch control then slipped the lugged engine (``CompiledCalibration.lug_limited``) with
the P/M unloaded, and the wheel torque fell from 11.4 to 7 kN m.

The rule: the bridge holds C2 while, in gear, the locked engine is lug-limited (C0 slips, the
P/M drives through it, :func:`controller.launch.pm_bridge_launch`), and the full-load assist
begins where C0 launch control keeps C0 locked (:func:`controller.launch.engine_carries_coupled`)
instead of at the launch speed, so that C2 passes from the bridge to the assist.

| trip | at 7905716 | after |
|---|---|---|
| 0349 | 2.34 % short (OCBC window, 4.9 t of passengers) | 0.96 % |
| 0030 | 1.15 % short (hops on a hill) | 0.62 % |
| 0322 | 1.44 % short, trace RMS over its bound (reference cycle) | 0.86 %, trace RMS 1.20 km/h (bound 1.5) |
"""

from __future__ import annotations

import pytest
from test_campaign_mechanisms import _campaign_trip


@pytest.mark.slow
@pytest.mark.parametrize("index", [349, 30, 322])
def test_a_handover_to_a_lugged_engine_keeps_the_pm_driving(index: int) -> None:
    verdict, _ = _campaign_trip(index)
    assert verdict.ok, verdict.failed


# The table above is wider than the line limit on purpose (one row per entry).
# ruff: noqa: E501
