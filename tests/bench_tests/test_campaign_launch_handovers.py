"""Issue 12, launches and crawl handovers of hops on grades (docs/campaign.md, Findings: "Launch
handovers on hills (i19c)"). Campaign trips of seed 12 again through the campaign's own runner
and judge; each test fails at the crawl handover's merge (e478bdd).

| mechanism | trips | rule |
|---|---|---|
| the engine's C0 launch stronger than the P/M and hydraulic drive still on: the handover waited for the engine to give 1.1 x the P/M's net torque (about 228 bar at 400 rpm in 1st), and the earlier handover had given 0062 a stall, which the crawl handover (the floor and the bridge) now prevents | 0062 (+6.8 %, crush load: trace RMS 2.49 against 2.31 km/h) | ``hydraulics.hydraulic_drive_handover_margin`` 1.0 (about 248 bar) |
| a downshift that lands a gear too high: braking ends in 3rd at 9 km/h with the pedal just touched, the schedule wants 2nd; in the 0.4 s of neutral the driver floors the pedal, and 1 s later a second downshift 2 -> 1 (the P/M unloaded, 0.4 s in neutral) interrupts the launch again | 0033 (1.22 % short), 0422 (1.49 %), 0172 (1.05 %; its test is in test_campaign_engine_starts.py) | ``GearSelector``: a driving downshift still in neutral goes on down to the gear the schedule wants now |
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


@pytest.mark.slow
@pytest.mark.parametrize("index", [33, 422])
def test_a_downshift_in_neutral_goes_on_to_first_for_a_floored_pedal(index: int) -> None:
    """Hops with dips on +4.5 % (0033) and +1.2 % (0422), heavy: every property."""
    verdict, _ = _campaign_trip(index)
    assert verdict.ok, (verdict.failed, verdict.values)


# The module docstring's table is wider than the line limit on purpose.
# ruff: noqa: E501
