"""Shift unloading (controller/shifting.py): a gear change waits until the P/M is unloaded.

The gate estimates the P/M's displacement as a first-order lag of the command
(``pm_displacement_lag_s``) and passes a change on only once the estimate is within 5 % of
zero; meanwhile it commands the displacement to zero (unless a synchroniser owns the P/M) and
reports SHIFTING. Held here to the tick and to the bit at the 5 % edge, both signs.

Engine torque is not unloaded by the supervisory controller during a shift: the throttle
passes through the shift gate and the output guards (only the P/M is zeroed, also in
neutral); the gearbox's own torque interruption is the plant's.
"""

from __future__ import annotations

import math
from dataclasses import replace

from controller import Mode, SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs
from controller.shifting import ShiftGate, ring_factors

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
C_NO_LAG = replace(C, pm_lag_s=0.0)
UP12 = C.up_mps[0][0]  # 1 -> 2 upshift speed at pedal 0


class _Frame:
    """The fields the shift gate reads."""

    def __init__(
        self, speed_mps: float, gear: int, accel_pedal: float = 0.0, c1_locked: bool = True
    ) -> None:
        self.vehicle_speed_mps = speed_mps
        self.accel_pedal = accel_pedal
        self.gear = gear
        self.c1_locked = c1_locked


def _gate_in_first(c: CompiledCalibration) -> ShiftGate:
    """A gate with first gear requested and engaged, past the least time between shifts."""
    gate = ShiftGate(c)
    o = Outputs()
    for _ in range(c.shift_gap_ticks + 2):
        assert gate.request(_Frame(UP12 - 0.5, 1), c, o, Mode.ENGINE_DRIVE, 0.0) == 1  # type: ignore[arg-type]
    return gate


def _ask_upshift(
    gate: ShiftGate,
    c: CompiledCalibration,
    x_prev: float,
    x: float = 0.4,
    sub: SubState = SubState.ACTIVE,
    x_sync: float | None = None,
) -> tuple[int, Outputs]:
    o = Outputs()
    o.x, o.sub, o.x_sync = x, sub, x_sync
    gear = gate.request(_Frame(UP12 + 0.5, 1), c, o, Mode.ENGINE_DRIVE, x_prev)  # type: ignore[arg-type]
    return gear, o


def test_shift_held_while_loaded_the_pm_zeroed_and_shifting_reported() -> None:
    for x_prev in (math.nextafter(0.05, 1.0), 0.5, -math.nextafter(0.05, 1.0), -0.5):
        gate = _gate_in_first(C_NO_LAG)
        gear, o = _ask_upshift(gate, C_NO_LAG, x_prev)
        assert gear == 1, x_prev
        assert o.x == 0.0 and o.sub is SubState.SHIFTING
        assert gate.gear_cmd == 1


def test_shift_passes_at_and_within_5_percent_both_signs() -> None:
    for x_prev in (0.05, -0.05, 0.0, 0.01):
        gate = _gate_in_first(C_NO_LAG)
        gear, o = _ask_upshift(gate, C_NO_LAG, x_prev)
        assert gear == 2, x_prev
        assert o.x == 0.4 and o.sub is SubState.ACTIVE  # nothing taken away
        assert gate.gear_cmd == 2


def test_synchroniser_keeps_the_pm_but_the_shift_still_waits() -> None:
    gate = _gate_in_first(C_NO_LAG)
    gear, o = _ask_upshift(gate, C_NO_LAG, 0.5, x_sync=0.3)
    assert gear == 1 and o.x == 0.4 and o.x_sync == 0.3
    assert o.sub is SubState.SHIFTING


def test_a_sequencing_phase_is_not_overwritten() -> None:
    gate = _gate_in_first(C_NO_LAG)
    gear, o = _ask_upshift(gate, C_NO_LAG, 0.5, sub=SubState.RELEASING)
    assert gear == 1 and o.sub is SubState.RELEASING and o.x == 0.0


def test_shift_to_the_tick_after_the_displacement_lag() -> None:
    """Displacement held at 0.8, then commanded to 0: the shift goes through on the first tick
    on which the lagged estimate is within 5 %, counted from the closed form of the lag."""
    c = C
    assert c.pm_lag_s > 0.0
    a = c.pm_lag_s / (c.pm_lag_s + c.dt_s)  # the estimate's decay a tick
    gate = _gate_in_first(c)
    for _ in range(400):  # settle the estimate at 0.8 (held in first: no shift wanted)
        o = Outputs()
        gate.request(_Frame(UP12 - 0.5, 1), c, o, Mode.ENGINE_DRIVE, 0.8)  # type: ignore[arg-type]
    x0 = gate.x_est
    assert math.isclose(x0, 0.8, rel_tol=1e-6)
    # first tick n (1-based) with x0 * a**n <= 0.05
    expected = math.ceil(math.log(0.05 / x0) / math.log(a))
    held = 0  # ticks the shift is held back
    while True:
        gear, o = _ask_upshift(gate, c, 0.0)
        if gear == 2:
            break
        held += 1
        assert o.x == 0.0 and o.sub is SubState.SHIFTING
        assert held < 1000
    assert held + 1 == expected


def test_first_request_and_off() -> None:
    gate = ShiftGate(C)
    o = Outputs()
    # from neutral no unloading is needed: the first gear is requested at once
    assert gate.request(_Frame(0.0, 0), C, o, Mode.STANDSTILL, 0.9) == 1  # type: ignore[arg-type]
    assert gate.request(_Frame(0.0, 1), C, o, Mode.OFF, 0.9) == 0  # type: ignore[arg-type]
    assert gate.gear_cmd == 0
    gate.reset()
    assert gate.x_est == 0.0 and gate.gear_cmd == 0


def test_ring_factors() -> None:
    f = ring_factors(C)
    c1_open = (1.0 + C.beta) / C.beta
    assert f[Mode.HYDRAULIC_DRIVE] == f[Mode.DYNAMIC_HYDRAULIC_START] == 1.0
    assert f[Mode.BRAKING_HIGH] == 1.0
    assert f[Mode.BRAKING_LOW] == f[Mode.BRAKING_MIDDLE] == f[Mode.HYBRID_DRIVE] == c1_open
    assert f[Mode.ENGINE_DRIVE] == 0.0 and f[Mode.OFF] == 0.0


def test_a_c1_locked_mode_with_c1_still_open_judges_the_pm_speed_c1_open() -> None:
    # a dynamic start raising the engine (C1 open, C2 locked) in 4th at 40 km/h, full pedal: the
    # schedule wants 3rd. With C1 locked the ring (P/M) turns with the carrier, 1,765 rpm in
    # 3rd, within the margin; with C1 open and the engine running down it turns up to
    # (1 + beta) / beta x the carrier, 2,440 rpm, over the 0.9 x 2,400 rpm margin: the gate
    # holds 4th (trip-12-0368 downshifted and put the P/M at 2,700 rpm)
    v = 40.0 / 3.6
    carrier3 = v / C.wheel_radius_m * C.overall_ratio(3)
    limit = C.pm_speed_margin * C.pm_max_speed_radps
    assert carrier3 < limit < carrier3 * (1.0 + C.beta) / C.beta
    for c1_locked, expected in ((True, 3), (False, 4)):
        gate = ShiftGate(C)
        gate.gears.requested = gate.gear_cmd = 4
        frame = _Frame(v, 4, accel_pedal=1.0, c1_locked=c1_locked)
        gear = gate.request(frame, C, Outputs(), Mode.DYNAMIC_HYDRAULIC_START, 0.0)  # type: ignore[arg-type]
        assert gear == expected, c1_locked
