"""The coupled firing floor of the crawl handover (tests/bench_tests/test_campaign_crawl_handover.py
runs the campaign trips; docs/campaign.md, Findings)."""

from __future__ import annotations

import math
from dataclasses import replace

from test_output_guards import FRAME

from controller import guards as g
from controller import load_calibration
from controller.compiled import CompiledCalibration

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
RPM = math.pi / 30.0


def _speed_for(w_gbin: float, gear: int) -> float:
    return w_gbin * C.wheel_radius_m / C.overall_ratio(gear)


def test_carrier_fires_coupled_edges() -> None:
    """In gear at and above the floor, not below it and not in neutral (the gear to come
    decides); below it a moving bus leaves hydraulic drive for engine drive (the bridge)."""
    t = g.Timers()
    floor = C.coupled_fire_radps
    assert floor > C.stall_radps
    base = replace(FRAME, accel_pedal=1.0, gear=1, c0_locked=True, c1_locked=True)
    above = replace(base, vehicle_speed_mps=_speed_for(1.01 * floor, 1))
    below = replace(base, vehicle_speed_mps=_speed_for(0.99 * floor, 1))
    assert g.carrier_fires_coupled(above, C, t)
    assert not g.carrier_fires_coupled(below, C, t)
    assert not g.carrier_fires_coupled(replace(above, gear=0), C, t)
    assert g.dynamic_start_out_of_reach(below, C, t)
