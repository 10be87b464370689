"""The shift gate with an instantaneous displacement actuator (``pm_displacement_lag_s = 0``,
which the calibration allows): the displacement estimate is then last tick's command itself,
to the bit, so a shift commanded right after a large displacement was brought to exactly 5 %
goes through (shifting.py: "within 5 %" passes, the edge included)."""

from __future__ import annotations

import math

from test_shift_unloading import C_NO_LAG, UP12, _ask_upshift, _Frame, _gate_in_first

from controller import Mode, SubState
from controller.control_laws import Outputs


def test_without_lag_the_estimate_is_the_command_to_the_bit() -> None:
    c = C_NO_LAG
    assert c.pm_lag_s == 0.0
    # displacements from which stepping to +-5 % in floating point (x + (t - x)) is not exact
    for x_before, edge in ((0.8, 0.05), (0.8, -0.05), (0.9, 0.05), (0.6, -0.05)):
        assert x_before + (edge - x_before) != edge  # what a lag update would leave
        gate = _gate_in_first(c)
        o = Outputs()
        gate.request(_Frame(UP12 - 0.5, 1), c, o, Mode.ENGINE_DRIVE, x_before)  # type: ignore[arg-type]
        assert gate.x_est == x_before
        gear, o = _ask_upshift(gate, c, edge)
        assert gate.x_est == edge, (x_before, edge)
        assert gear == 2 and o.sub is SubState.ACTIVE, (x_before, edge)
        # one step above the edge it waits
        gate = _gate_in_first(c)
        gear, o = _ask_upshift(gate, c, math.copysign(math.nextafter(0.05, 1.0), edge))
        assert gear == 1 and o.sub is SubState.SHIFTING
