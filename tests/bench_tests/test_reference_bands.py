"""Per-reference-cycle bands on regen recovery, clutch engagements and engine starts.

The behaviour checks of the controller can all pass while the closed loop changes: swapping two
braking-tier rows of the mode table cut CBD regen recovery from 39.3 % to 33.4 % and doubled
the clutch engagements with every other test green (issue 16). These bands make such a change
visible.

The centres are the values measured with the shipped calibrations (``hhb simulate --cycle
../shared/cycles/X.csv``, X in cbd, manhattan, ocbc: the cycles these tests read; the built-in
CBD definition gives other figures; where and when: beside ``CENTRES``). They are not
targets: a deliberate change to the plant's losses or to the controller (issues 11 and 12 are
making both) moves them, and whoever makes it re-measures and re-centres them here, saying so
in the commit. The widths
are what an incidental change may move them by: 2.5 percentage points of regen recovery,
20 % (at least 3) of each clutch's engagements and of the engine starts.
"""

from __future__ import annotations

import pytest
from test_bench_simulate import _reference_summary

REGEN_BAND_PP = 2.5
COUNT_BAND = 0.20
COUNT_BAND_MIN = 3

# cycle: (regen_recovery_pct, {clutch: engagements}, engine_starts). Re-centred after issue
# 12's fault, invariant and engine-start fixes (the overrun fuel hold keeps a running engine
# through a brake tap; no hydraulic drive entered across a C0 launch; the engine and C0
# synchronisers' integral action; the engine overrun brake), measured with
# `./run hhb simulate --cycle ../shared/cycles/X.csv` at main 63b1827. Before (53eab58, issue
# 12's first integration): cbd 46.41 %, 15/3/17, 14 starts; manhattan 50.50 %, 58/37/47, 43;
# ocbc 40.45 %, 103/52/74, 72. (With the neutral refusal of hydraulic_demand_ok, taken out
# again at 63b1827, Manhattan had 35 starts and OCBC 54.)
# Re-centred for issue 13's braking rules (i16d: the C1-open tiers only where the P/M's speed
# allows them in the gear engaged, no upshift to make room; the high tier below z2 where they
# do not): C1 is opened and locked again far less often (Manhattan 41 -> 13 C1 engagements,
# OCBC 51 -> 32), regen recovery up (Manhattan 50.33 -> 52.95 %, OCBC 40.06 -> 41.54 %); CBD
# unchanged. Measured with the same command at i16d; before, at 7b665d2 (63b1827's centres):
# cbd 45.73 %, 15/3/17, 14; manhattan 50.33 %, 57/41/47, 43; ocbc 40.06 %, 101/51/76, 70.
# Re-centred on branch i16b (hydraulic
# drive's coupled-load feed-forward and exit line; engine drive stops the engine for hydraulic
# drive only once it has run 5 s and when the accumulator carries the pedal's power for 4 s;
# regeneration takes a crawl braking to rest): fewer stop-restart pairs, so fewer C2
# engagements and starts. At 63b1827: cbd 45.73 %, 15/3/17, 14; manhattan 50.33 %, 57/41/47,
# 43; ocbc 40.06 %, 101/51/76, 70.
# On i16b alone: manhattan 50.19 %, 52/36/39, 29; ocbc 37.86 %, 93/51/59, 48. Both merged on
# main (measured there with the same command): the two together, each cycle inside both
# branches' bands except C1, which follows i16d's braking rule. On i16a alone (the hill-launch
# rules of docs/campaign.md, Findings, with the neutral refusal back): manhattan 50.05 %,
# 55/40/39, 34; ocbc 39.07 %, 100/51/67, 55. i16b and i16d merged: manhattan 52.48 %, 51/15/37,
# 32; ocbc 38.18 %, 88/33/56, 49. All three merged (measured on main).
# OCBC re-centred for issue 13's hybrid-drive window (branch i19d: 185 / 170 bar, 8-30 km/h,
# 2nd gear and above, the engine's share 150-450 N m): hybrid drive is entered 14 times on
# OCBC (16.4 s), each entry engaging C2 and each exit locking C1 again, and it draws the store
# down before braking (regen recovery 38.10 -> 39.11 %); with hybrid_enabled = false the same
# build gives 38.10 %, 89/33/59, 50. CBD and Manhattan unchanged (Manhattan 1 s of hybrid
# drive, C2 36 -> 37).
# Re-centred with i19b's full-load assist merged (controller/assist.py: in engine drive at full
# load from 185 bar the P/M adds the engine's shortfall through C2; one synchronised C2
# engagement per full-pedal acceleration above hybrid drive's window): OCBC 39.11 % 87/43/68 49
# -> 41.12 % 86/38/83 49; Manhattan 52.07 % 51/13/35 -> 52.78 % 51/13/37; CBD unchanged.
# Measured with `hhb simulate --cycle ../shared/cycles/X.csv` on the merge.
CENTRES = {
    "cbd": (45.76, {"c0": 15, "c1": 3, "c2": 17}, 14),
    "manhattan": (52.78, {"c0": 51, "c1": 13, "c2": 37}, 28),
    "ocbc": (41.12, {"c0": 86, "c1": 38, "c2": 83}, 49),
}


def _count_band(centre: int) -> tuple[float, float]:
    half = max(COUNT_BAND * centre, COUNT_BAND_MIN)
    return centre - half, centre + half


@pytest.mark.slow
@pytest.mark.shared
@pytest.mark.parametrize("name", sorted(CENTRES))
def test_closed_loop_results_stay_in_their_bands(name: str) -> None:
    regen, clutches, starts = CENTRES[name]
    s = _reference_summary(name)
    got = (s["regen_recovery_pct"], s["clutch_engagements"], s["engine_starts"])
    where = f"{name}: regen {got[0]:.2f} %, clutch engagements {got[1]}, engine starts {got[2]}"
    assert abs(s["regen_recovery_pct"] - regen) <= REGEN_BAND_PP, where
    for clutch, n in clutches.items():
        lo, hi = _count_band(n)
        assert lo <= s["clutch_engagements"][clutch] <= hi, f"{where}; {clutch} band [{lo}, {hi}]"
    lo, hi = _count_band(starts)
    assert lo <= s["engine_starts"] <= hi, f"{where}; engine starts band [{lo}, {hi}]"


def test_the_bands_would_catch_the_row_swap_of_issue_16() -> None:
    # built-in CBD with two braking-tier rows swapped: regen 39.3 -> 33.4 %, clutch
    # engagements doubled; the same change against these centres falls outside the bands
    assert REGEN_BAND_PP < 39.3 - 33.4
    for _, clutches, _ in CENTRES.values():
        assert any(not _count_band(n)[0] <= 2 * n <= _count_band(n)[1] for n in clutches.values())
