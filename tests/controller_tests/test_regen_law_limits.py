"""The regenerative braking laws (controller/control_laws.py) at each of their limits.

Low and middle tier (``regen_c1_open``, C1 open): of the carrier's braking torque the ring takes
its planetary share ``beta / (1 + beta)``, at most the sun's drag reaction times
``reaction_margin`` (``beta * margin * drag``) and at most ``kdp`` (full displacement), none at
a ring speed beyond the P/M's maximum; friction brakes the rest. High tier
(``regen_c1_locked``): the engine's drag first, the P/M pumps what remains (never motors, at
most ``kdp``, none beyond its maximum speed), friction the rest. In neutral, without capacity,
or while the clutches sequence, friction only. Each limit is checked on both sides.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_output_guards import FRAME

from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, regen_c1_locked, regen_c1_open
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.starter import Starter

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
RATIO = C.overall_ratio(FRAME.gear)
DRAG = C.drag_nm_at(FRAME.engine_speed_radps)
REACTION = C.beta * C.reaction_margin * DRAG  # the low/middle tier's ring limit
BIG_KDP = 1e5


def _brake_for_carrier(carrier_nm: float) -> float:
    """Wheel braking torque that puts carrier_nm on the carrier."""
    return carrier_nm * RATIO / C.eta_driveline


def _regen(  # type: ignore[no-untyped-def]
    law,
    brake_nm: float,
    kdp: float = BIG_KDP,
    ratio: float = RATIO,
    sequenced: bool = True,
    **frame: object,
) -> Outputs:
    f = replace(FRAME, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    d.kdp, d.brake_nm, d.ratio = kdp, brake_nm, ratio
    o = Outputs()
    o.begin(brake_nm)
    seq = ClutchSequencer()
    seq.sequenced = sequenced
    law(f, C, d, o, seq, Starter(FaultPolicy(C)))
    return o


def _open_wheel_nm(o: Outputs, kdp: float, ratio: float = RATIO) -> float:
    ring = -o.x * kdp
    return ring * (1.0 + C.beta) / C.beta * ratio / C.eta_driveline + o.friction


@pytest.mark.parametrize("share", [0.1, 0.5, 0.9])
def test_open_tier_ring_takes_the_planetary_share_below_the_reaction_limit(share: float) -> None:
    ring = share * REACTION
    carrier = ring * (1.0 + C.beta) / C.beta
    brake = _brake_for_carrier(carrier)
    o = _regen(regen_c1_open, brake)
    assert -o.x * BIG_KDP == pytest.approx(ring, rel=1e-9)
    assert o.friction == pytest.approx(0.0, abs=1e-9 * brake)
    assert _open_wheel_nm(o, BIG_KDP) == pytest.approx(brake, rel=1e-12)


@pytest.mark.parametrize("factor", [1.1, 3.0, 30.0])
def test_open_tier_ring_limited_to_the_reaction(factor: float) -> None:
    carrier = factor * REACTION * (1.0 + C.beta) / C.beta
    brake = _brake_for_carrier(carrier)
    o = _regen(regen_c1_open, brake)
    assert -o.x * BIG_KDP == pytest.approx(REACTION, rel=1e-12)
    assert o.friction > 0.0
    assert _open_wheel_nm(o, BIG_KDP) == pytest.approx(brake, rel=1e-12)


@pytest.mark.parametrize("law", [regen_c1_open, regen_c1_locked])
@pytest.mark.parametrize("kdp", [1e-3, 0.5, 1.0, 1.5, 50.0])
def test_ring_limited_to_full_displacement(law, kdp: float) -> None:  # type: ignore[no-untyped-def]
    o = _regen(law, 3000.0, kdp=kdp)
    assert o.x == -1.0


@pytest.mark.parametrize("law", [regen_c1_open, regen_c1_locked])
def test_no_pumping_beyond_the_pm_maximum_speed(law) -> None:  # type: ignore[no-untyped-def]
    w_max = C.pm_max_speed_radps
    for w in (math.nextafter(w_max, math.inf), w_max + 10.0):
        o = _regen(law, 3000.0, ring_speed_radps=w)
        assert o.x == 0.0, w
        high = law is regen_c1_locked
        expected = 3000.0 - (DRAG * RATIO / C.eta_driveline if high else 0.0)
        assert o.friction == pytest.approx(expected, rel=1e-12)
    for w in (w_max, math.nextafter(w_max, 0.0)):
        assert _regen(law, 3000.0, ring_speed_radps=w).x < 0.0, w


@pytest.mark.parametrize("law", [regen_c1_open, regen_c1_locked])
@pytest.mark.parametrize("ratio", [0.35, 0.6, 1.0, 1.5, RATIO])
def test_any_forward_ratio_regenerates(law, ratio: float) -> None:  # type: ignore[no-untyped-def]
    o = _regen(law, 3000.0, ratio=ratio)
    assert o.x < 0.0 and o.friction < 3000.0


@pytest.mark.parametrize("law", [regen_c1_open, regen_c1_locked])
def test_friction_only_while_sequencing(law) -> None:  # type: ignore[no-untyped-def]
    o = _regen(law, 3000.0, sequenced=False)
    assert o.x == 0.0 and o.friction == 3000.0


@pytest.mark.parametrize("excess", [0.5, 2.0, 40.0])
def test_high_tier_pm_pumps_what_the_drag_leaves(excess: float) -> None:
    brake = _brake_for_carrier(DRAG + excess)
    o = _regen(regen_c1_locked, brake)
    assert -o.x * BIG_KDP == pytest.approx(excess, rel=1e-9)
    assert o.friction == pytest.approx(0.0, abs=1e-9 * brake)


@pytest.mark.parametrize("short", [0.5, 2.0, 40.0])
def test_high_tier_drag_alone_is_more_than_the_demand(short: float) -> None:
    """The engine's drag exceeds the carrier demand: the P/M neither pumps nor motors, and the
    friction command is what the drag leaves (negative: the output guards floor it)."""
    brake = _brake_for_carrier(DRAG - short)
    o = _regen(regen_c1_locked, brake)
    assert o.x == 0.0
    assert o.friction == pytest.approx(brake - DRAG * RATIO / C.eta_driveline, rel=1e-12)


@pytest.mark.parametrize("law", [regen_c1_open, regen_c1_locked])
@pytest.mark.parametrize(("kdp", "ratio"), [(0.0, RATIO), (BIG_KDP, 0.0), (0.0, 0.0)])
def test_friction_only_in_neutral_or_without_capacity(law, kdp: float, ratio: float) -> None:  # type: ignore[no-untyped-def]
    o = _regen(law, 3000.0, kdp=kdp, ratio=ratio)
    assert o.x == 0.0 and o.friction == 3000.0
