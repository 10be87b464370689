"""The closed loop: driver -> controller -> plant on an integer tick axis, logged into a RunLog.

Timing (FMI style, integer ticks, no floating-point time accumulation): tick ``k`` is at
``t_k = k * dt_s``. At each tick

1. the driver reads the measured vehicle speed and the trace, and sets the pedals;
2. the bench builds the :class:`~controller.signals.SensorFrame` from the plant's
   measurements at ``t_k``, the pedals and the key;
3. every ``controller_every`` ticks (the controller period over the bench tick; 1 at 10 ms)
   the controller answers with a command frame and diagnostics, which are held in between;
4. everything at ``t_k`` is logged (sensor frame, commands, diagnostics, the plant's truth
   record, the driver's internals);
5. the plant is stepped from ``t_k`` to ``t_{k+1}`` with the held commands mapped to
   :class:`~plant.signals.PlantInputs` and the cycle's grade at ``t_k``.

The last tick ``N = floor(duration / dt)`` is logged but not stepped beyond, so the log covers
``[0, N dt]`` and its last truth row holds the audit integrals over the whole run.

The loop is lean on purpose (it runs compiled with the controller, ``bench.native``; issue 14):
each tick's rows go straight into preallocated arrays (no Python objects kept per tick), the
frame is built positionally from the measurement tuple, and the log's channels are column views
of those arrays. With the compiled plant (:class:`plant.fast.FastPlant`, what ``bench.simulate``
runs) step 5 is one call of the kernel (``FastPlant.row_stepper``) that also writes the step's
inputs (the held commands) into row ``k`` and the truth record and measurements after it into
row ``k + 1``; the values are those of step 4 (nothing else touches the plant in between), and
``tests/bench_tests/test_bench_fast_plant.py`` checks the logs are identical to those of the
reference plant, whose rows the loop packs itself.
"""

from __future__ import annotations

import dataclasses
import gc
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from operator import attrgetter
from typing import Any, Protocol

import numpy as np

from bench.cycles import Resampled
from bench.driver import Driver
from bench.errors import ClosedLoopError
from bench.runlog import Channel, Group, Kind, RunLog
from controller.signals import CommandFrame, SensorFrame
from plant.signals import Measurements, PlantInputs, positional_constructor

# CommandFrame field -> PlantInputs field (grade_rad comes from the cycle, not the controller).
COMMAND_TO_PLANT: dict[str, str] = {
    "throttle": "throttle",
    "engine_start_request": "starter_on",
    "fuel_enable": "fuel_enable",
    "c0_capacity_cmd": "c0_cmd",
    "c1_capacity_cmd": "c1_cmd",
    "c2_capacity_cmd": "c2_cmd",
    "pm_displacement_cmd": "displacement_cmd",
    "friction_brake_torque_nm": "friction_brake_torque_nm",
    "requested_gear": "gear_request",
}

SENSOR_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SensorFrame))
COMMAND_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(CommandFrame))
PLANT_INPUT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(PlantInputs))
# SensorFrame fields that come from the plant's measurements (all but pedals and key).
MEASURED_SENSOR_FIELDS: tuple[str, ...] = tuple(
    n for n in SENSOR_FIELDS if n not in ("accel_pedal", "brake_pedal", "key_on")
)
if SENSOR_FIELDS[:2] != ("accel_pedal", "brake_pedal") or SENSOR_FIELDS[-1] != "key_on":
    # The loop builds frames positionally: pedals, measurements in field order, key.
    raise ImportError("SensorFrame layout changed: pedals first, key_on last expected")
DRIVER_FIELDS: tuple[tuple[str, str], ...] = (
    ("target_speed_mps", "m/s"),
    ("grade_rad", "rad"),
    ("force_demand_n", "N"),
    ("integrator_n", "N"),
)

_UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_radps", "rad/s"),
    ("_rpm", "rpm"),
    ("_pa", "Pa"),
    ("_k", "K"),
    ("_nm", "N m"),
    ("_n", "N"),
    ("_w", "W"),
    ("_j", "J"),
    ("_kj", "kJ"),
    ("_g", "g"),
    ("_gps", "g/s"),
    ("_kg", "kg"),
    ("_m3", "m^3"),
    ("_m3ps", "m^3/s"),
    ("_rad", "rad"),
    ("_m", "m"),
    ("_s", "s"),
)


def fast_constructor(cls: type) -> Callable[..., Any]:
    """A positional constructor for a frozen, slotted dataclass that skips its ``__init__``.

    A frozen dataclass's generated ``__init__`` sets every field through ``object.__setattr__``
    by name (about 2 us for the 18 fields of a SensorFrame); this one fills the slots by plain
    attribute stores on a twin class and then sets the class (about 0.3 us). The result is an
    ordinary instance of ``cls``, equal to ``cls(*args)``, and as frozen. Only for classes
    without ``__post_init__`` (nothing to validate is skipped) whose only base is ``object``;
    anything else gets ``cls`` itself. The generator is the plant's
    (:func:`plant.signals.positional_constructor`); the controller keeps its own copy because
    it may not import the plant.
    """
    if (
        not dataclasses.is_dataclass(cls)
        or hasattr(cls, "__post_init__")
        or not getattr(cls, "__slots__", None)
        or cls.__bases__ != (object,)
    ):
        return cls
    return positional_constructor(cls)


def unit_of(name: str) -> str:
    """The unit a signal's name carries (``..._radps`` -> ``rad/s``); ``1`` when none."""
    for suffix, unit in sorted(_UNIT_SUFFIXES, key=lambda su: -len(su[0])):
        if name.endswith(suffix):
            return unit
    return "1"


class PlantLike(Protocol):
    def reset(self, *args: Any, **kwargs: Any) -> Any: ...
    def step(self, inputs: PlantInputs, dt_s: float) -> Any: ...
    def truth_row(self) -> Sequence[float]: ...


class ControllerLike(Protocol):
    def reset(self) -> None: ...
    def step(self, frame: SensorFrame) -> tuple[CommandFrame, Any]: ...


@dataclass
class LoopResult:
    """The log of one closed-loop run and how long it took on the wall clock."""

    log: RunLog
    n_ticks: int
    wall_time_s: float
    loop_s: float = 0.0  # of which the tick loop
    assemble_s: float = 0.0  # and turning the rows into the RunLog

    @property
    def simulated_s(self) -> float:
        return (self.n_ticks - 1) * self.log.dt_s

    @property
    def realtime_factor(self) -> float:
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


def _kind_of(type_name: object) -> Kind:
    t = str(type_name)
    if t in ("bool", "<class 'bool'>"):
        return "bool"
    if t in ("int", "<class 'int'>"):
        return "int"
    return "float"


def run_closed_loop(
    trace: Resampled,
    plant: PlantLike,
    initial_measurements: Any,
    controller: ControllerLike,
    driver: Driver,
    *,
    truth_fields: Sequence[str],
    measurement_fields: Sequence[str],
    mode_enum: type[IntEnum] | None = None,
    diag_fields: Sequence[str] = ("mode", "sub_state", "fault_codes"),
    units: dict[str, str] | None = None,
    controller_every: int = 1,
    key_on: bool = True,
    meta: dict[str, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 5000,
) -> LoopResult:
    """Run the loop over the whole trace and return the log (see the module docstring).

    ``initial_measurements`` is what ``plant.reset(...)`` returned; ``truth_fields`` names the
    entries of ``plant.truth_row()``; ``measurement_fields`` lists the Measurements fields (those
    not in the sensor frame are logged in the truth group as ``meas_<name>``).
    ``diag_fields`` are the integer (or IntEnum) fields of the diagnostics record, logged in
    the diag group with the enum member names as value names; ``units`` overrides the unit
    derived from a signal's name (e.g. the plant's ``TRUTH_UNITS``).
    ``progress(tick, n_ticks)`` is called every ``progress_every`` ticks.
    """
    if controller_every < 1:
        raise ValueError("controller_every must be >= 1")
    n = trace.n_ticks
    grade: list[float] = trace.grade_rad.tolist()
    getters = _record_getters(measurement_fields, truth_fields, diag_fields)
    rows = _LogRows.allocate(n, getters, n_truth=len(truth_fields))
    t0 = time.perf_counter()
    first_diag, diag_ticks = _run_ticks(
        trace,
        grade,
        plant,
        initial_measurements,
        controller,
        driver,
        getters,
        rows,
        controller_every=controller_every,
        key_on=key_on,
        progress=progress,
        progress_every=progress_every,
    )
    t1 = time.perf_counter()
    log = _assemble_log(
        trace,
        grade,
        rows,
        getters,
        first_diag,
        diag_ticks,
        truth_fields=truth_fields,
        mode_enum=mode_enum,
        units=dict(units or {}),
        key_on=key_on,
        meta=meta,
    )
    t2 = time.perf_counter()
    return LoopResult(log=log, n_ticks=n, wall_time_s=t2 - t0, loop_s=t1 - t0, assemble_s=t2 - t1)


@dataclass(frozen=True)
class _RecordGetters:
    """What the loop reads from each record, as ``attrgetter``s over fixed field lists."""

    meas_all: Callable[[Any], tuple[Any, ...]]  # Measurements -> every field, in field order
    extra_meas: tuple[str, ...]  # Measurements fields logged as truth ``meas_<name>``
    cmd_to_inputs: Callable[[Any], tuple[Any, ...]]  # CommandFrame -> PlantInputs but grade
    diag_fields: tuple[str, ...]
    diag_get: Callable[[Any], tuple[Any, ...]]  # diagnostics record -> diag_fields


def _record_getters(
    measurement_fields: Sequence[str], truth_fields: Sequence[str], diag_fields: Sequence[str]
) -> _RecordGetters:
    extra_meas = tuple(
        f for f in measurement_fields if f not in MEASURED_SENSOR_FIELDS and f not in truth_fields
    )
    plant_order = [f for f in PLANT_INPUT_FIELDS if f != "grade_rad"]
    plant_from_cmd = {v: k for k, v in COMMAND_TO_PLANT.items()}
    cmd_to_inputs = attrgetter(*(plant_from_cmd[f] for f in plant_order))
    if PLANT_INPUT_FIELDS[-1] != "grade_rad":  # pragma: no cover - layout guard
        raise RuntimeError("PlantInputs layout changed: grade_rad must be its last field")
    diag_fields = tuple(diag_fields)
    if len(diag_fields) < 2:  # attrgetter of one name returns a bare value, not a tuple
        raise ValueError("log at least two diagnostics fields")
    diag_get = attrgetter(*diag_fields)
    return _RecordGetters(
        attrgetter(*MEASUREMENT_FIELDS), extra_meas, cmd_to_inputs, diag_fields, diag_get
    )


# The plant's log row (one array for the whole run): the truth record, then the measurements
# (Measurements field order), then the inputs of the step that leaves the row's tick
# (PlantInputs field order), every value a float (bools 1.0 / 0.0). The sensor frame's
# measured channels, the extra measurements and the commands (the plant's inputs, mapped back
# through COMMAND_TO_PLANT) are column views of it. A compiled plant writes it itself
# (plant.fast.FastPlant.row_stepper); for any other plant the loop packs each row.
MEASUREMENT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Measurements))
# SensorFrame's measured fields as positions in a Measurements tuple, spelt out below in the
# loop (a frame is built from them every tick, with no tuple or star-call in between)
_SENSOR_FROM_MEAS: tuple[int, ...] = tuple(
    MEASUREMENT_FIELDS.index(n) for n in MEASURED_SENSOR_FIELDS
)
if _SENSOR_FROM_MEAS != (0, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16):
    raise ImportError("SensorFrame or Measurements layout changed: update _run_ticks' frame")
_PLANT_INPUTS_ORDER: tuple[str, ...] = (
    "throttle",
    "engine_start_request",
    "fuel_enable",
    "c0_capacity_cmd",
    "c1_capacity_cmd",
    "c2_capacity_cmd",
    "pm_displacement_cmd",
    "friction_brake_torque_nm",
    "requested_gear",
)
if tuple(COMMAND_TO_PLANT[c] for c in _PLANT_INPUTS_ORDER) != PLANT_INPUT_FIELDS[:-1]:
    raise ImportError("PlantInputs or COMMAND_TO_PLANT changed: update _run_ticks' step call")


@dataclass(frozen=True)
class _LogRows:
    """The row arrays the loop fills, one row per tick, while the values are fresh in the cache.

    ``plant`` holds the plant's row (truth | measurements | inputs, see above), written by the
    compiled plant's step itself or packed by ``struct`` (native "d": each float's bits as they
    are); ``pedals`` the driver's pedals, force and integrator; ``diagnostics`` the records'
    fields, packed only on the ticks the record changes (the loop notes which) and filled
    forward at assembly. Keeping rows as tuples of Python objects instead costs their
    conversion at the end (numpy on 100k scattered tuples) and freeing them all.
    """

    plant: _RowArray
    pedals: _RowArray  # accel_pedal, brake_pedal, force_n, integrator_n
    diagnostics: _RowArray  # IntEnums are ints: names come at assembly
    n_truth: int

    @classmethod
    def allocate(cls, n: int, getters: _RecordGetters, *, n_truth: int) -> _LogRows:
        width = n_truth + len(MEASUREMENT_FIELDS) + len(PLANT_INPUT_FIELDS)
        return cls(
            plant=_RowArray(n, width),
            pedals=_RowArray(n, 4),
            diagnostics=_RowArray(n, len(getters.diag_fields), "q"),
            n_truth=n_truth,
        )

    def meas_column(self, name: str) -> np.ndarray:
        return self.plant.array[:, self.n_truth + MEASUREMENT_FIELDS.index(name)]

    def inputs_column(self, name: str) -> np.ndarray:
        j = self.n_truth + len(MEASUREMENT_FIELDS) + PLANT_INPUT_FIELDS.index(name)
        return self.plant.array[:, j]

    def release(self) -> None:
        """Free every array's byte view (the loop is done with them)."""
        self.plant.release()
        self.pedals.release()
        self.diagnostics.release()


def _run_ticks(
    trace: Resampled,
    grade: list[float],
    plant: PlantLike,
    initial_measurements: Any,
    controller: ControllerLike,
    driver: Driver,
    getters: _RecordGetters,
    rows: _LogRows,
    *,
    controller_every: int,
    key_on: bool,
    progress: Callable[[int, int], None] | None,
    progress_every: int,
) -> tuple[Any, list[int]]:
    """The tick loop itself (module docstring, steps 1 to 5), filling ``rows`` and releasing
    their views whatever happens; returns the first diagnostics record and the ticks at which
    a new one was logged. Everything the loop touches is a local: a bound method, a getter
    or a packer each."""
    n = trace.n_ticks
    dt = trace.dt_s
    meas_all = getters.meas_all
    cmd_to_inputs = getters.cmd_to_inputs
    diag_get = getters.diag_get
    w_pack, w_buf, w_w = rows.plant.packer()
    r_pack, r_buf, r_w = rows.pedals.packer()
    d_pack, d_buf, d_w = rows.diagnostics.packer()
    w_arr = rows.plant.array
    # the inputs' part of a plant row, for the last tick (logged, not stepped)
    inputs_at = 8 * (rows.n_truth + len(MEASUREMENT_FIELDS))
    i_pack = struct.Struct(f"{len(PLANT_INPUT_FIELDS)}d").pack_into

    ctl_step = controller.step
    plant_step = plant.step
    truth_row = plant.truth_row
    # A compiled plant (plant.fast.FastPlant) steps and writes its log row in one call and
    # answers with the measurement values as a tuple in Measurements field order: no
    # PlantInputs, Measurements or truth tuple per tick. Any other plant: rows packed here.
    row_stepper: Callable[..., Any] | None = getattr(plant, "row_stepper", None)
    kstep: Callable[..., tuple[Any, ...]] | None = None
    refused: Callable[..., None] | None = None
    m: tuple[Any, ...] = meas_all(initial_measurements)
    if row_stepper is not None:
        kstep, refused = row_stepper(w_arr)
        plant.state_into(w_arr, 0)  # type: ignore[attr-defined]
    # Positional construction (layouts checked at import).
    SF = fast_constructor(SensorFrame)
    PI = fast_constructor(PlantInputs)
    first_diag: Any = None
    last_diag: Any = None
    diag_ticks: list[int] = []

    cmd: Any = None
    # the held commands, in PlantInputs order (the step's arguments)
    throttle: Any = 0.0
    start: Any = False
    fuel: Any = False
    c0: Any = 0.0
    c1: Any = 0.0
    c2: Any = 0.0
    x: Any = 0.0
    fb: Any = 0.0
    gear: Any = 0
    in_t: tuple[Any, ...] = ()
    inputs: PlantInputs | None = None
    # The loop keeps no Python objects per tick (rows are packed), so the cyclic garbage
    # collector has next to nothing to do (1 to 3 young collections over a Manhattan run when
    # left on); it stays paused for the loop so that no collection of whatever heap the caller
    # holds lands inside it, and is restored afterwards, whatever happens.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    k = 0
    try:
        for k in range(n):
            acc, brk = driver.step(k, m[0])
            if k % controller_every == 0:
                frame = SF(
                    acc,
                    brk,
                    m[0],
                    m[2],
                    m[3],
                    m[4],
                    m[5],
                    m[6],
                    m[7],
                    m[9],
                    m[10],
                    m[11],
                    m[12],
                    m[13],
                    m[14],
                    m[15],
                    m[16],
                    key_on,
                )
                cmd, diag = ctl_step(frame)
                if diag is not last_diag:
                    if first_diag is None:
                        first_diag = diag
                    last_diag = diag
                    d_pack(d_buf, k * d_w, *diag_get(diag))  # IntEnums are ints
                    diag_ticks.append(k)
                if kstep is None:
                    in_t = cmd_to_inputs(cmd)
                    inputs = PI(*in_t, grade[k])
                else:
                    throttle = cmd.throttle
                    start = cmd.engine_start_request
                    fuel = cmd.fuel_enable
                    c0 = cmd.c0_capacity_cmd
                    c1 = cmd.c1_capacity_cmd
                    c2 = cmd.c2_capacity_cmd
                    x = cmd.pm_displacement_cmd
                    fb = cmd.friction_brake_torque_nm
                    gear = cmd.requested_gear
            elif kstep is None and grade[k] != grade[k - 1]:
                inputs = PI(*in_t, grade[k])
            r_pack(r_buf, k * r_w, acc, brk, driver.force_n, driver.integrator_n)
            if kstep is not None:
                # row k's truth and measurements were written with the step that led to it
                # (row 0 before the loop); this step writes row k's inputs and row k + 1
                if k + 1 < n:
                    try:
                        m = kstep(k, throttle, start, fuel, c0, c1, c2, x, fb, gear, grade[k], dt)
                    except ValueError:
                        if refused is not None:  # raises the plant's worded error
                            refused(k, throttle, start, fuel, c0, c1, c2, x, fb, gear, grade[k], dt)
                        raise
                else:
                    i_pack(
                        w_buf,
                        k * w_w + inputs_at,
                        throttle,
                        start,
                        fuel,
                        c0,
                        c1,
                        c2,
                        x,
                        fb,
                        gear,
                        grade[k],
                    )
            else:
                w_pack(w_buf, k * w_w, *truth_row(), *m, *in_t, grade[k])
                if k + 1 < n:
                    m = meas_all(plant_step(inputs, dt))  # type: ignore[arg-type]
            if progress is not None and k % progress_every == 0:
                progress(k, n)
    except Exception as exc:
        raise ClosedLoopError(k, k * dt, exc) from exc
    finally:
        rows.release()
        if gc_was_enabled:
            gc.enable()
    return first_diag, diag_ticks


def _assemble_log(
    trace: Resampled,
    grade: list[float],
    rows: _LogRows,
    getters: _RecordGetters,
    first_diag: Any,
    diag_ticks: list[int],
    *,
    truth_fields: Sequence[str],
    mode_enum: type[IntEnum] | None,
    units: dict[str, str],
    key_on: bool,
    meta: dict[str, str] | None,
) -> RunLog:
    """The RunLog of the filled rows: channels are column views of the row arrays (no
    per-column copies); enumerations get their member names as value names."""
    n = trace.n_ticks
    log = RunLog(dt_s=trace.dt_s, tick=np.arange(n, dtype=np.int64), meta=dict(meta or {}))
    pedals = rows.pedals.array
    sensor = {"accel_pedal": pedals[:, 0], "brake_pedal": pedals[:, 1]}
    sensor.update({name: rows.meas_column(name) for name in MEASURED_SENSOR_FIELDS})
    _add_group(log, "sensor", [(name, sensor[name]) for name in SENSOR_FIELDS[:-1]], SensorFrame)
    log.add(Channel("sensor", "key_on", "", np.full(n, key_on, dtype=np.bool_), kind="bool"))
    command = [(name, rows.inputs_column(COMMAND_TO_PLANT[name])) for name in COMMAND_FIELDS]
    _add_group(log, "command", command, CommandFrame)
    diag = rows.diagnostics.array
    if n:  # each tick's row is the last one logged at or before it
        at = np.zeros(n, dtype=np.int64)
        at[diag_ticks] = diag_ticks
        diag = diag[np.maximum.accumulate(at)]
    for j, name in enumerate(getters.diag_fields):
        enum = mode_enum if name == "mode" and mode_enum is not None else None
        if enum is None and first_diag is not None:
            enum = _enum_type(getattr(first_diag, name))
        names = {int(v): v.name for v in enum} if enum is not None else None
        log.add(Channel("diag", name, "", diag[:, j], kind="int", value_names=names))
    plant_rows = rows.plant.array
    for j, name in enumerate(truth_fields):
        log.add(Channel("truth", name, units.get(name) or unit_of(name), plant_rows[:, j]))
    for name in getters.extra_meas:
        log.add(Channel("truth", f"meas_{name}", unit_of(name), rows.meas_column(name)))
    driver_cols = (
        np.array(trace.speed_mps[:n], dtype=np.float64),
        np.array(grade[:n], dtype=np.float64),
        pedals[:, 2],
        pedals[:, 3],
    )
    for (name, unit), values in zip(DRIVER_FIELDS, driver_cols, strict=True):
        log.add(Channel("driver", name, unit, values))
    return log


class _RowArray:
    """An (n, width) array filled one row per tick by ``struct`` (native doubles, or int64).

    ``packer()`` gives the loop its ``pack_into``, a byte view of the array and the row size:
    row ``k`` is ``pack(buf, k * row_bytes, *values)``. ``release()`` frees the view (numpy
    keeps the array locked against resizing while a view is exported).
    """

    def __init__(self, n: int, width: int, code: str = "d") -> None:
        self.array: np.ndarray = np.empty((n, width), dtype=np.int64 if code == "q" else np.float64)
        self._struct = struct.Struct(f"{width}{code}")
        # memoryview cannot cast an empty shape; nothing is ever packed into an empty array
        self._buf = self.array.data.cast("B") if self.array.size else memoryview(bytearray())

    def packer(self) -> tuple[Callable[..., None], memoryview, int]:
        return self._struct.pack_into, self._buf, self._struct.size

    def release(self) -> None:
        self._buf.release()


def _enum_type(value: object) -> type[IntEnum] | None:
    t = type(value)
    return t if issubclass(t, IntEnum) else None


def _add_group(
    log: RunLog, group: Group, columns: list[tuple[str, np.ndarray]], record: type
) -> None:
    types = {f.name: f.type for f in dataclasses.fields(record)}
    for name, col in columns:
        kind = _kind_of(types[name])
        values: np.ndarray
        if kind == "bool":
            values = col.astype(np.bool_)
        elif kind == "int":
            values = col.astype(np.int64)
        else:
            values = col
        unit = "" if kind == "bool" else unit_of(name)
        log.add(Channel(group, name, unit, values, kind=kind))
