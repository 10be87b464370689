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

The loop is lean on purpose (the acceptance target is 40 us per tick, plant and controller
included): each tick's rows are packed by ``struct`` straight into preallocated arrays (no
Python objects kept per tick), bound methods live in locals, and the log's channels are column
views of those arrays. With the compiled plant (:class:`plant.fast.FastPlant`, what
``bench.simulate`` runs) step 5 and the next tick's truth record are one call that writes the
record into the log's row; the values are those of step 4 (nothing else touches the plant in
between), and ``tests/bench_tests/test_bench_fast_plant.py`` checks the logs are identical.
"""

from __future__ import annotations

import dataclasses
import gc
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from operator import attrgetter, itemgetter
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
    first_diag = _run_ticks(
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

    meas_get: Callable[[Any], tuple[Any, ...]]  # Measurements -> the sensor frame's fields
    extra_meas: tuple[str, ...]  # Measurements fields logged as truth ``meas_<name>``
    extra_get: Callable[[Any], tuple[Any, ...]] | None  # Measurements -> those, or None
    cmd_to_inputs: Callable[[Any], tuple[Any, ...]]  # CommandFrame -> PlantInputs but grade
    cmd_get: Callable[[Any], tuple[Any, ...]]  # CommandFrame -> every field, in field order
    diag_fields: tuple[str, ...]
    diag_get: Callable[[Any], tuple[Any, ...]]  # diagnostics record -> diag_fields


def _record_getters(
    measurement_fields: Sequence[str], truth_fields: Sequence[str], diag_fields: Sequence[str]
) -> _RecordGetters:
    meas_get = attrgetter(*MEASURED_SENSOR_FIELDS)
    extra_meas = tuple(
        f for f in measurement_fields if f not in MEASURED_SENSOR_FIELDS and f not in truth_fields
    )
    extra_get: Callable[[Any], tuple[Any, ...]] | None = None
    if len(extra_meas) > 1:
        extra_get = attrgetter(*extra_meas)
    elif extra_meas:
        one = attrgetter(extra_meas[0])

        def extra_get(m: Any) -> tuple[Any, ...]:
            return (one(m),)

    plant_order = [f for f in PLANT_INPUT_FIELDS if f != "grade_rad"]
    plant_from_cmd = {v: k for k, v in COMMAND_TO_PLANT.items()}
    cmd_to_inputs = attrgetter(*(plant_from_cmd[f] for f in plant_order))
    if PLANT_INPUT_FIELDS[-1] != "grade_rad":  # pragma: no cover - layout guard
        raise RuntimeError("PlantInputs layout changed: grade_rad must be its last field")
    cmd_get = attrgetter(*COMMAND_FIELDS)
    diag_fields = tuple(diag_fields)
    if len(diag_fields) < 2:  # attrgetter of one name returns a bare value, not a tuple
        raise ValueError("log at least two diagnostics fields")
    diag_get = attrgetter(*diag_fields)
    return _RecordGetters(
        meas_get, extra_meas, extra_get, cmd_to_inputs, cmd_get, diag_fields, diag_get
    )


@dataclass(frozen=True)
class _LogRows:
    """One preallocated row array per logged group, filled by the loop one row per tick.

    Every tick's rows are packed straight into them while their values are fresh in the cache:
    struct's native "d" / "q" copy each float's bits (and each int's value) as they are, about
    0.2 us for a sensor row. Keeping the rows as tuples of Python objects instead costs their
    conversion at the end (numpy on 100k scattered tuples) and freeing them all, and
    ``truth[k] = row`` alone takes 1.0 us (numpy first inspects the tuple as a nested sequence)
    against 0.5 us packed.
    """

    sensor: _RowArray  # key_on is constant: logged once, at assembly
    command: _RowArray
    diagnostics: _RowArray  # IntEnums are ints: names come at assembly
    truth: _RowArray
    extra: _RowArray
    driver: _RowArray  # force and integrator; the target speed and grade are the trace's

    @classmethod
    def allocate(cls, n: int, getters: _RecordGetters, *, n_truth: int) -> _LogRows:
        return cls(
            sensor=_RowArray(n, len(SENSOR_FIELDS) - 1),
            command=_RowArray(n, len(COMMAND_FIELDS)),
            diagnostics=_RowArray(n, len(getters.diag_fields), "q"),
            truth=_RowArray(n, n_truth),
            extra=_RowArray(n, len(getters.extra_meas)),
            driver=_RowArray(n, 2),
        )

    def release(self) -> None:
        """Free every array's byte view (the loop is done with them)."""
        for group in dataclasses.fields(self):
            getattr(self, group.name).release()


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
) -> Any:
    """The tick loop itself (module docstring, steps 1 to 5), filling ``rows`` and releasing
    their views whatever happens; returns the first diagnostics record. Everything the loop
    touches is a local: a bound method, a getter or a packer each."""
    n = trace.n_ticks
    dt = trace.dt_s
    meas_get = getters.meas_get
    extra_get = getters.extra_get
    cmd_to_inputs = getters.cmd_to_inputs
    cmd_get = getters.cmd_get
    diag_get = getters.diag_get
    s_pack, s_buf, s_w = rows.sensor.packer()
    c_pack, c_buf, c_w = rows.command.packer()
    d_pack, d_buf, d_w = rows.diagnostics.packer()
    t_pack, t_buf, t_w = rows.truth.packer()
    x_pack, x_buf, x_w = rows.extra.packer()
    r_pack, r_buf, r_w = rows.driver.packer()

    drv_step = driver.step
    ctl_step = controller.step
    plant_step = plant.step
    truth_row = plant.truth_row
    t_arr = rows.truth.array
    # A compiled plant (plant.fast.FastPlant) steps and writes the next tick's truth record
    # straight into the log's row in one call, on the input values, and answers with the
    # measurement values: no PlantInputs, Measurements or truth tuple per tick. Its answers
    # are tuples in Measurements field order, read by index instead of by name.
    step_logged: Callable[..., tuple[Any, ...]] | None = getattr(plant, "step_logged", None)
    m = initial_measurements
    if step_logged is not None:
        meas_get, extra_get, m = _tuple_getters(getters, initial_measurements)
        plant.truth_into(t_arr, 0)  # type: ignore[attr-defined]
    # Positional construction from getter tuples (layouts checked in _record_getters, at import).
    SF = fast_constructor(SensorFrame)
    PI = fast_constructor(PlantInputs)
    first_diag: Any = None

    cmd: Any = None
    cmd_t: tuple[Any, ...] = ()
    diag_t: tuple[Any, ...] = ()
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
            mv = meas_get(m)
            acc, brk = drv_step(k, mv[0])
            if k % controller_every == 0:
                frame = SF(acc, brk, *mv, key_on)
                cmd, diag = ctl_step(frame)
                cmd_t = cmd_get(cmd)
                if first_diag is None:
                    first_diag = diag
                diag_t = diag_get(diag)  # IntEnums are ints: converted once, at the end
                in_t = cmd_to_inputs(cmd)
                if step_logged is None:
                    inputs = PI(*in_t, grade[k])
            elif step_logged is None and grade[k] != grade[k - 1]:
                inputs = PI(*in_t, grade[k])
            s_pack(s_buf, k * s_w, acc, brk, *mv)
            c_pack(c_buf, k * c_w, *cmd_t)
            d_pack(d_buf, k * d_w, *diag_t)
            if extra_get is not None:
                x_pack(x_buf, k * x_w, *extra_get(m))
            r_pack(r_buf, k * r_w, driver.force_n, driver.integrator_n)
            if step_logged is not None:
                # truth row k was written with the step that led to it (row 0 before the loop)
                if k + 1 < n:
                    m = step_logged(t_arr, k + 1, *in_t, grade[k], dt)
            else:
                t_pack(t_buf, k * t_w, *truth_row())
                if k + 1 < n:
                    m = plant_step(inputs, dt)  # type: ignore[arg-type]
            if progress is not None and k % progress_every == 0:
                progress(k, n)
    except Exception as exc:
        raise ClosedLoopError(k, k * dt, exc) from exc
    finally:
        rows.release()
        if gc_was_enabled:
            gc.enable()
    return first_diag


def _tuple_getters(
    getters: _RecordGetters, initial_measurements: Any
) -> tuple[Callable[[Any], tuple[Any, ...]], Callable[[Any], tuple[Any, ...]] | None, Any]:
    """Getters by index for measurements answered as tuples in Measurements field order,
    and the initial measurements as such a tuple."""
    order = tuple(f.name for f in dataclasses.fields(Measurements))
    at = {name: i for i, name in enumerate(order)}
    meas_get = itemgetter(*(at[f] for f in MEASURED_SENSOR_FIELDS))
    extra_get: Callable[[Any], tuple[Any, ...]] | None = None
    if len(getters.extra_meas) > 1:
        extra_get = itemgetter(*(at[f] for f in getters.extra_meas))
    elif getters.extra_meas:
        one = at[getters.extra_meas[0]]

        def extra_get(m: Any) -> tuple[Any, ...]:
            return (m[one],)

    return meas_get, extra_get, attrgetter(*order)(initial_measurements)


def _assemble_log(
    trace: Resampled,
    grade: list[float],
    rows: _LogRows,
    getters: _RecordGetters,
    first_diag: Any,
    *,
    truth_fields: Sequence[str],
    mode_enum: type[IntEnum] | None,
    units: dict[str, str],
    key_on: bool,
    meta: dict[str, str] | None,
) -> RunLog:
    """The RunLog of the filled rows: channels are column views of one array per group (no
    per-column copies); enumerations get their member names as value names."""
    n = trace.n_ticks
    log = RunLog(dt_s=trace.dt_s, tick=np.arange(n, dtype=np.int64), meta=dict(meta or {}))
    _add_group(log, "sensor", [*SENSOR_FIELDS[:-1]], rows.sensor.array, SensorFrame)
    log.add(Channel("sensor", "key_on", "", np.full(n, key_on, dtype=np.bool_), kind="bool"))
    _add_group(log, "command", list(COMMAND_FIELDS), rows.command.array, CommandFrame)
    diag = rows.diagnostics.array
    for j, name in enumerate(getters.diag_fields):
        enum = mode_enum if name == "mode" and mode_enum is not None else None
        if enum is None and first_diag is not None:
            enum = _enum_type(getattr(first_diag, name))
        names = {int(v): v.name for v in enum} if enum is not None else None
        log.add(Channel("diag", name, "", diag[:, j], kind="int", value_names=names))
    for j, name in enumerate(truth_fields):
        log.add(Channel("truth", name, units.get(name) or unit_of(name), rows.truth.array[:, j]))
    for j, name in enumerate(getters.extra_meas):
        log.add(Channel("truth", f"meas_{name}", unit_of(name), rows.extra.array[:, j]))
    dr = rows.driver.array
    driver_cols = (
        np.array(trace.speed_mps[:n], dtype=np.float64),
        np.array(grade[:n], dtype=np.float64),
        dr[:, 0],
        dr[:, 1],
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


def _add_group(log: RunLog, group: Group, names: list[str], arr: np.ndarray, record: type) -> None:
    types = {f.name: f.type for f in dataclasses.fields(record)}
    for j, name in enumerate(names):
        kind = _kind_of(types[name])
        col = arr[:, j]
        values: np.ndarray
        if kind == "bool":
            values = col.astype(np.bool_)
        elif kind == "int":
            values = col.astype(np.int64)
        else:
            values = col
        unit = "" if kind == "bool" else unit_of(name)
        log.add(Channel(group, name, unit, values, kind=kind))
