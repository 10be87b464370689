"""The project's DBC (``hhb.dbc``) loaded with ``cantools``, and the controller's signals on it.

Each :class:`~controller.signals.SensorFrame`, :class:`~controller.signals.CommandFrame` and
:class:`~controller.signals.Diagnostics` field travels as one DBC signal (:data:`SIGNALS`). The
DBC carries the units a bus ECU would use (%, km/h, rpm, bar, degC, Nm); the conversion to the
SI units of the field names is exact and affine (:data:`DBC_UNIT_TO_SI`), applied after
``cantools`` has scaled the raw value.

Encoding rounds to the nearest raw step (as ``cantools`` does) and saturates at what the raw
field can hold, not at the DBC's ``[min|max]``: a value outside the documented range still
reaches the bus, and a receiver flags it (:meth:`BusCodec.out_of_range`). Decoding is
``cantools``' ``raw * scale + offset`` then the SI conversion, the same function on every path
(closed loop on the bus, replay of a log, the ECU), so one set of bytes gives one float.

The quantisation of a continuous signal is one raw step in SI (:meth:`BusCodec.lsb_si`); a
value sent and decoded is within half of it (:func:`quantisation_tolerances`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal

from controller.signals import CommandFrame, Diagnostics, SensorFrame

DBC_RESOURCE = "hhb.dbc"
CAN_INSTALL_HINT = "CAN needs the optional extra 'can' (cantools, python-can): pip install '.[can]'"

Section = Literal["sensor", "command", "diag"]

# (section, field) -> (message, signal). Every field of the three records, nothing else.
SIGNALS: dict[tuple[Section, str], tuple[str, str]] = {
    ("sensor", "accel_pedal"): ("HHB_SensDriver", "AccelPedalPos"),
    ("sensor", "brake_pedal"): ("HHB_SensDriver", "BrakePedalPos"),
    ("sensor", "vehicle_speed_mps"): ("HHB_SensDriver", "VehicleSpeed"),
    ("sensor", "key_on"): ("HHB_SensDriver", "KeyOn"),
    ("sensor", "engine_speed_radps"): ("HHB_SensShafts", "EngineSpeed"),
    ("sensor", "pm_speed_radps"): ("HHB_SensShafts", "PmSpeed"),
    ("sensor", "ring_speed_radps"): ("HHB_SensShafts", "RingSpeed"),
    ("sensor", "carrier_speed_radps"): ("HHB_SensShafts", "CarrierSpeed"),
    ("sensor", "accumulator_pressure_pa"): ("HHB_SensHydraulics", "AccuPressure"),
    ("sensor", "accumulator_gas_temperature_k"): ("HHB_SensHydraulics", "AccuGasTemp"),
    ("sensor", "c0_pressure_pa"): ("HHB_SensHydraulics", "C0Pressure"),
    ("sensor", "c1_pressure_pa"): ("HHB_SensHydraulics", "C1Pressure"),
    ("sensor", "c2_pressure_pa"): ("HHB_SensDriveline", "C2Pressure"),
    ("sensor", "c0_locked"): ("HHB_SensDriveline", "C0Locked"),
    ("sensor", "c1_locked"): ("HHB_SensDriveline", "C1Locked"),
    ("sensor", "c2_locked"): ("HHB_SensDriveline", "C2Locked"),
    ("sensor", "engine_running"): ("HHB_SensDriveline", "EngineRunning"),
    ("sensor", "gear"): ("HHB_SensDriveline", "Gear"),
    ("command", "throttle"): ("HHB_VcuPowertrain", "Throttle"),
    ("command", "pm_displacement_cmd"): ("HHB_VcuPowertrain", "PmDisplacementCmd"),
    ("command", "friction_brake_torque_nm"): ("HHB_VcuPowertrain", "FrictionBrakeTorqueCmd"),
    ("command", "engine_start_request"): ("HHB_VcuPowertrain", "EngineStartRequest"),
    ("command", "fuel_enable"): ("HHB_VcuPowertrain", "FuelEnable"),
    ("command", "requested_gear"): ("HHB_VcuPowertrain", "RequestedGear"),
    ("command", "c0_capacity_cmd"): ("HHB_VcuClutches", "C0CapacityCmd"),
    ("command", "c1_capacity_cmd"): ("HHB_VcuClutches", "C1CapacityCmd"),
    ("command", "c2_capacity_cmd"): ("HHB_VcuClutches", "C2CapacityCmd"),
    ("diag", "mode"): ("HHB_VcuStatus", "Mode"),
    ("diag", "sub_state"): ("HHB_VcuStatus", "SubState"),
    ("diag", "braking_tier"): ("HHB_VcuStatus", "BrakingTier"),
    ("diag", "fault_codes"): ("HHB_VcuStatus", "FaultCodes"),
    ("diag", "latched_faults"): ("HHB_VcuStatus", "LatchedFaults"),
    ("diag", "fault_memory"): ("HHB_VcuStatus", "FaultMemory"),
}
SECTION_RECORD: dict[Section, type] = {
    "sensor": SensorFrame,
    "command": CommandFrame,
    "diag": Diagnostics,
}
# DBC unit -> (factor, offset) with si = value * factor + offset.
DBC_UNIT_TO_SI: dict[str, tuple[float, float]] = {
    "": (1.0, 0.0),
    "%": (0.01, 0.0),
    "km/h": (1.0 / 3.6, 0.0),
    "rpm": (math.pi / 30.0, 0.0),
    "bar": (1e5, 0.0),
    "degC": (1.0, 273.15),
    "Nm": (1.0, 0.0),
}


class CanUnavailableError(RuntimeError):
    """cantools or python-can is not installed; the message says how to install it."""


def import_cantools() -> Any:
    try:
        import cantools
    except ImportError as exc:
        raise CanUnavailableError(f"{CAN_INSTALL_HINT} ({exc})") from None
    return cantools


def import_can() -> Any:
    try:
        import can
    except ImportError as exc:
        raise CanUnavailableError(f"{CAN_INSTALL_HINT} ({exc})") from None
    if getattr(can, "__file__", None) is None:  # a directory named can/ on sys.path, not python-can
        raise CanUnavailableError(f"{CAN_INSTALL_HINT} ('can' is not python-can)")
    return can


def dbc_text() -> str:
    """The shipped DBC's text."""
    return resources.files("bench.can").joinpath(DBC_RESOURCE).read_text(encoding="utf-8")


def load_database() -> Any:
    """The shipped DBC as a ``cantools`` database (strict: overlapping signals are refused)."""
    cantools = import_cantools()
    return cantools.database.load_string(dbc_text(), database_format="dbc")


@dataclass(frozen=True)
class SignalCoding:
    """How one field travels: its message and signal, kind and the DBC-to-SI conversion."""

    section: Section
    field: str
    message: str
    signal: str
    kind: Literal["float", "int", "bool"]
    unit: str  # the DBC's
    scale: float
    offset: float
    minimum: float | None  # DBC range, in the DBC's unit
    maximum: float | None
    raw_min: int
    raw_max: int
    si_factor: float
    si_offset: float
    scale_c: Any = 1  # cantools' own scale and offset objects (an int where it parsed one)
    offset_c: Any = 0

    @property
    def qname(self) -> str:
        return f"{self.section}.{self.field}"

    def lsb_si(self) -> float:
        """One raw step, in the field's SI unit."""
        return self.scale * self.si_factor

    def to_raw(self, value: float) -> int:
        """The raw integer a transmitter sends for the SI ``value`` (nearest, saturated)."""
        if self.kind != "float":
            raw = int(value)
        else:
            if not math.isfinite(value):
                raise ValueError(f"{self.qname} = {value!r} cannot be sent as {self.signal}")
            raw = round(((value - self.si_offset) / self.si_factor - self.offset) / self.scale)
        return min(max(raw, self.raw_min), self.raw_max)

    def to_si(self, physical: float) -> Any:
        """The field's value from ``cantools``' scaled (physical) value."""
        if self.kind == "bool":
            return physical != 0
        if self.kind == "int":
            return int(physical)
        return physical * self.si_factor + self.si_offset


def _kind(cls: type, name: str) -> Literal["float", "int", "bool"]:
    t = {f.name: f.type for f in dataclasses.fields(cls)}[name]
    return "bool" if t in ("bool", bool) else "int" if t in ("int", int) else "float"


class BusCodec:
    """The controller's records to and from CAN frames, per the shipped DBC."""

    def __init__(self, db: Any | None = None) -> None:
        self.db = db if db is not None else load_database()
        self.codings: dict[str, SignalCoding] = {}
        for (section, name), (msg_name, sig_name) in SIGNALS.items():
            msg = self.db.get_message_by_name(msg_name)
            sig = msg.get_signal_by_name(sig_name)
            unit = sig.unit or ""
            if unit not in DBC_UNIT_TO_SI:
                raise ValueError(f"{DBC_RESOURCE}: {sig_name}: unit {unit!r} has no SI map")
            factor, off = DBC_UNIT_TO_SI[unit]
            bits = sig.length
            if sig.is_signed:
                raw_min, raw_max = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
            else:
                raw_min, raw_max = 0, (1 << bits) - 1
            self.codings[f"{section}.{name}"] = SignalCoding(
                section,
                name,
                msg_name,
                sig_name,
                _kind(SECTION_RECORD[section], name),
                unit,
                float(sig.scale),
                float(sig.offset),
                None if sig.minimum is None else float(sig.minimum),
                None if sig.maximum is None else float(sig.maximum),
                raw_min,
                raw_max,
                factor,
                off,
                sig.scale,
                sig.offset,
            )
        # Per message, in DBC order: its frame ID, cantools message, and (coding, getter) pairs.
        self.messages: dict[str, Any] = {}
        self._encoders: dict[Section, list[tuple[Any, list[SignalCoding]]]] = {}
        for section in ("sensor", "command", "diag"):
            per_msg: dict[str, list[SignalCoding]] = {}
            for c in self.codings.values():
                if c.section == section:
                    per_msg.setdefault(c.message, []).append(c)
            self._encoders[section] = [
                (self.db.get_message_by_name(m), cs) for m, cs in per_msg.items()
            ]
            for m in per_msg:
                self.messages[m] = self.db.get_message_by_name(m)
        self.by_frame_id: dict[int, Any] = {m.frame_id: m for m in self.messages.values()}
        self._by_signal: dict[tuple[str, str], SignalCoding] = {
            (c.message, c.signal): c for c in self.codings.values()
        }
        self._makers: dict[Section, Callable[..., Any]] = {
            s: SECTION_RECORD[s] for s in ("sensor", "command", "diag")
        }
        self._quantisers: dict[Section, list[SignalCoding]] = {
            s: [c for c in self.codings.values() if c.section == s]
            for s in ("sensor", "command", "diag")
        }

    def message_ids(self, section: Section) -> list[int]:
        return [m.frame_id for m, _ in self._encoders[section]]

    def encode(self, section: Section, record: Any) -> list[tuple[int, bytes]]:
        """The frames (ID, payload) carrying ``record`` (a SensorFrame, CommandFrame or
        Diagnostics), in DBC order."""
        out = []
        for msg, codings in self._encoders[section]:
            raw = {c.signal: c.to_raw(getattr(record, c.field)) for c in codings}
            out.append((msg.frame_id, bytes(msg.encode(raw, scaling=False, strict=False))))
        return out

    def encode_values(self, section: Section, values: dict[str, Any]) -> list[tuple[int, bytes]]:
        """As :meth:`encode`, from a mapping field -> value (a log's row)."""
        out = []
        for msg, codings in self._encoders[section]:
            raw = {c.signal: c.to_raw(values[c.field]) for c in codings}
            out.append((msg.frame_id, bytes(msg.encode(raw, scaling=False, strict=False))))
        return out

    def decode_frame(self, frame_id: int, data: bytes) -> dict[str, Any]:
        """``qname -> SI value`` of every mapped signal in one frame (``cantools`` decodes)."""
        return self.si_values(frame_id, self.decode_physical(frame_id, data))

    def si_values(self, frame_id: int, physical: dict[str, float]) -> dict[str, Any]:
        """``qname -> SI value`` from a frame's decoded values in the DBC's units."""
        name = self.by_frame_id[frame_id].name
        by_signal = self._by_signal
        return {
            c.qname: c.to_si(v)
            for s, v in physical.items()
            if (c := by_signal.get((name, s))) is not None
        }

    def decode_physical(self, frame_id: int, data: bytes) -> dict[str, float]:
        """``signal -> value in the DBC's unit`` of one frame, as ``cantools`` scales it."""
        msg = self.by_frame_id[frame_id]
        return dict(msg.decode(data, decode_choices=False, scaling=True))

    def out_of_range(self, frame_id: int, physical: dict[str, float]) -> list[tuple[str, float]]:
        """The signals of a decoded frame outside their DBC ``[min|max]``: (qname, value)."""
        msg = self.by_frame_id[frame_id]
        bad = []
        for s, v in physical.items():
            c = self._by_signal.get((msg.name, s))
            if c is None:
                continue
            lo = -math.inf if c.minimum is None else c.minimum
            hi = math.inf if c.maximum is None else c.maximum
            # cantools' scaled values carry the float error of raw * scale: allow a part in 1e9
            slack = 1e-9 * max(abs(lo), abs(hi), c.scale) if math.isfinite(lo + hi) else 0.0
            if v < lo - slack or v > hi + slack:
                bad.append((c.qname, float(v)))
        return bad

    def record(self, section: Section, values: dict[str, Any]) -> Any:
        """The record of ``section`` from ``field -> SI value``."""
        return self._makers[section](**values)

    def decode_record(self, section: Section, frames: dict[int, bytes]) -> Any:
        """The record of ``section`` from its frames (frame ID -> payload), ``cantools``
        decoding each."""
        values: dict[str, Any] = {}
        for msg, _ in self._encoders[section]:
            for q, v in self.decode_frame(msg.frame_id, frames[msg.frame_id]).items():
                values[q.partition(".")[2]] = v
        return self.record(section, values)

    def roundtrip(self, section: Section, record: Any) -> Any:
        """``record`` as a receiver decodes it after the bus: encoded to bytes and decoded, both
        by ``cantools`` (the reference for :meth:`quantise`)."""
        return self.decode_record(section, dict(self.encode(section, record)))

    def quantise(self, section: Section, record: Any) -> Any:
        """The same record as :meth:`roundtrip`, bit for bit, without the bytes: ``cantools``
        decodes ``raw * scale + offset``, computed here from the raw value a transmitter sends.
        About a tenth of the cost; a test holds the two equal."""
        values = {}
        for c in self._quantisers[section]:
            raw = c.to_raw(getattr(record, c.field))
            values[c.field] = c.to_si(raw * c.scale_c + c.offset_c)
        return self._makers[section](**values)


def quantisation_tolerances(codec: BusCodec, section: Section = "command") -> dict[str, float]:
    """Half a raw step in SI, per continuous field of ``section``: the largest error of a value
    sent and decoded (with a part in 1e9 for the float rounding of the conversions)."""
    return {
        c.field: 0.5 * c.lsb_si() * (1.0 + 1e-9)
        for c in codec.codings.values()
        if c.section == section and c.kind == "float"
    }


class BusController:
    """A controller that reads its sensor frames and writes its commands through the bus.

    Both pass through the DBC's quantisation (:meth:`BusCodec.quantise`), as on a rig; the
    diagnostics are returned as the controller made them. Deterministic: the same frames give
    the same bytes and so the same decoded values.
    """

    def __init__(self, inner: Any, codec: BusCodec) -> None:
        self.inner = inner
        self.codec = codec

    def reset(self) -> None:
        self.inner.reset()

    def step(self, frame: SensorFrame) -> tuple[CommandFrame, Any]:
        cmd, diag = self.inner.step(self.codec.quantise("sensor", frame))
        return self.codec.quantise("command", cmd), diag
