"""How far the DBC's quantisation may move the controller's commands: a tolerance tube per tick.

On the bus the controller reads each continuous sensor within half a raw step of its value and
its continuous commands reach the plant rounded to the nearest step (:mod:`bench.can.codec`).
Half a command step is what the rounding adds. What the sensors' half steps add depends on what
the controller does with them at that tick: its synchronisers and governors multiply a speed
error by a gain (one 0.25 rpm step of ring or carrier speed is about 56 P/M displacement steps
in the C1 synchroniser's ``pm_loaded``), and a decision taken against a threshold (the
accelerator's ``accel_on`` at 1 %) jumps when the sensor sits within half a step of it.

:func:`command_tube` measures that on the controller itself, from the DBC alone: besides the
reference run (the unquantised controller on the given sensor frames) it runs one twin per
continuous sensor, direction and pattern, with only that sensor moved by ``sensor_steps`` of its
DBC step, in two patterns: constant (the worst case for the proportional and integral paths) and
alternating from tick to tick (the worst case for the difference paths, such as the free-shaft
synchroniser's speed prediction from the P/M's acceleration). The tolerance of a continuous
command at tick ``k`` is half its step plus, summed over the sensors, the largest change any of
that sensor's twins made to it at ``k``:

    tol_k = lsb_cmd / 2 + sum over sensors s of max over twins of s |cmd_twin_k - cmd_ref_k|

Nothing in it is chosen by hand; the sum over sensors treats their errors as independent and
additive (the controller's response to each is measured, their superposition assumed).
Deterministic: the same frames give the same tube.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.can.codec import BusCodec
from controller.signals import SensorFrame

# A part in 1e9 on half a step, for the float rounding of the DBC-to-SI conversions (as
# bench.can.codec.quantisation_tolerances)
_FLOAT_SLACK = 1e-9
PATTERNS = ("constant", "alternating")


@dataclass(frozen=True)
class Tube:
    """Per continuous command field, per tick, in the field's SI unit.

    ``reference``: the unquantised controller's commands on the frames; ``tolerance``: the
    half-width of the tube around them; ``mode_ticks_moved``: per twin (``sensor +-pattern``),
    the ticks whose mode differs from the reference run's (0: the sensor's half step moves no
    mode decision).
    """

    reference: dict[str, np.ndarray]
    tolerance: dict[str, np.ndarray]
    mode_ticks_moved: dict[str, int]

    def outside(self, commands: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Per field, the ticks where ``commands`` leave the tube."""
        return {
            name: np.flatnonzero(np.abs(np.asarray(commands[name]) - ref) > self.tolerance[name])
            for name, ref in self.reference.items()
        }


def _frames(sensor: Mapping[str, np.ndarray], codec: BusCodec) -> list[SensorFrame]:
    """The SensorFrame of each tick from ``field -> values`` (flags and gear by their kind)."""
    columns: list[list[Any]] = []
    for f in dataclasses.fields(SensorFrame):
        values = np.asarray(sensor[f.name])
        kind = codec.codings[f"sensor.{f.name}"].kind
        if kind == "bool":
            columns.append((values != 0).tolist())
        elif kind == "int":
            columns.append(values.astype(np.int64).tolist())
        else:
            columns.append(values.astype(np.float64).tolist())
    return [SensorFrame(*row) for row in zip(*columns, strict=True)]


def _replay(
    controller: Any, frames: list[SensorFrame], fields: list[str]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    controller.reset()
    out = {f: np.empty(len(frames)) for f in fields}
    modes = np.empty(len(frames), dtype=np.int64)
    for k, frame in enumerate(frames):
        cmd, diag = controller.step(frame)
        modes[k] = int(diag.mode)
        for f in fields:
            out[f][k] = getattr(cmd, f)
    return out, modes


def command_tube(
    calibration: Any,
    sensor: Mapping[str, np.ndarray],
    codec: BusCodec | None = None,
    sensor_steps: float = 0.5,
) -> Tube:
    """The tube (module docstring) around the commands a fresh controller of ``calibration``
    answers to the sensor frames ``sensor`` (field -> one value per tick, SI).

    ``sensor_steps``: how many DBC steps each sensor may be off: 0.5 for the quantisation of
    the frames given; 1.0 when the frames compared with may themselves differ by up to half a
    step from those given (another run's).
    """
    from controller import SupervisoryController

    codec = codec or BusCodec()
    fields = [
        c.field for c in codec.codings.values() if c.section == "command" and c.kind == "float"
    ]
    frames = _frames(sensor, codec)
    controller = SupervisoryController(calibration)
    ref, ref_modes = _replay(controller, frames, fields)
    tolerance = {
        f: np.full(len(frames), 0.5 * codec.codings[f"command.{f}"].lsb_si() * (1 + _FLOAT_SLACK))
        for f in fields
    }
    moved: dict[str, int] = {}
    for s in codec.codings.values():
        if s.section != "sensor" or s.kind != "float":
            continue
        h = sensor_steps * s.lsb_si()
        worst = {f: np.zeros(len(frames)) for f in fields}
        for pattern in PATTERNS:
            for sign in (1.0, -1.0):
                twin = [
                    dataclasses.replace(
                        fr,
                        **{
                            s.field: getattr(fr, s.field)
                            + (sign * h if pattern == "constant" or k % 2 == 0 else -sign * h)
                        },
                    )
                    for k, fr in enumerate(frames)
                ]
                out, modes = _replay(controller, twin, fields)
                moved[f"{s.field} {'+' if sign > 0 else '-'}{pattern}"] = int(
                    np.count_nonzero(modes != ref_modes)
                )
                for f in fields:
                    np.maximum(worst[f], np.abs(out[f] - ref[f]), out=worst[f])
        for f in fields:
            tolerance[f] += worst[f]
    return Tube(ref, tolerance, moved)
