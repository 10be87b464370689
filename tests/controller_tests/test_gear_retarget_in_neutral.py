"""Issue 12 (docs/campaign.md, Findings: "A downshift that lands a gear too high"): a driving
downshift still in neutral goes on down to the gear the schedule wants now.

A hop's dip on a hill: braking ends in 3rd at 9 km/h with the pedal just touched, the schedule
wants 2nd (the 2 -> 1 line at that pedal is 8.1 km/h) and the gearbox goes to neutral for 0.4 s.
Meanwhile the driver floors the pedal; at full pedal the 2 -> 1 line is 12 km/h. The selector
held the request (2nd) to the end of the neutral time, and 1 s later (the least time between
shifts) shifted again, 2 -> 1: a second torque interruption (the P/M unloaded, 0.4 s in neutral)
0.5-1 s into the launch, 5-7 kN m at the wheels in 2nd against the conventional bus's 11-15 in
1st (trip-12-0030 at 32.2 s, 0033, 0295, 0172). The gearbox engages the gear requested at the
end of the neutral time, so the lower gear costs no extra interruption.

The rule's edges: only a driving downshift, only in neutral, only further down, never into a
gear over the rev limit or over-speeding the P/M; upshifts and regeneration downshifts keep
their target; once the gear is engaged the least time between shifts holds as before.
"""

from __future__ import annotations

import math

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.gears import GearSelector

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
V = 9.0 / 3.6  # m/s: in the 2nd-gear band of the 2 -> 1 line (8 km/h at pedal 0, 12 at 1)


def _pedal_on_21_line(speed_mps: float) -> float:
    lo, hi = C.down_mps[0]
    return (speed_mps - lo) / (hi - lo)


def _in_neutral_of_3_to_2() -> GearSelector:
    """3rd engaged, a 3 -> 2 downshift requested at a light pedal; the gearbox in neutral."""
    g = GearSelector(C)
    g.requested = 3
    assert g.step(V, 0.02, 3, False, 0.0) == 2
    return g


def test_a_downshift_in_neutral_goes_on_to_the_gear_wanted_now() -> None:
    g = _in_neutral_of_3_to_2()
    assert g.step(V, 1.0, 0, False, 0.0) == 1


def test_the_edge_is_the_schedules_line_at_the_pedal() -> None:
    p = _pedal_on_21_line(V)
    assert 0.0 < p < 1.0
    below = _in_neutral_of_3_to_2()
    assert below.step(V, p - 1e-6, 0, False, 0.0) == 2
    above = _in_neutral_of_3_to_2()
    assert above.step(V, p + 1e-6, 0, False, 0.0) == 1


def test_the_new_target_holds_and_the_gap_runs_from_the_first_request() -> None:
    g = _in_neutral_of_3_to_2()
    assert g.step(V, 1.0, 0, False, 0.0) == 1
    # the pedal falls back: no way back up in neutral, nor right after the engagement
    assert g.step(V, 0.0, 0, False, 0.0) == 1
    assert g.step(13.0 / 3.6, 0.0, 1, False, 0.0) == 1
    for _ in range(C.shift_gap_ticks):
        g.step(13.0 / 3.6, 0.0, 1, False, 0.0)
    assert g.step(13.0 / 3.6, 0.0, 1, False, 0.0) == 2  # the schedule again, after the gap


def test_not_before_the_gearbox_is_in_neutral() -> None:
    g = _in_neutral_of_3_to_2()
    # the gearbox still in 3rd (the shift gate unloading the P/M): the request holds
    assert g.step(V, 1.0, 3, False, 0.0) == 2
    assert g.step(V, 1.0, 0, False, 0.0) == 1


def test_an_upshift_in_neutral_keeps_its_target() -> None:
    g = GearSelector(C)
    g.requested = 2
    up = C.up_mps[1][0] + 0.1  # the 2 -> 3 line at pedal 0
    assert g.step(up, 0.0, 2, False, 0.0) == 3
    # floored in neutral: the 3 -> 2 line at full pedal is above this speed, but no retarget
    assert up < C.down_mps[1][1]
    assert g.step(up, 1.0, 0, False, 0.0) == 3


def test_a_regeneration_downshift_in_neutral_keeps_its_target() -> None:
    g = GearSelector(C)
    g.requested = 3
    v = math.nextafter(C.regen_down_mps[1], 0.0)
    assert g.step(v, 0.0, 3, True, 0.0) == 2
    assert g.step(v, 1.0, 0, True, 0.0) == 2
    # and the accelerator pressed while the regeneration downshift is in neutral: still 2nd
    assert g.step(V, 1.0, 0, False, 0.0) == 2


def test_never_into_a_gear_that_over_speeds_the_pm() -> None:
    g = _in_neutral_of_3_to_2()
    limit = C.pm_speed_margin * C.pm_max_speed_radps
    w1 = V / C.wheel_radius_m * C.overall_ratio(1)
    over = 1.01 * limit / w1  # a ring factor putting the P/M over its limit in 1st
    assert g.step(V, 1.0, 0, False, over) == 2
    assert g.step(V, 1.0, 0, False, 0.99 * limit / w1) == 1


def test_not_at_a_standstill() -> None:
    g = _in_neutral_of_3_to_2()
    # below the stop speed the selector's own rule (1st) takes over once the shift is done
    assert g.step(0.5 * C.stop_mps, 1.0, 0, False, 0.0) == 2
