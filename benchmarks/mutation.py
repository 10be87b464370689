"""Mutation strength of the controller tests and the scenario files (cosmic-ray).

    ./run pip install -e '.[mutation]'                      # once: cosmic-ray, a dev extra
    ./run python benchmarks/mutation.py --workers 2 --json out/mutation.json   # every mutant
    ./run python benchmarks/mutation.py --sample-total 90 --seed 16 --json out/mutation.json
    ./run python benchmarks/mutation.py --rerun out/mutation.json --tests NEW_TEST_FILES...

What it mutates, in a scratch copy of the committed tree (``git archive HEAD``; the checkout is
never touched):

- ``controller/guards.py``, ``controller/faults.py`` and the supervisor's modules with
  cosmic-ray's operators, restricted to the single-point faults an engineer makes: a comparison
  flipped or its boundary moved (``<`` to ``<=`` or ``>=``), a ``not`` added or dropped, ``and``
  for ``or`` and back, ``True`` for ``False`` and back, a number changed (cosmic-ray's number
  replacer: +/- 1);
- the transition table (``controller/machine.py``, ``TRANSITIONS``) with operators of its
  own, since a table is data to cosmic-ray: two rows that share a source swapped (priority),
  one guard condition dropped from a row.

Each mutant runs the behaviour tests listed in ``TESTS`` (below; ``-x``; the files that import
the mutated module first, then the others; ``test_controller_scenarios.py`` runs every scenario
file of ``examples/scenarios``; the stateful test in its dev profile), not the README-chart or
law-table checks, which do not count, nor the closed-loop bench tests. A mutant is *killed* when
a test fails, *survived* when all pass, *incompetent* when the mutated code cannot even be
imported or the run times out (counted apart, as cosmic-ray does). Survivors listed in
``EQUIVALENT`` (below, with the reason) are equivalent: no behaviour can tell them apart. The
figure: killed / (killed + survived - equivalent).
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import math
import os
import queue
import random
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COPY = ["controller", "calibrations", "tests/controller_tests", "examples", "benchmarks", "docs"]
COPY_FILES = ["pyproject.toml", "README.md"]
# the supervisor is split into its parts (issue 18): the mode loop and each part it calls
MODULES = [
    "controller/guards.py",
    "controller/faults.py",
    "controller/supervisor.py",
    "controller/sequencer.py",
    "controller/synchronisers.py",
    "controller/control_laws.py",
    "controller/launch.py",
    "controller/output_guards.py",
    "controller/shifting.py",
    "controller/starter.py",
    "controller/fault_policy.py",
    "controller/hill_hold.py",
]
TABLE = "controller/machine.py"
# cosmic-ray operators kept: the single-point faults an engineer makes (see the docstring)
KEEP = re.compile(
    r"core/(ReplaceComparisonOperator_(Lt_LtE|LtE_Lt|Gt_GtE|GtE_Gt|Lt_GtE|GtE_Lt|Gt_LtE|LtE_Gt)"
    r"|AddNot|ReplaceUnaryOperator_Delete_Not|ReplaceAndWithOr|ReplaceOrWithAnd"
    r"|ReplaceTrueWithFalse|ReplaceFalseWithTrue|NumberReplacer)$"
)
# The fastest killers first, with -x (after the files that import the mutated module): a killed
# mutant costs the tests up to the first failure, a survivor the whole list. The closed-loop bench
# tests are not run (they killed none of the survivors of the hand-run campaign); the README
# chart and law-table checks do not count.
TESTS = [
    "tests/controller_tests/test_output_guards.py",
    "tests/controller_tests/test_guard_edges.py",
    "tests/controller_tests/test_control_laws_balance.py",
    "tests/controller_tests/test_standstill_policy.py",
    "tests/controller_tests/test_engine_drive_restart.py",
    "tests/controller_tests/test_hill_hold.py",
    "tests/controller_tests/test_launch_clutch.py",
    "tests/controller_tests/test_fault_policy_counts.py",
    "tests/controller_tests/test_synchronisers.py",
    "tests/controller_tests/test_key_on_sequence.py",
    "tests/controller_tests/test_release_timeout.py",
    "tests/controller_tests/test_fault_ranges.py",
    "tests/controller_tests/test_fault_reaction.py",
    "tests/controller_tests/test_no_false_faults_rules.py",
    "tests/controller_tests/test_shift_unloading.py",
    "tests/controller_tests/test_braking_entry_conditions.py",
    "tests/controller_tests/test_braking_guard_edges.py",
    "tests/controller_tests/test_c1_reconnect_rule.py",
    "tests/controller_tests/test_clutch_sequencing_phases.py",
    "tests/controller_tests/test_command_constructor.py",
    "tests/controller_tests/test_controller_runs_the_synchronisers.py",
    "tests/controller_tests/test_drive_guard_edges.py",
    "tests/controller_tests/test_drive_row_conditions.py",
    "tests/controller_tests/test_engine_drive_law.py",
    "tests/controller_tests/test_engine_start_attempts.py",
    "tests/controller_tests/test_fault_gear_signal.py",
    "tests/controller_tests/test_fault_policy_latching.py",
    "tests/controller_tests/test_fault_rates_and_limits.py",
    "tests/controller_tests/test_fault_sanitised_frame.py",
    "tests/controller_tests/test_frozen_detector_conditions.py",
    "tests/controller_tests/test_hill_hold_drive_estimate.py",
    "tests/controller_tests/test_hill_hold_hop_and_rollback.py",
    "tests/controller_tests/test_hill_hold_in_the_controller.py",
    "tests/controller_tests/test_hold_and_start_laws.py",
    "tests/controller_tests/test_hybrid_drive_law.py",
    "tests/controller_tests/test_key_cycle_start_attempts.py",
    "tests/controller_tests/test_launch_capacity.py",
    "tests/controller_tests/test_launch_clutch_pedal_band.py",
    "tests/controller_tests/test_output_guard_small_commands.py",
    "tests/controller_tests/test_regen_law_limits.py",
    "tests/controller_tests/test_reset_clears_pm_displacement.py",
    "tests/controller_tests/test_shift_gate_without_lag.py",
    "tests/controller_tests/test_standstill_dwell.py",
    "tests/controller_tests/test_standstill_engine_decisions.py",
    "tests/controller_tests/test_synchroniser_laws.py",
    "tests/controller_tests/test_tier_change_conditions.py",
    "tests/controller_tests/test_transition_priority.py",
    "tests/controller_tests/test_controller_edges.py",
    "tests/controller_tests/test_controller_scenarios.py",
    "tests/controller_tests/test_controller_units.py",
    "tests/controller_tests/test_controller_calibration.py",
    "tests/controller_tests/test_scenario_file.py",
    "tests/controller_tests/test_controller_stateful.py",
]
TEST_COMMAND = f"{sys.executable} -m pytest -x -q -p no:cacheprovider " + " ".join(TESTS)
# the stateful test in its quicker profile (30 examples x 30 steps, derandomized)
# HHB_NATIVE=0: the pure-Python controller, whatever is compiled (a mutant is a source edit; the
# stale-build check of controller._native would also refuse the build, this says so outright)
TEST_ENV = {"HHB_HYPOTHESIS_PROFILE": "hhb-controller-dev", "HHB_NATIVE": "0"}
# (module, operator, enclosing definition, the mutated line's text stripped) -> why no behaviour
# can tell the mutant apart
EQUIVALENT: dict[tuple[str, str, str, str], str] = {
    ("controller/faults.py", "core/NumberReplacer", "__init__", "self._frozen_v = 0"): (
        "the first step has no previous speed (pv is None) and sets the counter to 0 before "
        "it is read: its initial value is never used"
    ),
    ("controller/faults.py", "core/NumberReplacer", "__init__", "self._frozen_p = 0"): (
        "as _frozen_v: overwritten on the first step before it is read"
    ),
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_GtE_Gt",
        "step",
        "n_frozen = self._frozen_v if self._frozen_v >= self._frozen_p else self._frozen_p",
    ): "the larger of two counters: when they are equal either branch gives the same value",
    (
        "controller/control_laws.py",
        "core/ReplaceFalseWithTrue",
        "__init__",
        "self.engine_wanted = False",
    ): ("StandstillPolicy.decide sets engine_wanted on every tick before anything reads it"),
    **{
        ("controller/faults.py", "core/NumberReplacer", "", line): (
            "a valid bound moved inwards by 1 where it equals the nominal bound: a value is "
            "checked against the nominal range first and passed on when inside it, so the "
            "valid bound is only ever compared with values already outside the nominal one "
            "(the outward move, and every other number of the row, are killed by "
            "test_fault_ranges)"
        )
        for line in (
            '("c0_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("c1_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("c2_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),',
            '("accumulator_pressure_pa", -0.2e6, 45.0e6, 0.0, 45.0e6, 0.0),',
            '("pm_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),',
            '("ring_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),',
            '("carrier_speed_radps", -50.0, 320.0, -50.0, 320.0, 0.0),',
            '("accumulator_gas_temperature_k", 200.0, 450.0, 200.0, 450.0, 300.0),',
            '("engine_speed_radps", -20.0, 320.0, 0.0, 320.0, 0.0),',
            '("vehicle_speed_mps", -0.5, 40.0, 0.0, 40.0, 0.0),',
        )
    },
    (
        "controller/control_laws.py",
        "core/ReplaceFalseWithTrue",
        "decide",
        "hydraulics_inhibited: bool = False,",
    ): (
        "the default of StandstillPolicy.decide: the supervisor, its only caller in the "
        "controller, always passes the fault policy's value"
    ),
    **{
        ("controller/sequencer.py", "core/NumberReplacer", "reset", line): (
            "ClutchSequencer.reset's lock-wait / back-off counters: they count only for "
            "clutches a mode wants ON, OFF (the mode reset leaves the controller in) wants none, "
            "and every transition out of it calls on_mode_change, which zeroes them first"
        )
        for line in ("self.wait = [0, 0, 0]", "self.backoff = [0, 0, 0]")
    },
    (
        "controller/faults.py",
        "core/NumberReplacer",
        "__init__",
        "self.n = 0  # samples in the window (0: no window)",
    ): (
        "_FrozenWindow's initial count: a monitor's first step has no previous sample (pv, pp "
        "None), so it calls stop(), which sets n = 0 before any sample is taken"
    ),
    **{
        (
            "controller/faults.py",
            "core/NumberReplacer",
            where,
            "overspeed = (wpm if wpm >= 0.0 else -wpm) > c.pm_overspeed_radps",
        ): (
            "the P/M speed's magnitude with the sign test moved to +-1: only speeds within "
            "1 rad/s of zero change, and they stay far below any over-speed limit the "
            "calibration allows (500 rpm and up)"
        )
        for where in ("step", "_check_limits")  # before and after issue 18's split
    },
    **{
        ("controller/output_guards.py", op, where, line): (
            "a clamp's boundary moved (<= to <, >= to >): at the bound itself both branches "
            "give the bound (NaN still goes to the lower bound)"
        )
        for op in (
            "core/ReplaceComparisonOperator_LtE_Lt",
            "core/ReplaceComparisonOperator_GtE_Gt",
        )
        for where, line in (
            ("clamp", "if x >= lo:"),
            ("clamp", "return x if x <= hi else hi"),
            ("guard_outputs", "x = (x if x <= 1.0 else 1.0) if x >= -1.0 else -1.0"),
            (
                "guard_outputs",
                "throttle = (throttle if throttle <= 1.0 else 1.0) if throttle >= 0.0 else 0.0",
            ),
            (
                "guard_outputs",
                "friction = (friction if friction <= fmax else fmax) if friction >= 0.0 else 0.0",
            ),
            ("guard_outputs", "c0 = cmd[0] = (c0 if c0 <= 1.0 else 1.0) if c0 >= 0.0 else 0.0"),
            ("guard_outputs", "c1 = cmd[1] = (c1 if c1 <= 1.0 else 1.0) if c1 >= 0.0 else 0.0"),
            ("guard_outputs", "c2 = cmd[2] = (c2 if c2 <= 1.0 else 1.0) if c2 >= 0.0 else 0.0"),
        )
    },
    ("controller/sequencer.py", "core/NumberReplacer", "reset", "self.prev = [0.0, 0.0, 0.0]"): (
        "one initial command moved to -1.0 (the +1.0 moves are killed by "
        "test_key_on_sequence): every use of prev asks whether it is > 0.0 (same as 0.0), "
        "and the interlock's == 0.0 only matters in a tick that releases a clutch, which the "
        "first tick cannot (nothing is applied before it); the output guards overwrite prev "
        "at the end of that tick"
    ),
    **{
        ("controller/sequencer.py", "core/NumberReplacer", where, "cmd[i] = 1.0"): (
            "a clutch commanded 2.0 instead of 1.0 (the 0.0 move is killed: it never engages): "
            "the output guards clamp every capacity into [0, 1] before it leaves the "
            "controller, and nothing in between asks more than whether it is > 0.0"
        )
        for where in ("step", "_release", "_engage")  # before and after issue 18's split
    },
    (TABLE, "table/SwapRows", "", "hydraulic_restart <-> engine_launch"): (
        "hydraulic_restart needs the engine stopped, engine_launch needs it running: they never "
        "hold together, so their order cannot matter"
    ),
    # controller/faults.py and controller/fault_policy.py (issue 16)
    **{
        (
            "controller/faults.py",
            op,
            "step",
            "if type(gear) is not int or not 0 <= gear <= c.n_gears:  # the usual tick skips this",
        ): (
            "the gear's fast path made stricter (neutral or top gear no longer in it): such an "
            "int gear goes through _sanitise_gear, which returns it unchanged with missing, "
            "out_of_range and changed all False, exactly what the fast path gives"
        )
        for op in (
            "core/NumberReplacer",  # 0 <= gear to 1 <= gear (the -1 move is killed)
            "core/ReplaceComparisonOperator_LtE_Lt",  # either bound made strict
        )
    },
    (
        "controller/fault_policy.py",
        "core/NumberReplacer",
        "__init__",
        "self._quiet = {f: 0 for f in _SENSOR_BITS}  # ticks each active fault's condition absent",
    ): (
        "the initial quiet counts (moved to 1 or -1): a count is read only for a healable bit that "
        "is active and not latched, a healable bit becomes active only through a new confirmation "
        "in step, and that sets its count to 0 first"
    ),
    # note: line 114 (the pending branch of the healing loop) has the same text; its two
    # NumberReplacer mutants are killed (test_fault_reaction, test_fault_policy_latching), so the
    # key only ever marks line 104's
    ("controller/fault_policy.py", "core/NumberReplacer", "step", "self._quiet[f] = 0"): (
        "the quiet count set at a new confirmation (line 104, moved to 1 or -1): the monitor's "
        "confirmed bits are always pending too (FaultMonitor sets both together), so in the same "
        "tick the healing loop finds the bit pending and sets the count to 0 again before it is "
        "read; the supervisor is the only caller and always passes the monitor's two masks"
    ),
    ("controller/fault_policy.py", "core/NumberReplacer", "__init__", "self._inhibit_ticks = 0"): (
        "the initial inhibition count moved to -1 (the +1 move is killed): the count is only read "
        "as > 0 (hydraulics_inhibited, the decrement's test), where -1 and 0 agree, and "
        "clutch_timeout overwrites it with degrade_ticks before it can be positive"
    ),
    **{
        ("controller/fault_policy.py", op, "step", "if self._inhibit_ticks > 0:"): (
            "the decrement's test moved to >= 0 / > -1: the count goes on down past 0 (-1, -2, "
            "...; Python ints do not wrap), but it is only ever read as > 0, where every "
            "non-positive value agrees, and clutch_timeout overwrites it with degrade_ticks"
        )
        for op in ("core/NumberReplacer", "core/ReplaceComparisonOperator_Gt_GtE")
    },
    **{
        ("controller/faults.py", "core/NumberReplacer", "__init__", line): (
            "_FrozenWindow's initial start / witness range (moved to +-1): sample() reads them "
            "only once n > 0, and the sample that makes n > 0 (n == 0) sets start, lo and hi "
            "first; stop() reads start only while held, and held is set only after samples"
        )
        for line in (
            "self.start = 0.0  # the channel's value at the window's start",
            "self.lo = 0.0  # witness range over the window",
            "self.hi = 0.0",
        )
    },
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "sample",
        "if witness < self.lo:",
    ): (
        "the witness range's low end updated also on equality: it is then set to the value it "
        "already has (and an equal witness is not above hi either, so the elif is not missed)"
    ),
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_Gt_GtE",
        "sample",
        "elif witness > self.hi:",
    ): ("the witness range's high end updated also on equality: set to the value it already has"),
    (
        "controller/faults.py",
        "core/NumberReplacer",
        "_check_frozen",
        "fp.sample(pa, c.frozen_tol_pa, 0.0)",
    ): (
        "the pressure window's witness (moved to +-1): the pressure check needs no witness range, "
        "only fv's lo and hi are ever read (fv.hi - fv.lo), fp's are written and never read"
    ),
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_GtE_Gt",
        "_check_limits",
        "overspeed = (wpm if wpm >= 0.0 else -wpm) > c.pm_overspeed_radps",
    ): (
        "the magnitude's sign test made strict: only wpm == 0.0 changes branch, where -wpm is "
        "-0.0 instead of 0.0, and neither is above any over-speed limit (500 rpm and up)"
    ),
    (
        "controller/faults.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "_sanitise_channels",
        "values[i] = nlo if x < nlo else nhi",
    ): (
        "the clamp's choice of bound with x <= nlo: a value reaches this line only when it failed "
        "nlo <= x <= nhi and is finite, so it is either below nlo or above nhi, never equal to nlo"
    ),
    **{
        ("controller/faults.py", "core/NumberReplacer", "__init__", line): (
            "FaultMonitor's initial masks (moved to +-1): step() sets pending and confirmed to 0 "
            "first thing, and the supervisor reads them only after step()"
        )
        for line in ("self.confirmed = 0", "self.pending = 0")
    },
    ("controller/faults.py", "core/NumberReplacer", "__init__", "self._last_gear_window = 0"): (
        "the window's gear before the first step (moved to +-1): on the first step there is no "
        "previous speed (prev is None), so the speed check's conjunction fails before the gear "
        "comparison, and the step then sets it to this tick's gear"
    ),
    # Not listed, on purpose: controller/faults.py _nominal_check line 73 (NumberReplacer 122-125,
    # the all-nominal fast path made stricter). Today they are killed only through the strict
    # xfail of test_fault_gear_signal (a whole float gear is passed on as a float on the fast path,
    # and as an int on the slow one). Once that bug is fixed they become equivalent: the slow path
    # gives the same values and flags for an all-nominal frame.
    # controller/guards.py, the table and controller/supervisor.py (issue 16)
    ("controller/guards.py", "core/NumberReplacer", "_hybrid_engine_nm", "return 0.0"): (
        "the engine share in neutral (or an out-of-range gear) moved from 0 to -1 N m: its "
        "only readers compare it with limits that are never negative (te <= / > 1.1 x "
        "hybrid_max_engine_torque_nm >= 0, beta x te <= / > the P/M's ring torque >= 0), so "
        "-1 and 0 fall on the same side of every one (the +1 move is killed by "
        "test_drive_guard_edges with the lowest engine torque limit)"
    ),
    (
        "controller/supervisor.py",
        "core/ReplaceOrWithAnd",
        "_fire",
        "if not ok or self._fired != trigger:  # guards are pure: cannot happen",
    ): (
        "a defensive check that never fires: the machine re-evaluates, for the same state, "
        "the same pure guards on the same frame, calibration and timers that the supervisor's "
        "loop has just found all true, so ok is True and the after-hook has reported this "
        "trigger; with 'and' it would raise only in that impossible case too"
    ),
    **{
        ("controller/supervisor.py", op, "_fire", line): (
            "the key-off reset of a Timers field moved: step() reassigns it from the fault "
            "policy (reset just before, so 0 / False) later in the same tick, before the "
            "diagnostics and before anything reads it (this tick's mode functions got the "
            "'inhibited' read before the machine), and again at the start of every tick"
        )
        for op, line in (
            ("core/NumberReplacer", "t.active_faults = 0"),
            ("core/ReplaceFalseWithTrue", "t.hydraulics_inhibited = False"),
        )
    },
    (TABLE, "table/SwapRows", "", "fault_to_limp_home <-> limp_home_recovered"): (
        "the rows share no source state (fault_to_limp_home's sources exclude LIMP_HOME, the "
        "only source of limp_home_recovered; they look shared only because M.LIMP_HOME is "
        "named in the first's source expression): every state's row order is unchanged"
    ),
    (TABLE, "table/SwapRows", "", "brake_high_tier_c1_kept <-> brake_middle_tier"): (
        "brake_high_tier_c1_kept needs c1_not_relockable, brake_middle_tier needs "
        "c1_relockable, its negation on the same frame: they never hold together"
    ),
    (TABLE, "table/SwapRows", "", "hydraulic_drive_ends <-> hydraulic_drive_ends_at_crawl"): (
        "hydraulic_drive_ends needs engine_can_fire and engine_can_run_coupled; "
        "dynamic_start_out_of_reach (the other's) is 'not engine_can_run_coupled, or below "
        "the stop speed and not engine_can_fire', false whenever both of those hold: they "
        "never hold together"
    ),
    (
        "controller/supervisor.py",
        "core/ReplaceComparisonOperator_Gt_GtE",
        "_hold",
        "if hold > o.friction:",
    ): (
        "taking the larger of the hold and the law's friction: when they are equal either "
        "branch leaves the same value"
    ),
    (
        "controller/supervisor.py",
        "core/ReplaceComparisonOperator_Gt_GtE",
        "_drive_wheel_nm",
        "carrier = c0_nm if carrier > c0_nm else carrier",
    ): "the lesser of two torques: when they are equal either branch gives the same value",
    (
        "controller/supervisor.py",
        "core/ReplaceComparisonOperator_LtE_Lt",
        "_drive_wheel_nm",
        "if last is None or d.ratio <= 0.0 or last.c0_capacity_cmd <= 0.0:",
    ): (
        "'d.ratio < 0.0' (occurrence 0): the ratio is never negative, and in neutral (0) the "
        "estimate goes on to carrier x 0 x eta = +-0.0, which the hill hold compares as 0 "
        "(the c0_capacity_cmd < 0.0 mutant of the same line, occurrence 1, is killed by "
        "test_hill_hold_drive_estimate)"
    ),
    (
        "controller/supervisor.py",
        "core/NumberReplacer",
        "_drive_wheel_nm",
        "if last is None or d.ratio <= 0.0 or last.c0_capacity_cmd <= 0.0:",
    ): (
        "'d.ratio <= -1.0' (occurrence 17): as the < 0.0 move, neutral goes on to carrier x 0 "
        "= +-0.0 (the other three moves of the line, 16, 18, 19, are killed by "
        "test_hill_hold_drive_estimate)"
    ),
    # controller/control_laws.py and controller/launch.py (issue 16)
    (
        "controller/control_laws.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "hybrid_drive",
        "if w_target < c.idle_radps:",
    ): (
        "a clamp's boundary moved (< to <=): at w_target == idle both branches give idle (the "
        "operating line starts at or above idle, a cross-field check, so only that value meets it)"
    ),
    (
        "controller/control_laws.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "hybrid_drive",
        "o.throttle_sync = engine_governor(c, c.idle_radps if we < c.idle_radps else we, we)",
    ): "a clamp's boundary moved (< to <=): at we == idle both branches give idle",
    **{
        ("controller/control_laws.py", "core/ReplaceComparisonOperator_Gt_GtE", where, line): (
            "a clamp's boundary moved (> to >=): when the ring torque equals its limit both "
            "branches give the limit"
        )
        for where, line in (
            ("regen_c1_open", "if ring_nm > reaction:"),
            ("regen_c1_open", "if ring_nm > kdp:"),
            ("regen_c1_locked", "if ring_nm > kdp:"),
        )
    },
    (
        "controller/control_laws.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "regen_c1_locked",
        "if ring_nm < 0.0:",
    ): (
        "a clamp's boundary moved (< to <=): at ring_nm == 0.0 both branches give 0.0 (a "
        "difference of floats is never -0.0 unless both are, and -0.0 == 0.0 gives the same x)"
    ),
    (
        "controller/launch.py",
        "core/NumberReplacer",
        "c0_launch",
        "if prev > 0.0 and f.engine_running and we < 1.1 * c.stall_radps:",
    ): (
        "prev > 0.0 moved to prev > -1.0 (the other moves on this line, of 1.1 and to "
        "prev > 1.0, are killed by test_launch_capacity / test_launch_clutch): prev is last "
        "tick's C0 command as the output guards left it, never below 0.0, and at prev == 0.0 "
        "both branches return 0.0"
    ),
    (
        "controller/launch.py",
        "core/ReplaceComparisonOperator_Gt_GtE",
        "c0_launch",
        "if prev > 0.0 and f.engine_running and we < 1.1 * c.stall_radps:",
    ): "at prev == 0.0 both branches return 0.0 (prev itself)",
    (
        "controller/launch.py",
        "core/NumberReplacer",
        "c0_launch",
        "engine_nm = 0.9 * wot * (0.0 if lug < 0.0 else (1.0 if lug > 1.0 else lug))",
    ): (
        "the two moves that only change the engine's torque limit below the stall speed "
        "(lug < 0): '-1.0 if lug < 0.0' and 'lug < -1.0' make that limit negative instead of "
        "0, and the capacity's lower clamp turns any min(demand, limit) <= 0 into 0.02 either "
        "way (the same throttle follows); the other eight moves on this line are killed by "
        "test_launch_capacity (this key covers every NumberReplacer of the line: recheck if one "
        "of those ever survives)"
    ),
    (
        "controller/launch.py",
        "core/ReplaceComparisonOperator_Gt_GtE",
        "c0_launch",
        "engine_nm = 0.9 * wot * (0.0 if lug < 0.0 else (1.0 if lug > 1.0 else lug))",
    ): "a clamp's boundary moved (> to >=): at lug == 1.0 both branches give 1.0",
    (
        "controller/launch.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "c0_launch",
        "engine_nm = 0.9 * wot * (0.0 if lug < 0.0 else (1.0 if lug > 1.0 else lug))",
    ): "a clamp's boundary moved (< to <=): at lug == 0.0 both branches give 0.0",
    (
        "controller/launch.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "c0_launch",
        "cap = clamp((demand_nm if demand_nm < engine_nm else engine_nm) / c.c0_capacity_nm, "
        "0.02, 1.0)",
    ): "the smaller of two torques: when they are equal either branch gives the same value",
    ("controller/control_laws.py", "core/NumberReplacer", "__init__", "self.begin(0.0)"): (
        "Outputs' initial friction: the supervisor, the only maker of an Outputs in the "
        "controller, calls o.begin(d.brake_nm) at the start of every tick before anything "
        "reads it"
    ),
    (
        "controller/control_laws.py",
        "core/ReplaceTrueWithFalse",
        "laws_table",
        'targets = [f"{a} ({b.name} engine off)" for a, b in zip(targets, off, strict=True)]',
    ): (
        "zip's strict check over two sequences of three clutches each (MODE_CLUTCHES[STANDSTILL] "
        "and STANDSTILL_ENGINE_OFF): it never fires, strict or not the same pairs come out"
    ),
    # controller/output_guards.py and controller/hill_hold.py (issue 16)
    **{
        (
            "controller/output_guards.py",
            "core/ReplaceComparisonOperator_Gt_GtE",
            "guard_outputs",
            line,
        ): (
            "a P/M cut's > 0.0 made >= 0.0: the cut then also fires on a displacement that is "
            "already zero and sets it to zero; only the sign bit of a zero command can change "
            "(-0.0 to 0.0), and every reader of the displacement compares it or multiplies it "
            "(x * w > 0, abs(x) >= frozen_min_x, the shift gate's first-order estimate), where "
            "-0.0 and 0.0 agree; the p_min crawl rule already cuts any nonzero x at |w| < 1, "
            "the overspeed rule needs |w| > the P/M's maximum speed, so x * w == 0 means x == 0"
        )
        for line in (
            # the brake over propulsion: x > 0.0 -> x >= 0.0
            "if d.brake_on and x > 0.0 and x_sync is None and mode in _PROPULSION:",
            # no motoring at or below p_min: x * wpm > 0.0 -> >= 0.0
            "if p <= c.p_min_pa and (x * wpm > 0.0 or (x != 0.0 and abs(wpm) < 1.0)):",
            # no motoring above the P/M's maximum speed: x * wpm > 0.0 -> >= 0.0 (the key also
            # covers the line's other > made >=, abs(wpm) >= max, which is killed at the limit)
            "if abs(wpm) > c.pm_max_speed_radps and x * wpm > 0.0:",
        )
    },
    (
        "controller/hill_hold.py",
        "core/NumberReplacer",
        "__init__",
        "self.ticks = 0  # ticks since the accelerator was pressed",
    ): (
        "the hold's tick counter's initial value moved to +-1: it is read (ticks += 1) only while "
        "armed, and both places that arm the hold set it to 0 in the same tick"
    ),
    (
        "controller/hill_hold.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "step",
        "needed = c.launch_hold_nm if c.launch_hold_nm < demand_wheel_nm else demand_wheel_nm",
    ): "the lesser of two torques: when they are equal either branch gives the same value",
    # controller/sequencer.py, synchronisers.py, starter.py and shifting.py (issue 16)
    ("controller/shifting.py", "core/AddNot", "", "if TYPE_CHECKING:"): (
        "the import it guards (Outputs, for annotations only; the module has "
        "'from __future__ import annotations') is also importable at run time: no behaviour changes"
    ),
    (
        "controller/synchronisers.py",
        "core/ReplaceComparisonOperator_Lt_LtE",
        "engine_governor",
        "if w_target < c.idle_radps:",
    ): ("a target below idle raised to idle: at w_target == idle both branches give idle"),
    ("controller/synchronisers.py", "core/NumberReplacer", "reset", "self.wpm_prev = 0.0"): (
        "the reset value of the last P/M speed is never read: pm_free (called only from step) "
        "reads it only when pm_i_active, which reset clears and only a pm_free call sets, and "
        "step overwrites wpm_prev at the end of every tick"
    ),
    (
        "controller/synchronisers.py",
        "core/NumberReplacer",
        "step",
        "x_sync = clamp(x_sync, -1.0, 1.0)",
    ): (
        "only the upper bound moved to 2.0 survives (NumberReplacer 26; 1.0 -> 0.0 and both moves "
        "of -1.0 are killed by test_synchroniser_laws): pm_loaded is already clamped to <= 1 and "
        "the sun-drag feed-forward subtracted from it is >= 0 (drag and breakaway >= 0 by the "
        "calibration's bounds, kdp > 0 in this branch), so x_sync <= 1 before this clamp"
    ),
    **{
        ("controller/sequencer.py", op, "reset", line): (
            "ClutchSequencer.reset's step results: step sets syncing, releasing and sequenced "
            "on every tick before any part reads them (the supervisor calls seq.step before the "
            "synchronisers, the control laws, launch control and the output guards)"
        )
        for op, line in (
            ("core/ReplaceFalseWithTrue", "self.syncing = [False, False, False]"),
            ("core/ReplaceFalseWithTrue", "self.releasing = False"),
            ("core/ReplaceTrueWithFalse", "self.sequenced = True"),
        )
    },
    (
        "controller/sequencer.py",
        "core/NumberReplacer",
        "on_mode_change",
        "self.backoff = [0, 0, 0]",
    ): (
        "only the moves to -1 survive (the +1 moves are killed by test_clutch_sequencing_phases): "
        "a back-off holds a clutch only while > 0, so -1 acts as 0, and the next lock timeout "
        "overwrites it"
    ),
    (
        "controller/sequencer.py",
        "core/NumberReplacer",
        "step",
        "wc - d.w_gbin if d.ratio > 0.0 else 1.0e9,",
    ): (
        "only the moves of 1.0e9 by +-1 survive (the moves of 0.0 are killed by "
        "test_clutch_sequencing_phases): C0's slip in neutral stays ~1e9 rad/s, beyond any "
        "slip_tolerance_rpm the calibration allows (<= 500 rpm)"
    ),
    ("controller/sequencer.py", "core/ReplaceFalseWithTrue", "step", "backing_off = False"): (
        "set in the releasing branch only, where sequenced = not releasing and ... is False "
        "whatever backing_off is; nothing else reads it"
    ),
    **{
        ("controller/sequencer.py", op, "interlock", line): (
            "an engagement held back: at this point every capacity is >= 0 (the sequencer "
            "writes 0.0 or 1.0, launch control 0.0, 1.0, its last guarded command or a value "
            "clamped to [0.02, 1]), so c > 0.0, c >= 0.0 and c > -1.0 differ only at c == 0.0, "
            "where the branch sets 0.0 to 0.0 (only the -1 move of NumberReplacer survives; "
            "the +1 move is killed by test_clutch_sequencing_phases)"
        )
        for op in ("core/ReplaceComparisonOperator_Gt_GtE", "core/NumberReplacer")
        for line in (
            "if p0 == 0.0 and c0 > 0.0:",
            "if p1 == 0.0 and c1 > 0.0:",
            "if p2 == 0.0 and c2 > 0.0:",
        )
    },
}


@dataclass
class Mutant:
    module: str
    operator: str
    occurrence: int
    line: int
    text: str  # the source line mutated
    where: str = ""  # the enclosing definition (cosmic-ray's definition_name)
    outcome: str = ""  # killed, survived, incompetent
    equivalent: str = ""  # the reason, when listed in EQUIVALENT
    seconds: float = 0.0


def _scratch(rev: str = "HEAD") -> Path:
    """A copy of the committed tree (``rev``) in a temporary folder."""
    tmp = Path(tempfile.mkdtemp(prefix="hhb-mutation-"))
    archive = subprocess.run(
        ["git", "archive", rev, *COPY, *COPY_FILES], cwd=ROOT, capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive.stdout, check=True)
    return tmp


def _cosmic_ray(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("cosmic-ray")
    return subprocess.run([str(exe), *args], cwd=cwd, capture_output=True, text=True)


def cosmic_ray_mutants(work: Path, module: str) -> list[Mutant]:
    """The kept mutants cosmic-ray generates for one module."""
    cfg = work / "cr.toml"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{module}"\n'
        "timeout = 300.0\n"
        "excluded-modules = []\n"
        f"test-command = {json.dumps(TEST_COMMAND)}\n"
        '[cosmic-ray.distributor]\nname = "local"\n',
        encoding="utf-8",
    )
    session = work / "session.sqlite"
    session.unlink(missing_ok=True)
    init = _cosmic_ray("init", str(cfg), str(session), cwd=work)
    if init.returncode != 0:
        raise SystemExit(f"cosmic-ray init failed:\n{init.stderr}")
    dump = _cosmic_ray("dump", str(session), cwd=work)
    lines = (work / module).read_text(encoding="utf-8").splitlines()
    out = []
    for row in dump.stdout.splitlines():
        job, _ = json.loads(row)
        for m in job["mutations"]:
            if KEEP.match(m["operator_name"]):
                line = m["start_pos"][0]
                out.append(
                    Mutant(
                        module,
                        m["operator_name"],
                        m["occurrence"],
                        line,
                        lines[line - 1].strip(),
                        str(m.get("definition_name") or ""),
                    )
                )
    return sorted(out, key=lambda m: (m.line, m.operator, m.occurrence))


def _table_rows(source: str) -> tuple[ast.List, list[ast.Dict]]:
    tree = ast.parse(source)
    for node in tree.body:
        if isinstance(node, ast.AnnAssign | ast.Assign):
            target = node.target if isinstance(node, ast.AnnAssign) else node.targets[0]
            if isinstance(target, ast.Name) and target.id == "TRANSITIONS":
                assert isinstance(node.value, ast.List)
                rows = [e for e in node.value.elts if isinstance(e, ast.Dict)]
                return node.value, rows
    raise SystemExit(f"{TABLE}: no TRANSITIONS list")


def _field(row: ast.Dict, key: str) -> ast.expr:
    for k, v in zip(row.keys, row.values, strict=True):
        if isinstance(k, ast.Constant) and k.value == key:
            return v
    raise KeyError(key)


def _sources(row: ast.Dict) -> set[str]:
    return {ast.unparse(n) for n in ast.walk(_field(row, "source")) if isinstance(n, ast.Attribute)}


def table_mutants(source: str) -> list[tuple[Mutant, str]]:
    """(mutant, mutated machine.py source): adjacent rows sharing a source swapped (some
    sources are expanded lists, so 'sharing' is judged on the literal names), each condition
    of each row with more than one dropped."""
    lines = source.splitlines(keepends=True)
    _, rows = _table_rows(source)

    def span(node: ast.expr) -> tuple[int, int]:
        return node.lineno, node.end_lineno or node.lineno

    def trig(row: ast.Dict) -> str:
        t = _field(row, "trigger")
        return str(t.value) if isinstance(t, ast.Constant) else "?"

    out: list[tuple[Mutant, str]] = []
    for i in range(len(rows) - 1):
        a, b = rows[i], rows[i + 1]
        shared = _sources(a) & _sources(b) or (
            {ast.unparse(_field(a, "source"))} & {ast.unparse(_field(b, "source"))}
        )
        if not shared:
            continue
        (a0, a1), (b0, b1) = span(a), span(b)
        text_a = "".join(lines[a0 - 1 : a1])
        text_b = "".join(lines[b0 - 1 : b1])
        new = "".join(lines[: a0 - 1]) + text_b + "".join(lines[a1 : b0 - 1]) + text_a
        new += "".join(lines[b1:])
        m = Mutant(TABLE, "table/SwapRows", i, a0, f"{trig(a)} <-> {trig(b)}")
        out.append((m, new))
    for i, row in enumerate(rows):
        conds = _field(row, "conditions")
        if not isinstance(conds, ast.List) or len(conds.elts) < 2:
            continue
        for j, c in enumerate(conds.elts):
            kept = [ast.unparse(e) for k, e in enumerate(conds.elts) if k != j]
            c0, c1 = span(conds)
            head = lines[c0 - 1][: conds.col_offset]
            tail = lines[c1 - 1][conds.end_col_offset or 0 :]
            new = "".join(lines[: c0 - 1]) + head + "[" + ", ".join(kept) + "]" + tail
            new += "".join(lines[c1:])
            m = Mutant(
                TABLE,
                "table/DropCondition",
                i * 10 + j,
                c.lineno,
                f"{trig(row)} without {ast.unparse(c)}",
            )
            out.append((m, new))
    return out


# The test runner each scratch copy keeps: one Python process that has imported what every test
# run imports anyway (numpy, scipy, pydantic, transitions, pytest; not hypothesis, a pytest plugin
# that imported early could not be assertion-rewritten) and forks a child per group of test files,
# so that a mutant pays neither the interpreter's start nor those imports. The controller and the
# tests are imported only in the children, after the mutant is on disk. The first group is the
# test files that import the mutated module, the second every other file: most mutants are killed
# by the first, without the second's collection; a survivor runs both, so the outcome is the one
# of a single run over every file (the order changes, not the tests).
_SERVER = r"""
import os, signal, sys
import numpy, scipy, pydantic, transitions, pytest
for line in sys.stdin:
    timeout_s, out, *files = line.split()
    groups = " ".join(files).split("|")
    rc = 0
    for group in groups:
        if not group.split():
            continue
        pid = os.fork()
        if pid == 0:
            fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            signal.alarm(int(float(timeout_s)) + 1)
            os._exit(int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *group.split()])))
        rc = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        if rc not in (0, 5):  # 5: nothing collected in that group
            break
    print(0 if rc == 5 else rc, flush=True)
"""


class TestServer:
    """The forking test runner of one scratch copy (see _SERVER)."""

    def __init__(self, work: Path) -> None:
        self.work = work
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            cwd=work,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, **TEST_ENV},
        )

    def run(self, groups: list[list[str]], timeout_s: float) -> tuple[int, str]:
        """(pytest's exit code, or -14 on the timeout; the failing group's output)."""
        out = self.work / ".mutation-test-output.txt"
        assert self.proc.stdin is not None and self.proc.stdout is not None
        files = " | ".join(" ".join(g) for g in groups)
        self.proc.stdin.write(f"{timeout_s} {out} {files}\n")
        self.proc.stdin.flush()
        rc = int(self.proc.stdout.readline())
        return rc, out.read_text(encoding="utf-8", errors="replace") if out.exists() else ""


_SERVERS: dict[Path, TestServer] = {}


def _test_files(work: Path) -> list[str]:
    return [t for t in TEST_COMMAND.split() if t.startswith("tests/") and (work / t).exists()]


def _importers(work: Path, module: str | None) -> set[str]:
    """The test files that import ``module`` (``controller/x.py``) by name."""
    if module is None:
        return set()
    name = module.removesuffix(".py").replace("/", ".")
    pattern = re.compile(rf"\b(from {re.escape(name)} import|import {re.escape(name)}\b)")
    parent, leaf = name.rsplit(".", 1)
    from_parent = re.compile(rf"\bfrom {re.escape(parent)} import [^\n]*\b{leaf}\b")
    return {
        t
        for t in _test_files(work)
        if pattern.search(text := (work / t).read_text(encoding="utf-8"))
        or from_parent.search(text)
    }


def _run_tests(work: Path, timeout_s: float, module: str | None = None) -> str:
    server = _SERVERS.get(work)
    if server is None:
        server = _SERVERS[work] = TestServer(work)
    files = _test_files(work)
    first = _importers(work, module)
    groups = [[t for t in files if t in first], [t for t in files if t not in first]]
    rc, output = server.run(groups, timeout_s)
    if rc == 0:
        return "survived"
    if rc < 0:  # the alarm: the run timed out (a mutant that loops)
        return "incompetent"
    # 2: the tests could not be collected; a mutant that does not even import is incompetent
    if rc != 1 and ("SyntaxError" in output or "ImportError" in output):
        return "incompetent"
    return "killed"


_APPLY = threading.Lock()


def _drop_bytecode(source: Path) -> None:
    """Delete the cached bytecode of a source file: a .pyc is keyed by the source's mtime in
    whole seconds and its size, so a mutant of the same size written within a second of the
    last one could otherwise run the last one's code (every other file's cache is kept: it
    never changes, and compiling and assertion-rewriting every file anew per mutant is slow)."""
    Path(importlib.util.cache_from_source(str(source))).unlink(missing_ok=True)


def run_cosmic_ray_mutant(work: Path, m: Mutant, timeout_s: float) -> str:
    """Apply one cosmic-ray mutation on disk in the scratch copy, run the tests, restore."""
    import cosmic_ray.plugins
    from cosmic_ray.mutating import apply_mutation

    path = work / m.module
    original = path.read_bytes()
    try:
        with _APPLY:  # cosmic-ray's parser is not known to be thread-safe; applying is quick
            _, mutated = apply_mutation(
                path, cosmic_ray.plugins.get_operator(m.operator)(), m.occurrence
            )
        if mutated is None:
            return "incompetent"
        _drop_bytecode(path)
        return _run_tests(work, timeout_s, m.module)
    finally:
        path.write_bytes(original)
        _drop_bytecode(path)


def run_table_mutant(work: Path, source: str, timeout_s: float) -> str:
    path = work / TABLE
    original = path.read_bytes()
    try:
        path.write_text(source, encoding="utf-8")
        _drop_bytecode(path)
        return _run_tests(work, timeout_s, TABLE)
    finally:
        path.write_bytes(original)
        _drop_bytecode(path)


def main(argv: list[str] | None = None) -> int:
    os.environ.update(TEST_ENV)  # what this process imports is the pure-Python controller too
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--modules", nargs="+", default=MODULES, help="modules for cosmic-ray")
    ap.add_argument("--no-table", action="store_true", help="skip the transition-table mutants")
    ap.add_argument("--sample", type=int, default=0, help="N mutants per module (0: all)")
    ap.add_argument(
        "--sample-total",
        type=int,
        default=0,
        help="N mutants drawn from all modules and the table together (0: use --sample)",
    )
    ap.add_argument("--seed", type=int, default=1, help="seed of the sample")
    ap.add_argument("--timeout", type=float, default=240.0, help="s per mutant's test run")
    ap.add_argument(
        "--full",
        nargs="*",
        default=None,
        metavar="MODULE",
        help="with --sample-total: these modules (and the table, unless --no-table) run in full,"
        " the sample is drawn from the rest",
    )
    ap.add_argument(
        "--workers", type=int, default=1, help="mutants run at once, each in its own scratch copy"
    )
    ap.add_argument("--json", type=Path, help="write every mutant and its outcome here")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy")
    ap.add_argument(
        "--rescore",
        type=Path,
        metavar="FILE",
        help="re-read a --json report and re-apply EQUIVALENT (after listing more); no run",
    )
    ap.add_argument(
        "--resume",
        type=Path,
        metavar="LOG",
        help="take the outcomes already printed in the progress log of an interrupted run with"
        " the same arguments, and run only the rest",
    )
    ap.add_argument(
        "--killed-from",
        type=Path,
        metavar="FILE",
        help="take the killed mutants of a --json report (even a partial one) at the same"
        " controller sources as killed, and run every other mutant: a mutant the tests killed"
        " stays killed when tests are only added, so survivors and the mutants not yet run meet"
        " the new tests",
    )
    ap.add_argument(
        "--rerun",
        type=Path,
        metavar="FILE",
        help="run again only the survivors of a --json report (same module, operator,"
        " occurrence; the controller sources must not have moved since)",
    )
    ap.add_argument(
        "--rev",
        default="HEAD",
        help="the commit to mutate a copy of (with --rerun: the one the report was made at,"
        " when the controller has moved since)",
    )
    ap.add_argument(
        "--tests",
        nargs="+",
        metavar="FILE",
        help="run these test files instead of the list in TESTS (with --rerun: the tests added "
        "since, which alone can change a survivor's outcome)",
    )
    args = ap.parse_args(argv)
    if args.tests:
        global TEST_COMMAND
        TEST_COMMAND = f"{sys.executable} -m pytest -x -q -p no:cacheprovider " + " ".join(
            args.tests
        )
    if args.rescore is not None:
        old = json.loads(args.rescore.read_text(encoding="utf-8"))
        mutants = [Mutant(**m) for m in old["mutants"]]
        for m in mutants:
            if m.outcome in ("survived", "equivalent"):
                m.equivalent = EQUIVALENT.get((m.module, m.operator, m.where, m.text), "")
                m.outcome = "equivalent" if m.equivalent else "survived"
        report = summarise(mutants)
        report["generated"], report["seed"] = old.get("generated"), old.get("seed")
        print(json.dumps({k: v for k, v in report.items() if k != "mutants"}, indent=1))
        if args.json:
            args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
        return 0

    work = _scratch(args.rev)
    rng = random.Random(args.seed)
    print(f"scratch copy of {args.rev}: {work}")
    baseline = _run_tests(work, args.timeout)
    if baseline != "survived":
        print("the unmutated tests do not pass in the scratch copy; nothing to measure")
        return 2
    jobs: list[tuple[Mutant, str | None]] = []
    if args.rerun is not None:
        old = json.loads(args.rerun.read_text(encoding="utf-8"))
        wanted = {(m["module"], m["operator"], m["occurrence"]) for m in old["survivors"]}
        args.modules = sorted({w[0] for w in wanted if w[0] != TABLE})
        args.no_table = TABLE not in {w[0] for w in wanted}
        args.sample = args.sample_total = 0
    for module in args.modules:
        if not (work / module).is_file():
            print(f"{module}: not in the tree, skipped")
            continue
        ms = cosmic_ray_mutants(work, module)
        picked = (
            sorted(rng.sample(ms, args.sample), key=lambda m: m.line)
            if 0 < args.sample < len(ms)
            else ms
        )
        print(f"{module}: {len(ms)} mutants of the kept operators, running {len(picked)}")
        jobs.extend((m, None) for m in picked)
    if not args.no_table:
        tm = table_mutants((work / TABLE).read_text(encoding="utf-8"))
        picked_t = rng.sample(tm, args.sample) if 0 < args.sample < len(tm) else tm
        print(f"{TABLE}: {len(tm)} table mutants, running {len(picked_t)}")
        jobs.extend(picked_t)
    if args.rerun is not None:
        jobs = [j for j in jobs if (j[0].module, j[0].operator, j[0].occurrence) in wanted]
        for m, _ in jobs:  # the same mutant: its text must not have moved
            assert any(m.text == o["text"] for o in old["survivors"]), m
    generated = len(jobs)
    if 0 < args.sample_total < len(jobs):
        full = set(args.full or ())
        fixed = [j for j in jobs if j[0].module in full or (j[0].module == TABLE and full)]
        rest = [j for j in jobs if j not in fixed]
        jobs = fixed + rng.sample(rest, min(args.sample_total, len(rest)))
        jobs.sort(key=lambda j: (j[0].module, j[0].line))
        print(f"in full: {len(fixed)}; sampled: {min(args.sample_total, len(rest))} of {len(rest)}")
    # run in a seeded random order, so that a run stopped early is still a random sample
    # of the mutants drawn (the report is rewritten after each mutant)
    rng.shuffle(jobs)
    done: dict[tuple[str, int, str, str], tuple[str, float]] = {}
    ambiguous: set[tuple[str, int, str, str]] = set()
    killed_before: dict[tuple[str, str, int, str], float] = {}
    if args.killed_from is not None:
        for o in json.loads(args.killed_from.read_text(encoding="utf-8"))["mutants"]:
            if o["outcome"] == "killed":
                killed_before[(o["module"], o["operator"], o["occurrence"], o["text"])] = o[
                    "seconds"
                ]
        print(f"{len(killed_before)} mutants killed before, in {args.killed_from}")
    if args.resume is not None:
        pat = re.compile(r"^\[\d+/\d+\] (\w+) +([\d.]+) s (\S+?):(\d+) (\S+) (.*)$")
        for row in args.resume.read_text(encoding="utf-8").splitlines():
            hit = pat.match(row)
            if hit:
                outcome, secs, module, line, op, text = hit.groups()
                key = (module, int(line), op, text)
                # two occurrences on one line with different outcomes cannot be told apart
                # in the log: run them again
                if key in done and done[key][0] != outcome:
                    ambiguous.add(key)
                done[key] = (outcome, float(secs))
        for key in ambiguous:
            del done[key]
    print(f"running {len(jobs)} of {generated} mutants ({len(done)} from {args.resume})")
    ran: list[Mutant] = []
    # one scratch copy per worker: a mutant is applied to its own copy's file and undone there
    scratch = [work] + [work.with_name(f"{work.name}-w{i}") for i in range(1, max(1, args.workers))]
    copies: queue.Queue[Path] = queue.Queue()
    for where in scratch:
        if where is not work:
            shutil.copytree(work, where)
        copies.put(where)
    lock = threading.Lock()

    def run(job: tuple[Mutant, str | None]) -> None:
        m, source = job
        t0 = time.perf_counter()
        key = (m.module, m.line, m.operator, m.text)
        exact = (m.module, m.operator, m.occurrence, m.text)
        if exact in killed_before:
            m.outcome, m.seconds = "killed", killed_before[exact]
        elif key in done:
            m.outcome, m.seconds = done[key]
            m.outcome = "survived" if m.outcome == "equivalent" else m.outcome
        else:
            where = copies.get()
            try:
                if source is None:
                    m.outcome = run_cosmic_ray_mutant(where, m, args.timeout)
                else:
                    m.outcome = run_table_mutant(where, source, args.timeout)
            finally:
                copies.put(where)
            m.seconds = time.perf_counter() - t0
        if m.outcome == "survived":
            m.equivalent = EQUIVALENT.get((m.module, m.operator, m.where, m.text), "")
            m.outcome = "equivalent" if m.equivalent else m.outcome
        with lock:
            ran.append(m)
            print(
                f"[{len(ran)}/{len(jobs)}] {m.outcome:11s} {m.seconds:5.0f} s {m.module}:{m.line} "
                f"{m.operator} {m.text}",
                flush=True,
            )
            if args.json:
                _write(args.json, ran, generated, args.seed, len(jobs))

    # threads only wait on the test subprocesses; the order of the report is the jobs' order
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        list(pool.map(run, jobs))
    ran.sort(key=jobs_order(jobs))
    finished = [m for m, _ in jobs]
    if args.rerun is not None:
        # the report's other mutants (killed, incompetent) stand; the survivors as re-run
        again = {(m.module, m.operator, m.occurrence) for m in finished}
        finished += [
            Mutant(**o)
            for o in old["mutants"]
            if (o["module"], o["operator"], o["occurrence"]) not in again
        ]
        generated = old.get("generated", generated)
        args.seed = old.get("seed", args.seed)
    report = summarise(finished)
    if args.full is not None and args.sample_total:
        # the modules run in full and the random sample of the rest, each with its own figure
        whole = set(args.full)
        for label, part in (
            ("in_full", [m for m, _ in jobs if m.module in whole or m.module == TABLE]),
            ("sample", [m for m, _ in jobs if not (m.module in whole or m.module == TABLE)]),
        ):
            report[label] = {k: v for k, v in summarise(part).items() if k != "mutants"}
    report["generated"] = generated
    report["seed"] = args.seed
    print(json.dumps({k: v for k, v in report.items() if k != "mutants"}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    if not args.keep:
        for where in scratch:
            shutil.rmtree(where, ignore_errors=True)
    return 0


def jobs_order(jobs: list[tuple[Mutant, str | None]]) -> Any:
    """Sort key: a mutant's place in the job list (workers finish out of order)."""
    place = {id(m): i for i, (m, _) in enumerate(jobs)}
    return lambda m: place[id(m)]


def _write(path: Path, ran: list[Mutant], generated: int, seed: int, planned: int) -> None:
    """The report so far (a run stopped early leaves the mutants it finished)."""
    report = summarise(ran)
    report.update(generated=generated, seed=seed, planned=planned, finished=len(ran))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")


def wilson95(k: int, n: int) -> list[float] | None:
    """95 % Wilson score interval of a proportion k/n, in percent (for a sampled figure)."""
    if n == 0:
        return None
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(100 * (centre - half), 1), round(100 * (centre + half), 1)]


def summarise(mutants: list[Mutant]) -> dict[str, Any]:
    by: dict[str, dict[str, int]] = {}
    for m in mutants:
        row = by.setdefault(
            m.module, {"killed": 0, "survived": 0, "equivalent": 0, "incompetent": 0}
        )
        row[m.outcome] += 1
    killed = sum(r["killed"] for r in by.values())
    survived = sum(r["survived"] for r in by.values())
    return {
        "by_module": by,
        "killed": killed,
        "survived_not_equivalent": survived,
        "equivalent": sum(r["equivalent"] for r in by.values()),
        "incompetent": sum(r["incompetent"] for r in by.values()),
        "killed_pct_of_non_equivalent": 100.0 * killed / (killed + survived)
        if killed + survived
        else None,
        "killed_pct_wilson95": wilson95(killed, killed + survived),
        "survivors": [asdict(m) for m in mutants if m.outcome == "survived"],
        "equivalent_mutants": [asdict(m) for m in mutants if m.outcome == "equivalent"],
        "mutants": [asdict(m) for m in mutants],
    }


if __name__ == "__main__":
    sys.exit(main())
