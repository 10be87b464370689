"""Engine start attempts (controller/starter.py) to the tick: crank for crank_timeout_s, pause
for retry_pause_s, max_attempts attempts, then ENGINE_NO_FIRE latches (docs/faults.md: the
starter's own retries, latched after the last attempt); a running engine resets the count,
a mode change ends the attempt in progress but keeps the count, a key cycle clears it."""

from __future__ import annotations

from controller import SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.fault_policy import FaultPolicy
from controller.modes import Fault
from controller.starter import Starter

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
CRANK, PAUSE, ACTIVE = SubState.CRANKING, SubState.RETRY_PAUSE, SubState.ACTIVE
NO_FIRE = int(Fault.ENGINE_NO_FIRE)


def _starter() -> tuple[Starter, FaultPolicy]:
    policy = FaultPolicy(C)
    return Starter(policy), policy


def _run(s: Starter, n: int, running: bool = False) -> list[SubState]:
    return [s.run(C, running) for _ in range(n)]


def _one_attempt(s: Starter) -> None:
    """A whole failed attempt from its first cranking tick: crank, time out, pause."""
    assert _run(s, C.crank_timeout_ticks) == [CRANK] * C.crank_timeout_ticks
    assert _run(s, C.retry_pause_ticks + 1) == [PAUSE] * (C.retry_pause_ticks + 1)


def test_calibration_gives_the_ticks_room() -> None:
    assert C.crank_timeout_ticks > 2 and C.retry_pause_ticks > 2 and C.max_attempts >= 2


def test_crank_timeout_then_pause_to_the_tick() -> None:
    s, policy = _starter()
    subs = _run(s, C.crank_timeout_ticks + 1 + C.retry_pause_ticks + 1)
    n_crank = C.crank_timeout_ticks
    # cranking exactly crank_timeout_ticks ticks; the next tick times out into the pause
    assert subs[:n_crank] == [CRANK] * n_crank
    assert subs[n_crank] is PAUSE and s.attempts == 1
    # the pause lasts retry_pause_ticks more ticks, then the next attempt cranks afresh
    assert subs[n_crank + 1 : n_crank + 1 + C.retry_pause_ticks] == [PAUSE] * C.retry_pause_ticks
    assert subs[-1] is CRANK
    assert policy.latched == 0 and policy.memory == 0
    # and the second attempt is as long as the first
    assert _run(s, C.crank_timeout_ticks - 1) == [CRANK] * (C.crank_timeout_ticks - 1)
    assert s.run(C, False) is PAUSE and s.attempts == 2


def test_no_fire_latches_after_the_last_attempt_not_before() -> None:
    s, policy = _starter()
    for k in range(1, C.max_attempts):
        _one_attempt(s)
        assert s.attempts == k and policy.latched & NO_FIRE == 0 and policy.active == 0
    assert _run(s, C.crank_timeout_ticks) == [CRANK] * C.crank_timeout_ticks
    assert policy.latched & NO_FIRE == 0
    assert s.run(C, False) is PAUSE  # the last attempt times out: latched now
    assert s.attempts == C.max_attempts
    assert policy.latched & NO_FIRE and policy.active & NO_FIRE
    assert policy.occurrences[Fault.ENGINE_NO_FIRE] == 1
    # given up: no more cranking, however long, until the key cycles
    assert set(_run(s, 3 * (C.crank_timeout_ticks + C.retry_pause_ticks))) == {PAUSE}
    assert policy.occurrences[Fault.ENGINE_NO_FIRE] == 1
    s.reset()
    assert s.attempts == 0 and s.run(C, False) is CRANK


def test_a_running_engine_resets_the_count() -> None:
    s, policy = _starter()
    for _ in range(C.max_attempts - 1):
        _one_attempt(s)
    assert s.run(C, True) is ACTIVE
    assert s.attempts == 0 and not s.pausing and s.ticks == 0
    # all max_attempts attempts again before the fault
    for _ in range(C.max_attempts - 1):
        _one_attempt(s)
        assert policy.latched == 0
    _run(s, C.crank_timeout_ticks)
    assert policy.latched == 0
    assert s.run(C, False) is PAUSE and policy.latched & NO_FIRE


def test_running_during_a_pause_ends_it() -> None:
    s, _ = _starter()
    _run(s, C.crank_timeout_ticks + 1)
    assert s.pausing
    _run(s, C.retry_pause_ticks // 2)
    assert s.run(C, True) is ACTIVE
    # stalls again: a fresh attempt of the full length at once
    assert _run(s, C.crank_timeout_ticks) == [CRANK] * C.crank_timeout_ticks
    assert s.run(C, False) is PAUSE and s.attempts == 1


def test_running_mid_crank_restarts_the_crank_timeout() -> None:
    s, _ = _starter()
    _run(s, C.crank_timeout_ticks - 1)
    assert s.run(C, True) is ACTIVE
    assert _run(s, C.crank_timeout_ticks) == [CRANK] * C.crank_timeout_ticks
    assert s.run(C, False) is PAUSE


def test_mode_change_ends_the_attempt_but_keeps_the_count() -> None:
    s, policy = _starter()
    _one_attempt(s)
    _run(s, C.crank_timeout_ticks // 2)
    s.on_mode_change()
    assert s.attempts == 1 and not s.pausing and s.ticks == 0
    assert _run(s, C.crank_timeout_ticks) == [CRANK] * C.crank_timeout_ticks
    assert s.run(C, False) is PAUSE and s.attempts == 2
    # mid-pause: the pause ends, the next attempt cranks at once
    _run(s, C.retry_pause_ticks // 2)
    s.on_mode_change()
    assert s.run(C, False) is CRANK and s.attempts == 2
    assert policy.latched == 0
