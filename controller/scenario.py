"""Mode-transition scenarios: frames held for some ticks, with the expected mode and clutches.

A control engineer writes a scenario as data
(``tests/controller_tests/test_controller_scenarios.py``)::

    Scenario("hydraulic launch", [
        Step(5, dict(key_on=True, accumulator_pressure_pa=250e5), mode=Mode.STANDSTILL,
             clutches="111", note="engine off, drivetrain locked ready"),
        Step(40, dict(accel_pedal=0.3), mode=Mode.HYDRAULIC_DRIVE, clutches="111"),
    ])

Each :class:`Step` holds its ``inputs`` (SensorFrame fields; they stay in force for later steps
until changed) for ``ticks`` controller periods, then checks the mode, sub-state, clutch
commands, braking tier, latched faults and command bounds of the last tick (``clutches`` is one
character per clutch C0 C1 C2, ``1`` applied (command > 0), ``0`` released (command 0), ``-``
either); ``commands_throughout`` bounds are checked on every tick of the step.

The same scenarios are written as TOML files (:mod:`controller.scenario_file`, format in
``docs/scenarios.md``) and run with ``hhb scenario run``.

Everything a step does not set comes from :class:`IdealActuators`, a kinematic stand-in for the
plant good enough for mode logic (not physics): clutches lock the tick after they are applied
and open when released, synchronisation succeeds at once (a shaft being synchronised is at its
target the next tick), shaft speeds follow from the vehicle speed, the gear and the lock
states (Willis equation for the coupler), the gearbox engages the requested gear at once, and
the engine runs once it is fuelled above firing speed. An input a step sets always wins over
the stand-in (to fake a stuck clutch, a NaN, an engine that will not fire). The stand-in adds a
little noise to the measured speed and pressure so that a held input does not look frozen;
the held input ``sensor_noise = False`` (not a SensorFrame field) turns it off, to fake a frozen
sensor.
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from controller.calibration import Calibration, load_calibration, set_by_path
from controller.compiled import CompiledCalibration, interp1
from controller.modes import BrakingTier, Fault, Mode, SubState
from controller.signals import CommandFrame, Diagnostics, SensorFrame
from controller.supervisor import SupervisoryController

CLUTCH_FULL_PA = 2.0e6  # apply pressure at command 1 (the bus's clutch actuators)

DEFAULT_INPUTS: dict[str, Any] = {
    "accel_pedal": 0.0,
    "brake_pedal": 0.0,
    "vehicle_speed_mps": 0.0,
    "accumulator_pressure_pa": 250e5,
    "accumulator_gas_temperature_k": 300.0,
    "key_on": True,
}
SENSOR_NOISE = "sensor_noise"  # held input of the stand-in: False turns its sensor noise off
# the stand-in's sensor noise amplitudes: the speed's is below the frozen-speed tolerance, the
# pressure's (0.1 bar) above the frozen-pressure tolerance (frozen_pressure_tolerance_bar)
_SPEED_NOISE_MPS = 1e-6
_PRESSURE_NOISE_PA = 1e4
_KINEMATIC = (
    "engine_speed_radps",
    "pm_speed_radps",
    "ring_speed_radps",
    "carrier_speed_radps",
    "c0_pressure_pa",
    "c1_pressure_pa",
    "c2_pressure_pa",
    "c0_locked",
    "c1_locked",
    "c2_locked",
    "engine_running",
    "gear",
)


def pedal_for_z(cal: CompiledCalibration, z: float) -> float:
    """The brake pedal position that demands braking intensity z (inverse of the decel table)."""
    return interp1(cal.brake_decel_mps2, cal.brake_pedal_axis, z * 9.81)


class IdealActuators:
    """Kinematic stand-in for the plant: builds each frame from the held inputs and the last
    commands. Deterministic, no dynamics beyond one tick of delay."""

    def __init__(self, cal: CompiledCalibration) -> None:
        self.cal = cal
        self.cmd: CommandFrame | None = None
        self.diag: Diagnostics | None = None
        self.locked = [False, False, False]
        self.running = False
        self.engine_free_radps = 0.0
        self.pm_free_radps = 0.0
        self.gear = 0
        self.v_mps: float | None = None
        self.p_pa: float | None = None
        self.tick = 0

    @staticmethod
    def _slew(now: float | None, target: float, step: float) -> float:
        if now is None or target - target != 0.0:  # first sample, NaN or inf: as given
            return target
        if target > now + step:
            return now + step
        if target < now - step:
            return now - step
        return target

    def frame(self, inputs: Mapping[str, Any]) -> SensorFrame:
        """The next sensor frame: last tick's commands acted on, then the held ``inputs``
        (SensorFrame fields, SI units) laid over what the stand-in computes."""
        cmd = self.cmd
        if cmd is not None:
            applied = [
                cmd.c0_capacity_cmd > 0.0,
                cmd.c1_capacity_cmd > 0.0,
                cmd.c2_capacity_cmd > 0.0,
            ]
            self.locked = applied
            self.gear = cmd.requested_gear
        v, p, noise = self._measured(inputs)
        gear = int(inputs.get("gear", self.gear))
        c0l, c1l, c2l = (
            bool(inputs.get("c0_locked", self.locked[0])),
            bool(inputs.get("c1_locked", self.locked[1])),
            bool(inputs.get("c2_locked", self.locked[2])),
        )
        running = bool(inputs.get("engine_running", self._engine_fires(v, gear, c1l)))
        self.running = running
        we, wpm, wr, wc = self._shaft_speeds(v, gear, c0l, c1l, c2l, running)
        values = {
            "engine_speed_radps": we,
            "pm_speed_radps": wpm,
            "ring_speed_radps": wr,
            "carrier_speed_radps": wc,
            "c0_pressure_pa": (cmd.c0_capacity_cmd if cmd else 0.0) * CLUTCH_FULL_PA,
            "c1_pressure_pa": (cmd.c1_capacity_cmd if cmd else 0.0) * CLUTCH_FULL_PA,
            "c2_pressure_pa": (cmd.c2_capacity_cmd if cmd else 0.0) * CLUTCH_FULL_PA,
            "c0_locked": c0l,
            "c1_locked": c1l,
            "c2_locked": c2l,
            "engine_running": running,
            "gear": gear,
        }
        merged = dict(DEFAULT_INPUTS)
        merged.update(values)
        merged.update(inputs)
        merged["vehicle_speed_mps"] = v + noise * _SPEED_NOISE_MPS if v > 0.0 else v
        merged["accumulator_pressure_pa"] = p + noise * _PRESSURE_NOISE_PA
        return SensorFrame(**{f.name: merged[f.name] for f in dataclasses.fields(SensorFrame)})

    def _measured(self, inputs: Mapping[str, Any]) -> tuple[float, float, float]:
        """The held vehicle speed (m/s) and accumulator pressure (Pa), slewed at plausible
        rates (10 m/s^2, 1500 bar/s), and the sign of this tick's sensor noise (+1 and -1 on
        alternate ticks, 0 with ``sensor_noise = False``)."""
        # measured speed and pressure move at plausible rates and carry a little sensor noise,
        # so that a held input is neither implausible nor frozen (the frozen-speed check needs
        # a moving witness besides; the stand-in's carrier agrees)
        self.tick += 1
        noise = (1.0 if self.tick % 2 else -1.0) if inputs.get(SENSOR_NOISE, True) else 0.0
        v = self._slew(self.v_mps, float(inputs.get("vehicle_speed_mps", 0.0)), 0.1)
        self.v_mps = v
        p = self._slew(self.p_pa, float(inputs.get("accumulator_pressure_pa", 250e5)), 15e5)
        self.p_pa = p
        return v, p, noise

    def _engine_fires(self, v: float, gear: int, c1l: bool) -> bool:
        """Whether the engine runs after last tick's commands: stopped without fuel, running
        once asked to start or turning at firing speed (free, or coupled through C1 at vehicle
        speed ``v`` m/s in ``gear``), else as it was."""
        c = self.cal
        cmd = self.cmd
        running = self.running
        if cmd is not None:
            if not cmd.fuel_enable:
                running = False
            elif (
                cmd.engine_start_request
                or self.engine_free_radps >= c.firing_radps
                or (c1l and v / c.wheel_radius_m * c.overall_ratio(gear) >= c.firing_radps)
            ):
                running = True
        return running

    def _shaft_speeds(
        self, v: float, gear: int, c0l: bool, c1l: bool, c2l: bool, running: bool
    ) -> tuple[float, float, float, float]:
        """Engine, P/M, ring and carrier speeds (rad/s) from the vehicle speed (m/s), the gear
        and the lock states (Willis equation for the coupler); a shaft being synchronised is
        at its target already."""
        c = self.cal
        syncing = self.diag is not None and self.diag.sub_state == SubState.SYNCHRONISING
        w_gb = v / c.wheel_radius_m * c.overall_ratio(gear)
        # free engine (C1 open, or C0 open): idles when running, turns at firing speed while
        # cranked (starter or P/M), else stopped
        cranking = self.diag is not None and self.diag.sub_state in (
            SubState.CRANKING,
            SubState.FIRING,
        )
        we_target = c.idle_radps if running else (1.05 * c.firing_radps if cranking else 0.0)
        we_free = self._slew(self.engine_free_radps, we_target, 40.0)
        if c0l:
            wc = w_gb
            we = wc if c1l else we_free
        else:
            we = we_free
            wc = we if c1l else w_gb
        beta = c.beta
        if syncing and not c0l:
            wc = w_gb  # P/M or engine brings the carrier to the gearbox input speed
            if c1l:
                we = wc
        if syncing and not c1l:
            we = wc  # engine (or the P/M through the ring) brings the sun to the carrier
        wr = wc if c1l else ((1.0 + beta) * wc - we) / beta
        wpm = wr if (c2l or syncing) else 0.0
        self.engine_free_radps = we
        return we, wpm, wr, wc

    def answer(self, cmd: CommandFrame, diag: Diagnostics) -> None:
        self.cmd = cmd
        self.diag = diag


COMMAND_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(CommandFrame))
BOUND_OPS: dict[str, Callable[[Any, Any], bool]] = {
    "<=": operator.le,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    ">": operator.gt,
}


@dataclass(frozen=True)
class Bound:
    """A bound on one command value: ``command op value`` (``pm_displacement_cmd <= 0``).
    Booleans compare as 0/1."""

    command: str
    op: str
    value: float

    def holds(self, cmd: CommandFrame) -> bool:
        return BOUND_OPS[self.op](float(getattr(cmd, self.command)), self.value)

    def __str__(self) -> str:
        return f"{self.command} {self.op} {self.value:g}"


@dataclass(frozen=True)
class Step:
    """Hold ``inputs`` for ``ticks`` periods, then expect mode / sub-state / clutches / braking
    tier / latched faults (exactly these bits; ``Fault.NONE``: none) / command bounds at the last
    tick; ``commands_throughout`` must hold on every tick of the step, and the triggers in
    ``transitions`` must fire during the step in that order (others may fire between them)."""

    ticks: int
    inputs: Mapping[str, Any] = field(default_factory=dict)
    mode: Mode | None = None
    clutches: str | None = None
    sub_state: SubState | None = None
    note: str = ""
    braking_tier: BrakingTier | None = None
    faults: Fault | None = None
    commands: Sequence[Bound] = ()
    commands_throughout: Sequence[Bound] = ()
    transitions: Sequence[str] = ()  # triggers that must fire during the step, in this order


@dataclass(frozen=True)
class Scenario:
    name: str
    steps: Sequence[Step]
    calibration: str = "baseline"
    overrides: Mapping[str, Any] = field(default_factory=dict)  # dotted path -> value
    description: str = ""
    source: str = ""  # the file it was read from, if any

    def build_calibration(self) -> Calibration:
        cal = load_calibration(self.calibration)
        for path, value in self.overrides.items():
            cal = set_by_path(cal, path, value)
        return cal


@dataclass
class Record:
    step: int
    tick: int
    frame: SensorFrame
    command: CommandFrame
    diag: Diagnostics


@dataclass(frozen=True)
class Mismatch:
    """The first expectation a scenario failed: where, what was expected, what was seen."""

    scenario: str
    step: int
    note: str
    tick: int  # the tick (0-based) whose outputs failed; ticks counted from the scenario start
    what: str  # "mode", "sub-state", "clutches", "braking tier", "faults", "command"
    expected: str
    actual: str
    seen: str  # the whole state at that tick, one line

    def message(self) -> str:
        where = (
            f"scenario {self.scenario!r}, step {self.step} ({self.note or 'no note'}), "
            f"tick {self.tick + 1}"
        )
        return f"{where}: expected {self.what} {self.expected}; saw {self.seen}"


@dataclass
class ScenarioResult:
    """A scenario run: every tick's record, the first mismatch (None: passed), the transitions
    that fired as (tick, trigger, source, dest)."""

    scenario: Scenario
    records: list[Record]
    failure: Mismatch | None
    fired: list[tuple[int, str, Mode, Mode]]
    period_s: float

    @property
    def passed(self) -> bool:
        return self.failure is None


def clutch_string(cmd: CommandFrame) -> str:
    """C0 C1 C2 as ``1`` (command > 0) or ``0``."""
    return "".join(
        "1" if x > 0.0 else "0"
        for x in (cmd.c0_capacity_cmd, cmd.c1_capacity_cmd, cmd.c2_capacity_cmd)
    )


def fault_names(mask: int) -> str:
    """``NONE`` or the latched fault names joined by ``|``."""
    names = [f.name for f in Fault if f and mask & f and f.name]
    return "|".join(names) if names else "NONE"


def _seen(rec: Record) -> str:
    d = rec.diag
    return (
        f"mode {Mode(d.mode).name}, sub-state {SubState(d.sub_state).name}, "
        f"clutches {clutch_string(rec.command)}, faults {d.fault_codes}"
    )


def _is_subsequence(want: Sequence[str], got: Sequence[str]) -> bool:
    it = iter(got)
    return all(any(w == g for g in it) for w in want)


def _step_mismatch(
    step: Step, rec: Record, fired: Sequence[str] = ()
) -> tuple[str, str, str] | None:
    """(what, expected, actual) of the first expectation of step that rec (its last tick) fails,
    given the triggers fired during the step; None when all hold."""
    d = rec.diag
    if step.mode is not None and d.mode != step.mode:
        return "mode", step.mode.name, Mode(d.mode).name
    if step.sub_state is not None and d.sub_state != step.sub_state:
        return "sub-state", step.sub_state.name, SubState(d.sub_state).name
    if step.clutches is not None:
        got = clutch_string(rec.command)
        if len(step.clutches) != 3 or any(
            e not in "-" + g for e, g in zip(step.clutches, got, strict=True)
        ):
            return "clutches", step.clutches, got
    if step.braking_tier is not None and d.braking_tier != step.braking_tier:
        return "braking tier", step.braking_tier.name, BrakingTier(d.braking_tier).name
    if step.faults is not None and d.fault_codes != int(step.faults):
        return "faults", fault_names(int(step.faults)), fault_names(d.fault_codes)
    if step.transitions and not _is_subsequence(step.transitions, fired):
        return "transitions", " then ".join(step.transitions), ", ".join(fired) or "none fired"
    return _bound_mismatch(step.commands, rec)


def _bound_mismatch(bounds: Sequence[Bound], rec: Record) -> tuple[str, str, str] | None:
    for b in bounds:
        if not b.holds(rec.command):
            return "command", str(b), f"{b.command} = {getattr(rec.command, b.command)!r}"
    return None


def check_scenario(
    scenario: Scenario,
    listener: Callable[[str, Mode, Mode], None] | None = None,
    calibration: Calibration | None = None,
    context_ticks: int = 5,
    prepare: Callable[[SupervisoryController], None] | None = None,
    check: bool = True,
) -> ScenarioResult:
    """Run the scenario against a fresh controller and check every step; stop at the first
    mismatch, after ``context_ticks`` more ticks (unchecked, to show what followed).

    calibration replaces the scenario's own (its overrides are applied by the caller);
    prepare(controller) runs once before the first tick (coverage recorders attach there);
    check=False runs every step and checks nothing.
    """
    cal = scenario.build_calibration() if calibration is None else calibration
    ctl = SupervisoryController(cal)
    fired: list[tuple[int, str, Mode, Mode]] = []
    records: list[Record] = []

    def collect(trigger: str, source: Mode, dest: Mode) -> None:
        fired.append((len(records), trigger, source, dest))
        if listener is not None:
            listener(trigger, source, dest)

    ctl.add_transition_listener(collect)
    if prepare is not None:
        prepare(ctl)
    act = IdealActuators(ctl.cal)
    held: dict[str, Any] = {}
    failure: Mismatch | None = None
    extra = 0
    for i, step in enumerate(scenario.steps):
        held.update(step.inputs)
        n_fired = len(fired)
        for _ in range(step.ticks):
            frame = act.frame(held)
            cmd, diag = ctl.step(frame)
            act.answer(cmd, diag)
            rec = Record(i, len(records), frame, cmd, diag)
            records.append(rec)
            if not check:
                continue
            if failure is not None:
                extra += 1
                if extra >= context_ticks:
                    break
                continue
            bad = _bound_mismatch(step.commands_throughout, rec)
            if bad is not None:
                failure = Mismatch(scenario.name, i, step.note, rec.tick, *bad, _seen(rec))
        if failure is not None:
            if extra >= context_ticks:
                break
            continue
        if not check or not records:
            continue
        bad = _step_mismatch(step, records[-1], [t for _, t, _, _ in fired[n_fired:]])
        if bad is not None:
            last = records[-1]
            failure = Mismatch(scenario.name, i, step.note, last.tick, *bad, _seen(last))
            if context_ticks <= 0:
                break
    return ScenarioResult(scenario, records, failure, fired, ctl.cal.dt_s)


def run_scenario(
    scenario: Scenario,
    listener: Callable[[str, Mode, Mode], None] | None = None,
    check: bool = True,
) -> list[Record]:
    """Run the scenario against a fresh controller; raise AssertionError at the first step whose
    expectation fails (with the step, its note and what was seen)."""
    result = check_scenario(scenario, listener, context_ticks=0, check=check)
    if result.failure is not None:
        raise AssertionError(result.failure.message())
    return result.records
