"""The clutch sequencer's phases to the tick and to the floating-point step
(controller/sequencer.py): the slip tolerance of each clutch both ways, no new engagement on a
substituted speed, the lock timeout and the retry back-off, the release phase from key-on, HOLD,
the interlock for every pair of clutches, ``sequenced``, and what a mode change starts afresh."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from test_output_guards import FRAME

from controller import SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.faults import FLOAT_FIELDS, FaultMonitor
from controller.modes import Clutch, Fault
from controller.sequencer import ClutchSequencer

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
OFF, ON, HOLD = Clutch.OFF, Clutch.ON, Clutch.HOLD
TOL = C.slip_tol_radps
S = SubState
# a frame with every clutch open and unpressurised, the bus at rest in gear: every slip zero
REST = replace(
    FRAME,
    vehicle_speed_mps=0.0,
    engine_speed_radps=0.0,
    pm_speed_radps=0.0,
    ring_speed_radps=0.0,
    carrier_speed_radps=0.0,
    c2_locked=False,
    engine_running=False,
)
# per clutch: the frame field that sets its slip (the other side at 0)
SLIP_FIELD = ("carrier_speed_radps", "engine_speed_radps", "pm_speed_radps")
LOCKED = ("c0_locked", "c1_locked", "c2_locked")
PRESSURE = ("c0_pressure_pa", "c1_pressure_pa", "c2_pressure_pa")


def _only(i: int, want: Clutch = ON) -> tuple[Clutch, Clutch, Clutch]:
    t = [OFF, OFF, OFF]
    t[i] = want
    return (t[0], t[1], t[2])


class _Seq:
    """A sequencer with its fault monitor and policy, ticked as the supervisor does."""

    def __init__(self) -> None:
        self.seq = ClutchSequencer()
        self.faults = FaultMonitor(C)
        self.policy = FaultPolicy(C)

    def tick(
        self,
        targets: tuple[Clutch, Clutch, Clutch],
        substituted: Any = (),  # channel indices (Any: the frame's keywords pass beside it)
        **frame: object,
    ) -> ClutchSequencer:
        f = replace(REST, **frame)  # type: ignore[arg-type]
        d = Derived()
        d.update(f, C)
        self.faults.substituted = substituted
        seq = self.seq
        seq.step(C, f, d, targets, self.faults, self.policy)
        seq.interlock()
        seq.prev = list(seq.cmd)  # as the output guards leave it
        return seq


def test_slip_tolerance_of_each_clutch_both_ways_to_the_float_step() -> None:
    for i in range(3):
        for sign in (1.0, -1.0):
            s = _Seq()
            seq = s.tick(_only(i), **{SLIP_FIELD[i]: sign * TOL})
            # applied; still synchronised on the tick it is applied
            assert seq.cmd[i] == 1.0 and seq.syncing == [j == i for j in range(3)], (i, sign)
            assert seq.phase is S.ENGAGING and not seq.sequenced
            s = _Seq()
            seq = s.tick(_only(i), **{SLIP_FIELD[i]: sign * math.nextafter(TOL, 1.0e9)})
            assert seq.cmd == [0.0, 0.0, 0.0], (i, sign)
            assert seq.syncing == [j == i for j in range(3)]
            assert seq.phase is S.SYNCHRONISING and not seq.sequenced, (i, sign)


def test_c0_never_applied_in_neutral() -> None:
    seq = _Seq().tick(_only(0), gear=0)
    assert seq.cmd[0] == 0.0 and seq.syncing[0] and not seq.sequenced


def test_no_new_engagement_on_a_substituted_slip_speed() -> None:
    channels = (
        ("carrier_speed_radps", "vehicle_speed_mps"),
        ("engine_speed_radps", "carrier_speed_radps"),
        ("pm_speed_radps", "ring_speed_radps"),
    )
    for i in range(3):
        for name in channels[i]:
            seq = _Seq().tick(_only(i), substituted=(FLOAT_FIELDS.index(name),))
            assert seq.cmd[i] == 0.0 and seq.syncing[i], (i, name)
            assert seq.phase is S.SYNCHRONISING
        # a substituted speed of no concern to this clutch does not hold it back
        other = next(n for n in FLOAT_FIELDS if all(n not in ch for ch in channels[i : i + 1]))
        seq = _Seq().tick(_only(i), substituted=(FLOAT_FIELDS.index(other),))
        assert seq.cmd[i] == 1.0 and seq.phase is S.ENGAGING, (i, other)
        # nor, once applied, does a substituted speed drop it
        s = _Seq()
        s.tick(_only(i))
        seq = s.tick(_only(i), substituted=(FLOAT_FIELDS.index(channels[i][0]),))
        assert seq.cmd[i] == 1.0 and seq.phase is S.ENGAGING


def _timeline(s: _Seq, i: int, n: int, **frame: object) -> list[tuple[float, SubState, bool]]:
    out = []
    for _ in range(n):
        seq = s.tick(_only(i), **frame)
        out.append((seq.cmd[i], seq.phase, seq.sequenced))
    return out


def test_lock_timeout_and_retry_backoffs_to_the_tick() -> None:
    L, B = C.lock_timeout_ticks, C.clutch_backoff_ticks
    assert C.clutch_retries == 2 and L > 2 and B > 2
    for i in range(3):
        s = _Seq()
        engaging = (1.0, S.ENGAGING, True)
        applied = [(1.0, S.ENGAGING, False)] + [engaging] * (L - 1)  # synchronised on tick 1
        retry = (0.0, S.CLUTCH_RETRY, False)
        # applied at once (in sync), never locks: engaging for L ticks, then released for a
        # back-off of B ticks and the timeout tick itself, then applied afresh
        assert _timeline(s, i, L) == applied
        assert _timeline(s, i, 1 + B) == [retry] * (1 + B)
        assert _timeline(s, i, L) == applied
        # the second back-off is twice as long
        assert _timeline(s, i, 1 + 2 * B) == [retry] * (1 + 2 * B)
        assert _timeline(s, i, L) == applied
        assert s.policy.occurrences[Fault(16 << i)] == 0 and not s.policy.hydraulics_inhibited
        # the retries spent: one occurrence, engine only for a while, the clutch kept applied
        assert _timeline(s, i, 1) == [engaging]
        assert s.policy.occurrences[Fault(16 << i)] == 1 and s.policy.hydraulics_inhibited


def test_a_lock_restarts_the_timeout_and_the_retries() -> None:
    L, B = C.lock_timeout_ticks, C.clutch_backoff_ticks
    for i in range(3):
        s = _Seq()
        _timeline(s, i, L + 1 + B)  # one timeout and its back-off
        _timeline(s, i, L - 1)
        seq = s.tick(_only(i), **{LOCKED[i]: True})  # it locks
        assert seq.cmd[i] == 1.0 and seq.phase is S.ACTIVE and seq.sequenced
        # slips again: a full lock timeout, and the first back-off again (not the doubled one)
        assert _timeline(s, i, L) == [(1.0, S.ENGAGING, True)] * L
        assert _timeline(s, i, 1 + B) == [(0.0, S.CLUTCH_RETRY, False)] * (1 + B)
        assert s.tick(_only(i)).cmd[i] == 1.0


def test_a_mode_change_restarts_the_lock_timeout_and_ends_a_backoff() -> None:
    L, B = C.lock_timeout_ticks, C.clutch_backoff_ticks
    for i in range(3):
        s = _Seq()
        _timeline(s, i, L - 1)
        s.seq.on_mode_change()
        # a full lock timeout from the mode change, to the tick
        assert _timeline(s, i, L) == [(1.0, S.ENGAGING, True)] * L, i
        assert _timeline(s, i, 1) == [(0.0, S.CLUTCH_RETRY, False)], i
        _timeline(s, i, B // 2)  # half-way through the back-off
        s.seq.on_mode_change()
        assert s.tick(_only(i)).cmd[i] == 1.0, i  # synchronised and applied at once


def test_a_mode_change_restarts_the_release_timeout() -> None:
    for j in range(3):
        i = (j + 1) % 3
        s = _Seq()
        for _ in range(C.release_timeout_ticks // 2):
            assert s.tick(_only(i), **{PRESSURE[j]: 2.0e6}).releasing
        s.seq.on_mode_change()
        n = 0
        while not s.tick(_only(i), **{PRESSURE[j]: 2.0e6}).cmd[i]:
            n += 1
            assert n < 10 * C.release_timeout_ticks
        assert n == C.release_timeout_ticks - 1, j


def test_c0_synchronised_and_applied_in_an_overall_ratio_below_one() -> None:
    # gear ratios down to 0.3 and a final drive of 1 are valid: an overall ratio of 0.5
    c = replace(C, gear_ratios=(0.5,) * len(C.gear_ratios), final_drive=1.0)
    f = REST
    d = Derived()
    d.update(f, c)
    assert d.ratio == 0.5
    seq = ClutchSequencer()
    seq.step(c, f, d, _only(0), FaultMonitor(c), FaultPolicy(c))
    assert seq.cmd[0] == 1.0 and seq.phase is S.ENGAGING


def test_release_from_key_on_counted_to_the_tick() -> None:
    """A fresh sequencer: a clutch to release with its pressure up holds every engagement back
    for release_timeout_s exactly, as after any other release."""
    for j in range(3):
        s = _Seq()
        i = (j + 1) % 3
        targets = _only(i)
        n = 0
        while True:
            seq = s.tick(targets, **{PRESSURE[j]: 2.0e6})
            if seq.cmd[i] > 0.0:
                break
            assert seq.phase is S.RELEASING and seq.releasing and not seq.sequenced
            n += 1
            assert n < 10 * C.release_timeout_ticks
        assert n == C.release_timeout_ticks - 1, j


def test_release_pressure_edge_of_each_clutch() -> None:
    for j in range(3):
        i = (j + 1) % 3
        seq = _Seq().tick(_only(i), **{PRESSURE[j]: C.release_pa})
        assert not seq.releasing and seq.cmd[i] == 1.0, j
        seq = _Seq().tick(_only(i), **{PRESSURE[j]: math.nextafter(C.release_pa, 1.0e9)})
        assert seq.releasing and seq.cmd[i] == 0.0 and seq.phase is S.RELEASING, j


def test_while_releasing_only_clutches_already_applied_stay() -> None:
    for j in range(3):
        i, k = (j + 1) % 3, (j + 2) % 3
        targets = [ON, ON, ON]
        targets[j] = OFF
        t = (targets[0], targets[1], targets[2])
        # i applied last tick, k locked (never commanded here), j's pressure up
        s = _Seq()
        s.seq.prev = [0.0, 0.0, 0.0]
        s.seq.prev[i] = 1.0
        seq = s.tick(t, **{PRESSURE[j]: 2.0e6, LOCKED[k]: True})
        assert seq.releasing and seq.cmd[i] == 1.0 and seq.cmd[k] == 1.0 and seq.cmd[j] == 0.0
        # neither applied nor locked: not newly applied during the release, even in sync
        s = _Seq()
        seq = s.tick(t, **{PRESSURE[j]: 2.0e6})
        assert seq.releasing and seq.cmd == [0.0, 0.0, 0.0], j


def test_hold_keeps_a_locked_or_applied_clutch_in_tolerance_never_engages() -> None:
    for i in range(3):
        t = _only(i, HOLD)
        # not applied, in sync: never newly engaged
        seq = _Seq().tick(t)
        assert seq.cmd[i] == 0.0 and seq.sequenced and seq.phase is S.ACTIVE
        # locked: kept
        assert _Seq().tick(t, **{LOCKED[i]: True}).cmd[i] == 1.0
        # applied last tick, slip at the tolerance (both signs): kept; beyond it: let go
        for sign in (1.0, -1.0):
            s = _Seq()
            s.seq.prev[i] = 1.0
            assert s.tick(t, **{SLIP_FIELD[i]: sign * TOL}).cmd[i] == 1.0, (i, sign)
            s = _Seq()
            s.seq.prev[i] = 1.0
            beyond = sign * math.nextafter(TOL, 1.0e9)
            assert s.tick(t, **{SLIP_FIELD[i]: beyond}).cmd[i] == 0.0, (i, sign)


def test_a_hold_clutch_not_kept_is_released_as_an_off_one() -> None:
    """HOLD lets go of a clutch it does not keep; while its pressure is still up that is a
    release like OFF's: nothing else is newly applied. Engine drive's crawl bridge asked C2
    HOLD the tick after C2 was let go, and the release was not counted: C0 was newly applied 2
    ticks into it (test_controller_stateful)."""
    for i in range(3):
        for k in range(3):
            if k == i:
                continue
            t = [OFF, OFF, OFF]
            t[i] = HOLD
            t[k] = ON
            targets = (t[0], t[1], t[2])
            # let go last tick (not locked, not applied), pressure still up: releasing
            s = _Seq()
            seq = s.tick(targets, **{PRESSURE[i]: 2.0e6})
            assert seq.releasing and seq.phase is S.RELEASING, (i, k)
            assert seq.cmd[i] == 0.0 and seq.cmd[k] == 0.0, (i, k)  # k in sync, held back
            # pressure down: released, k engages
            seq = s.tick(targets)
            assert not seq.releasing and seq.cmd[i] == 0.0 and seq.cmd[k] == 1.0, (i, k)


def test_interlock_holds_back_an_engagement_in_a_releasing_tick_for_every_pair() -> None:
    for j in range(3):  # released this tick
        for k in range(3):  # newly engaged this tick
            if j == k:
                continue
            m = 3 - j - k  # applied before and kept
            seq = ClutchSequencer()
            seq.prev = [0.0, 0.0, 0.0]
            seq.prev[j] = seq.prev[m] = 1.0
            seq.cmd = [0.0, 0.0, 0.0]
            seq.cmd[k] = seq.cmd[m] = 1.0
            seq.interlock()
            assert seq.cmd[k] == 0.0 and seq.cmd[m] == 1.0 and seq.cmd[j] == 0.0, (j, k)
    # nothing released: engagements go through
    for k in range(3):
        seq = ClutchSequencer()
        seq.prev = [1.0 if n != k else 0.0 for n in range(3)]
        seq.cmd = [1.0, 1.0, 1.0]
        seq.interlock()
        assert seq.cmd == [1.0, 1.0, 1.0], k
    # a slipping launch clutch brought down (not released) is no release
    seq = ClutchSequencer()
    seq.prev = [0.4, 0.0, 0.0]
    seq.cmd = [0.1, 1.0, 1.0]
    seq.interlock()
    assert seq.cmd == [0.1, 1.0, 1.0]


def test_sequenced_only_with_nothing_releasing_syncing_or_backing_off() -> None:
    s = _Seq()
    assert not s.tick((ON, ON, ON)).sequenced  # applied this tick, still synchronised
    assert s.tick((ON, ON, ON)).sequenced
    for i in range(3):
        seq = _Seq().tick(_only(i), **{SLIP_FIELD[i]: 3.0 * TOL})
        assert not seq.sequenced and seq.syncing[i]


def test_a_one_tick_backoff_still_releases_on_the_timeout_tick() -> None:
    # the shortest back-off the calibration gives (clutch_retry_backoff_s down to one tick)
    c = replace(C, clutch_backoff_ticks=1)
    L = c.lock_timeout_ticks
    seq, faults, policy = ClutchSequencer(), FaultMonitor(c), FaultPolicy(c)
    out = []
    for _ in range(L + 3):
        d = Derived()
        d.update(REST, c)
        seq.step(c, REST, d, _only(2), faults, policy)
        seq.prev = list(seq.cmd)
        out.append((seq.cmd[2], seq.phase))
    assert out[L - 1] == (1.0, S.ENGAGING)
    # the timeout tick and the one back-off tick released, then applied afresh
    assert out[L : L + 2] == [(0.0, S.CLUTCH_RETRY)] * 2
    assert out[L + 2] == (1.0, S.ENGAGING)
