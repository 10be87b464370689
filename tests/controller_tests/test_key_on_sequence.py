"""The key-on sequence to the tick, from a fresh controller (the sequencer's initial state):
nothing counts as applied before the first command, so every clutch is newly synchronised
and engaged, and the electric start waits for C1's engagement tick to pass."""

from __future__ import annotations

from controller import Mode, SubState, SupervisoryController, load_calibration
from controller.compiled import CompiledCalibration
from controller.scenario import IdealActuators


def _first_ticks(name: str, n: int) -> list[tuple[SubState, tuple[float, float, float], bool]]:
    c = CompiledCalibration.from_calibration(load_calibration(name))
    ctl = SupervisoryController(c)
    act = IdealActuators(c)
    out = []
    for _ in range(n):
        cmd, diag = ctl.step(act.frame({"key_on": True}))
        act.answer(cmd, diag)
        assert diag.mode == Mode.STANDSTILL
        caps = (cmd.c0_capacity_cmd, cmd.c1_capacity_cmd, cmd.c2_capacity_cmd)
        out.append((SubState(diag.sub_state), caps, cmd.engine_start_request))
    return out


def test_conventional_key_on_engages_c1_then_cranks() -> None:
    assert _first_ticks("conventional", 3) == [
        (SubState.ENGAGING, (0.0, 1.0, 0.0), False),  # C1 newly applied: no starter yet
        (SubState.CRANKING, (0.0, 1.0, 0.0), True),
        (SubState.FIRING, (0.0, 1.0, 0.0), True),
    ]


def test_hybrid_key_on_synchronises_then_engages_then_engine_off() -> None:
    ticks = _first_ticks("baseline", 3)
    assert [t[0] for t in ticks] == [
        SubState.SYNCHRONISING,
        SubState.ENGAGING,
        SubState.ENGINE_OFF,
    ]
    assert ticks[0][1] == (0.0, 1.0, 1.0)  # C0 still to be synchronised
    assert ticks[1][1] == ticks[2][1] == (1.0, 1.0, 1.0)
    assert not any(t[2] for t in ticks)
