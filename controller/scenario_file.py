"""Scenario files: mode-transition tests as TOML, validated by pydantic.

A scenario file holds one :class:`~controller.scenario.Scenario`::

    name = "hydraulic launch"
    description = "From standstill with the engine off, the accumulator launches the bus."
    calibration = "baseline"          # shipped name, or a path relative to this file

    [overrides]                       # optional calibration fields, by dotted path
    "braking.min_regen_ring_torque_nm" = 300.0

    [[steps]]
    note = "start-stop: engine off, drivetrain locked"
    ticks = 20                        # or: seconds = 0.2 (a whole number of periods)
    inputs = { key_on = true, accumulator_pressure_bar = 250 }
    expect = { mode = "STANDSTILL", clutches = "111", sub_state = "ENGINE_OFF" }

Inputs are :class:`~controller.signals.SensorFrame` fields in SI units, or one of the edge
units of :data:`INPUT_ALIASES` (``vehicle_speed_kmh``, ``accumulator_pressure_bar``, ``..._rpm``)
or ``brake_z``, the braking intensity z the calibration's pedal map turns into a pedal
position. They stay in force until a later step changes them. Expectations are checked at the
last tick of the step, except ``commands_throughout``, checked on every tick.

:func:`load_scenario` raises :class:`ScenarioFileError` with one line per problem, each naming
the file, the step, the field and what is allowed. The field tables of ``docs/scenarios.md``
are generated from these models by :func:`schema_markdown` (a test keeps them in step).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from controller.calibration import (
    Calibration,
    CalibrationError,
    load_calibration,
    read_toml,
    set_by_path,
)
from controller.compiled import CompiledCalibration
from controller.machine import TRIGGERS
from controller.modes import BrakingTier, Fault, Mode, SubState
from controller.scenario import (
    BOUND_OPS,
    COMMAND_FIELDS,
    SENSOR_NOISE,
    Bound,
    Scenario,
    Step,
    pedal_for_z,
)
from controller.signals import SensorFrame

_FRAME_TYPES: dict[str, str] = {f.name: str(f.type) for f in dataclasses.fields(SensorFrame)}
_RPM = math.pi / 30.0
# edge-unit input name -> (SensorFrame field, factor to SI)
INPUT_ALIASES: dict[str, tuple[str, float]] = {
    "vehicle_speed_kmh": ("vehicle_speed_mps", 1.0 / 3.6),
    "accumulator_pressure_bar": ("accumulator_pressure_pa", 1e5),
    "engine_speed_rpm": ("engine_speed_radps", _RPM),
    "pm_speed_rpm": ("pm_speed_radps", _RPM),
    "ring_speed_rpm": ("ring_speed_radps", _RPM),
    "carrier_speed_rpm": ("carrier_speed_radps", _RPM),
    "c0_pressure_bar": ("c0_pressure_pa", 1e5),
    "c1_pressure_bar": ("c1_pressure_pa", 1e5),
    "c2_pressure_bar": ("c2_pressure_pa", 1e5),
}
BRAKE_Z = "brake_z"  # braking intensity z -> brake_pedal through the calibration's pedal map
INPUT_NAMES: tuple[str, ...] = (*_FRAME_TYPES, *INPUT_ALIASES, BRAKE_Z, SENSOR_NOISE)
_BOUND_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z_0-9]*)\s*(<=|>=|==|!=|<|>)\s*(\S+)\s*$")
MAX_TICKS = 10_000_000


class ScenarioFileError(ValueError):
    """A scenario file is invalid. ``problems`` holds one line per problem."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = problems
        super().__init__("\n".join(problems))


def _names(enum: Any) -> str:
    return ", ".join(m.name for m in enum if m.name)


def _enum_member(enum: Any, value: str | None, what: str) -> Any:
    if value is None:
        return None
    try:
        return enum[value]
    except KeyError:
        raise ValueError(f"unknown {what} {value!r}; allowed: {_names(enum)}") from None


def parse_bound(text: str) -> Bound:
    """``"pm_displacement_cmd <= 0"`` -> Bound; ValueError naming what is allowed."""
    m = _BOUND_RE.match(text)
    if m is None:
        raise ValueError(
            f"bound {text!r} is not 'COMMAND OP VALUE' (OP one of {' '.join(BOUND_OPS)})"
        )
    name, op, raw = m.groups()
    if name not in COMMAND_FIELDS:
        raise ValueError(f"unknown command {name!r}; allowed: {', '.join(COMMAND_FIELDS)}")
    try:
        value = float({"true": "1", "false": "0"}.get(raw.lower(), raw))
    except ValueError:
        raise ValueError(f"bound {text!r}: {raw!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"bound {text!r}: the value must be finite")
    return Bound(name, op, value)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ExpectSpec(_Strict):
    """What a step expects of the controller's outputs at its last tick (all optional)."""

    mode: str | None = Field(default=None, description=f"Operating mode, by name: {_names(Mode)}")
    sub_state: str | None = Field(
        default=None, description=f"Sub-state, by name: {_names(SubState)}"
    )
    clutches: str | None = Field(
        default=None,
        pattern=r"^[01-]{3}$",
        description="Clutch commands C0 C1 C2: 1 applied (command > 0), 0 released, - either",
    )
    braking_tier: str | None = Field(
        default=None, description=f"Braking tier, by name: {_names(BrakingTier)}"
    )
    faults: list[str] | None = Field(
        default=None,
        description=f"Exactly these latched faults ([] none): {_names(Fault)}",
    )
    commands: list[str] = Field(
        default_factory=list,
        description=(
            "Bounds on command values at the last tick, 'COMMAND OP VALUE' with OP one of "
            "<= >= == != < > (e.g. 'pm_displacement_cmd <= 0'); booleans compare as 0/1"
        ),
    )
    commands_throughout: list[str] = Field(
        default_factory=list,
        description="Bounds as in commands, checked on every tick of the step",
    )
    transitions: list[str] = Field(
        default_factory=list,
        description=(
            "Triggers of the declared table that must fire during the step, in this order "
            "(others may fire between them)"
        ),
    )

    @field_validator("transitions")
    @classmethod
    def _transitions(cls, v: list[str]) -> list[str]:
        for name in v:
            if name not in TRIGGERS:
                raise ValueError(f"unknown trigger {name!r}; allowed: {', '.join(TRIGGERS)}")
        return v

    @field_validator("mode")
    @classmethod
    def _mode(cls, v: str | None) -> str | None:
        _enum_member(Mode, v, "mode")
        return v

    @field_validator("sub_state")
    @classmethod
    def _sub_state(cls, v: str | None) -> str | None:
        _enum_member(SubState, v, "sub-state")
        return v

    @field_validator("braking_tier")
    @classmethod
    def _tier(cls, v: str | None) -> str | None:
        _enum_member(BrakingTier, v, "braking tier")
        return v

    @field_validator("faults")
    @classmethod
    def _faults(cls, v: list[str] | None) -> list[str] | None:
        for name in v or []:
            if name == "NONE":
                raise ValueError("write faults = [] for no latched fault")
            _enum_member(Fault, name, "fault")
        return v

    @field_validator("commands", "commands_throughout")
    @classmethod
    def _bounds(cls, v: list[str]) -> list[str]:
        for text in v:
            parse_bound(text)
        return v


class StepSpec(_Strict):
    """One step: hold the inputs for a duration, then check the expectations."""

    note: str = Field(
        default="", max_length=400, description="What the step does (shown on failure)"
    )
    ticks: int | None = Field(
        default=None,
        ge=1,
        le=MAX_TICKS,
        description="Duration in controller periods (or give seconds)",
    )
    seconds: float | None = Field(
        default=None,
        gt=0.0,
        le=1e5,
        allow_inf_nan=False,
        description="Duration in s, a whole number of controller periods (or give ticks)",
    )
    inputs: dict[str, bool | int | float] = Field(
        default_factory=dict,
        description=(
            "Inputs set from this step on (held until changed): SensorFrame fields in SI units, "
            "edge units (vehicle_speed_kmh, accumulator_pressure_bar, *_rpm, c*_pressure_bar) "
            "or brake_z (braking intensity, through the pedal map); nan allowed"
        ),
    )
    expect: ExpectSpec = Field(
        default_factory=lambda: ExpectSpec(), description="Expected outputs (see the expect table)"
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        if (self.ticks is None) == (self.seconds is None):
            raise ValueError("give exactly one of ticks (>= 1) or seconds (> 0)")
        given: dict[str, str] = {}
        for name, value in self.inputs.items():
            if name not in INPUT_NAMES:
                raise ValueError(f"unknown input {name!r}; allowed: {', '.join(INPUT_NAMES)}")
            target = INPUT_ALIASES[name][0] if name in INPUT_ALIASES else name
            if name == BRAKE_Z:
                target = "brake_pedal"
            if target in given:
                raise ValueError(f"inputs {given[target]!r} and {name!r} set the same signal")
            given[target] = name
            kind = _FRAME_TYPES.get(target, "bool" if name == SENSOR_NOISE else "float")
            if kind == "bool" and not isinstance(value, bool):
                raise ValueError(f"input {name!r} = {value!r}: must be true or false")
            if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
                raise ValueError(f"input {name!r} = {value!r}: must be a whole number")
            if kind == "float" and isinstance(value, bool):
                raise ValueError(f"input {name!r} = {value!r}: must be a number")
        return self


class StartFrom(_Strict):
    """Begin with the steps of another scenario file (checked as written there)."""

    scenario: str = Field(
        ..., min_length=1, description="Path of the scenario file, relative to this file"
    )
    through_step: int = Field(
        ..., ge=0, description="Its last step to run (0-based index, inclusive)"
    )


class ScenarioSpec(_Strict):
    """A scenario file: a named sequence of steps against a calibration."""

    name: str = Field(..., min_length=1, max_length=120, description="Scenario name (one line)")
    description: str = Field(default="", max_length=4000, description="What the scenario shows")
    calibration: str | None = Field(
        default=None,
        min_length=1,
        description=(
            "Shipped calibration name, or a .toml path relative to the scenario file "
            "(default: the start_from scenario's, else baseline)"
        ),
    )
    start_from: StartFrom | None = Field(
        default=None,
        description=(
            "Run the first steps of another scenario first (its calibration and overrides too; "
            "this file's overrides apply on top)"
        ),
    )
    overrides: dict[str, Any] = Field(
        default_factory=dict,
        description=(
            "Calibration fields to change, by dotted path ('braking.z1' = 0.03) or as nested "
            "tables ([overrides.braking] z1 = 0.03)"
        ),
    )
    steps: list[StepSpec] = Field(..., min_length=1, description="The steps, in order")


def _flatten(prefix: str, node: Any, out: dict[str, Any]) -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = node


def _where(data: Any, loc: tuple[Any, ...]) -> str:
    """'step 3 ("note"): expect.mode' for a pydantic error location."""
    if len(loc) >= 2 and loc[0] == "steps" and isinstance(loc[1], int):
        i = loc[1]
        note = ""
        steps = data.get("steps") if isinstance(data, dict) else None
        if isinstance(steps, list) and i < len(steps) and isinstance(steps[i], dict):
            text = steps[i].get("note")
            if isinstance(text, str) and text:
                note = f" ({text})"
        rest = ".".join(str(p) for p in loc[2:])
        return f"step {i}{note}" + (f": {rest}" if rest else "")
    return ".".join(str(p) for p in loc) or "(file)"


def _format_errors(source: str, data: Any, err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        where = _where(data, loc)
        msg = str(e["msg"]).removeprefix("Value error, ")
        kind = e["type"]
        if kind == "extra_forbidden":
            lines.append(f"{source}: {where}: unknown field [extra_forbidden]")
        elif kind == "missing":
            lines.append(f"{source}: {where}: missing field [missing]")
        elif kind == "value_error":
            lines.append(f"{source}: {where}: {msg}")
        else:
            allowed = _allowed_at(loc)
            allowed = f" (allowed: {allowed})" if allowed else ""
            lines.append(f"{source}: {where} = {e.get('input')!r}: {msg} [{kind}]{allowed}")
    return lines


_NESTED: dict[str, type[BaseModel]] = {}  # field name -> model of its items (filled below)


def _allowed_at(loc: tuple[Any, ...]) -> str:
    """The allowed range of the field at a pydantic error location, from its metadata."""
    model: type[BaseModel] | None = ScenarioSpec
    info = None
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None or part not in model.model_fields:
            return ""
        info = model.model_fields[part]
        model = _NESTED.get(part)
    return _allowed_text(info) if info is not None else ""


_NESTED.update(steps=StepSpec, expect=ExpectSpec, start_from=StartFrom)


def _ticks(step: StepSpec, period_s: float) -> int:
    if step.ticks is not None:
        return step.ticks
    assert step.seconds is not None
    n = round(step.seconds / period_s)
    if n < 1 or abs(n * period_s - step.seconds) > 1e-9 * max(1.0, step.seconds):
        raise ValueError(
            f"seconds = {step.seconds!r}: not a whole number of controller periods ({period_s:g} s)"
        )
    return n


def _inputs(step: StepSpec, cal: CompiledCalibration) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in step.inputs.items():
        if name in INPUT_ALIASES:
            target, factor = INPUT_ALIASES[name]
            out[target] = float(value) * factor
        elif name == BRAKE_Z:
            out["brake_pedal"] = pedal_for_z(cal, float(value))
        elif _FRAME_TYPES.get(name) == "float":
            out[name] = float(value)
        else:
            out[name] = value
    return out


def _step(step: StepSpec, cal: CompiledCalibration) -> Step:
    e = step.expect
    return Step(
        ticks=_ticks(step, cal.dt_s),
        inputs=_inputs(step, cal),
        mode=_enum_member(Mode, e.mode, "mode"),
        clutches=e.clutches,
        sub_state=_enum_member(SubState, e.sub_state, "sub-state"),
        note=step.note,
        braking_tier=_enum_member(BrakingTier, e.braking_tier, "braking tier"),
        faults=(
            None if e.faults is None else Fault(sum(int(Fault[n]) for n in dict.fromkeys(e.faults)))
        ),
        commands=tuple(parse_bound(b) for b in e.commands),
        commands_throughout=tuple(parse_bound(b) for b in e.commands_throughout),
        transitions=tuple(e.transitions),
    )


def scenario_from_dict(
    data: dict[str, Any],
    source: str = "<dict>",
    base_dir: Path | None = None,
    calibration: str | None = None,
    chain: frozenset[Path] = frozenset(),
) -> tuple[Scenario, Calibration]:
    """Validate a dict (as read from TOML) into a Scenario and its calibration (overrides
    applied). calibration, when given, replaces the file's own (a path or shipped name);
    chain holds the files whose start_from led here (to catch a cycle)."""
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as err:
        raise ScenarioFileError(source, _format_errors(source, data, err)) from None
    prefix = _start_from(spec, source, base_dir, calibration, chain)
    cal_ref = _calibration_ref(spec, prefix, base_dir, calibration)
    overrides: dict[str, Any] = dict(prefix.overrides) if prefix is not None else {}
    _flatten("", spec.overrides, overrides)
    cal = _scenario_calibration(cal_ref, overrides, source)
    steps = _steps(spec, CompiledCalibration.from_calibration(cal), source)
    if prefix is not None and spec.start_from is not None:
        name = Path(spec.start_from.scenario).name
        head = [
            dataclasses.replace(s, note=f"{s.note} [{name} step {i}]".lstrip())
            for i, s in enumerate(prefix.steps[: spec.start_from.through_step + 1])
        ]
        steps = head + steps
    scenario = Scenario(
        name=spec.name,
        steps=steps,
        calibration=cal_ref,
        overrides=overrides,
        description=spec.description,
        source=source,
    )
    return scenario, cal


def _start_from(
    spec: ScenarioSpec,
    source: str,
    base_dir: Path | None,
    calibration: str | None,
    chain: frozenset[Path],
) -> Scenario | None:
    """The scenario named by ``start_from`` (read relative to base_dir), or None without one;
    a cycle, an unreadable file or a ``through_step`` past its end is a ScenarioFileError."""
    if spec.start_from is None:
        return None
    prefix_path = (base_dir or Path(".")) / spec.start_from.scenario
    if prefix_path.resolve() in chain:
        raise ScenarioFileError(
            source, [f"{source}: start_from.scenario: {prefix_path} starts from itself"]
        )
    try:
        prefix = load_scenario_with_calibration(prefix_path, calibration, chain)[0]
    except ScenarioFileError as exc:
        raise ScenarioFileError(
            source, [f"{source}: start_from.scenario: {p}" for p in exc.problems]
        ) from None
    if spec.start_from.through_step >= len(prefix.steps):
        raise ScenarioFileError(
            source,
            [
                f"{source}: start_from.through_step = {spec.start_from.through_step}: "
                f"{prefix_path} has steps 0 to {len(prefix.steps) - 1}"
            ],
        )
    return prefix


def _calibration_ref(
    spec: ScenarioSpec, prefix: Scenario | None, base_dir: Path | None, calibration: str | None
) -> str:
    """The calibration to run against: the one given, else the file's own (a path relative to
    base_dir, or a shipped name), else the start_from scenario's, else ``baseline``."""
    if calibration is not None:
        return calibration
    if spec.calibration is not None:
        cal_ref = spec.calibration
        looks_like_path = cal_ref.endswith(".toml") or "/" in cal_ref or "\\" in cal_ref
        if looks_like_path and base_dir is not None:
            cal_ref = str((base_dir / cal_ref).resolve())
        return cal_ref
    return prefix.calibration if prefix is not None else "baseline"


def _scenario_calibration(cal_ref: str, overrides: dict[str, Any], source: str) -> Calibration:
    """Load ``cal_ref`` and apply the overrides (dotted path -> value); a failure is a
    ScenarioFileError naming the calibration."""
    try:
        cal = load_calibration(cal_ref)
        for path, value in overrides.items():
            cal = set_by_path(cal, path, value)
    except (CalibrationError, KeyError, IndexError, ValueError) as exc:
        problems = exc.problems if isinstance(exc, CalibrationError) else [repr(exc)]
        raise ScenarioFileError(
            source, [f"{source}: calibration {cal_ref!r}: {p}" for p in problems]
        ) from None
    return cal


def _steps(spec: ScenarioSpec, compiled: CompiledCalibration, source: str) -> list[Step]:
    """The file's steps in ticks and SI units; every bad step is reported, one line each."""
    steps = []
    problems = []
    for i, s in enumerate(spec.steps):
        try:
            steps.append(_step(s, compiled))
        except ValueError as exc:
            note = f" ({s.note})" if s.note else ""
            problems.append(f"{source}: step {i}{note}: {exc}")
    if problems:
        raise ScenarioFileError(source, problems)
    return steps


def load_scenario(path: str | Path, calibration: str | None = None) -> Scenario:
    """Read and validate one scenario file (ScenarioFileError: one line per problem)."""
    return load_scenario_with_calibration(path, calibration)[0]


def load_scenario_with_calibration(
    path: str | Path, calibration: str | None = None, chain: frozenset[Path] = frozenset()
) -> tuple[Scenario, Calibration]:
    """As load_scenario, also returning the calibration it runs against (overrides applied)."""
    p = Path(path)
    data = read_toml(p, ScenarioFileError)
    return scenario_from_dict(data, str(p), p.parent, calibration, chain | {p.resolve()})


def scenario_paths(paths: list[str | Path]) -> list[Path]:
    """Files as given, folders expanded to their ``*.toml`` files (sorted, recursively)."""
    out: list[Path] = []
    for item in paths:
        p = Path(item)
        if p.is_dir():
            out.extend(sorted(q for q in p.rglob("*.toml") if q.is_file()))
        else:
            out.append(p)
    return out


# --- documentation -------------------------------------------------------------------------------


def _type_text(info: Any) -> str:
    """A TOML-ish type name for the docs table (optional fields: their non-None type)."""
    ann = info.annotation
    args = [a for a in typing.get_args(ann) if a is not type(None)]
    if typing.get_origin(ann) in (typing.Union, types.UnionType) and len(args) == 1:
        ann = args[0]
    origin = typing.get_origin(ann)
    if origin is list:
        inner = typing.get_args(ann)
        return "array of strings" if inner and inner[0] is str else "array of tables"
    if origin is dict or (isinstance(ann, type) and issubclass(ann, BaseModel)):
        return "table"
    names = {str: "string", int: "integer", float: "float", bool: "boolean"}
    return names.get(ann, str(ann))


def _allowed_text(info: Any) -> str:
    parts = []
    for m in info.metadata:
        for attr, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{sym} {v:g}")
        if getattr(m, "min_length", None):
            parts.append(f"at least {m.min_length}")
        if getattr(m, "max_length", None):
            parts.append(f"at most {m.max_length} long")
        if getattr(m, "pattern", None):
            parts.append(f"matches `{m.pattern}`")
    return ", ".join(parts)


def _default_text(info: Any) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        value = info.default_factory()
        return "`{}`" if isinstance(value, BaseModel) else f"`{value!r}`"
    return "not set" if info.default is None else f"`{info.default!r}`"


def _table(model: type[BaseModel]) -> list[str]:
    lines = ["| field | type | default | allowed | description |", "|---|---|---|---|---|"]
    for name, info in model.model_fields.items():
        lines.append(
            f"| `{name}` | {_type_text(info)} | {_default_text(info)} | {_allowed_text(info)} "
            f"| {info.description or ''} |"
        )
    return lines


def schema_markdown() -> str:
    """The field tables of docs/scenarios.md, generated from the pydantic models."""
    out = ["### Top level", "", *_table(ScenarioSpec), ""]
    out += ["### `start_from`", "", *_table(StartFrom), "", "### `[[steps]]`", ""]
    out += [*_table(StepSpec), "", "### `expect` (in a step)", "", *_table(ExpectSpec), ""]
    out += ["### Inputs", "", "| input | unit | sets |", "|---|---|---|"]
    units = {"bool": "true/false", "int": "whole number"}
    si = {"mps": "m/s", "radps": "rad/s", "pa": "Pa", "k": "K"}
    for name, kind in _FRAME_TYPES.items():
        unit = units.get(kind) or si.get(name.rsplit("_", 1)[-1], "1")
        out.append(f"| `{name}` | {unit} | the SensorFrame field |")
    for alias, (target, factor) in INPUT_ALIASES.items():
        out.append(f"| `{alias}` | {alias.rsplit('_', 1)[-1]} | `{target}` (x {factor:.6g}) |")
    out.append(
        f"| `{BRAKE_Z}` | 1 | `brake_pedal` at which the calibration's pedal map demands this "
        "braking intensity z (deceleration / g) |"
    )
    out.append(
        f"| `{SENSOR_NOISE}` | true/false | the stand-in's sensor noise on speed and pressure "
        "(default true; false fakes a frozen sensor) |"
    )
    return "\n".join(out) + "\n"
