"""A rig in one process: the plant and its driver on one side of a ``python-can`` bus, the
controller as a :class:`~bench.can.ecu.VirtualEcu` on the other.

Each controller period ``k`` (the bench's closed-loop order, :mod:`bench.closed_loop`):

1. the plant side's driver reads the measured speed and sets the pedals; the plant side sends
   the sensor frames (measurements at ``t_k``, pedals, key) encoded through the DBC;
2. the ECU reads them, steps the controller and sends its command and status frames;
3. the plant side reads the command frames, decodes them into a CommandFrame, maps it to
   PlantInputs with the cycle's grade at ``t_k`` and steps the plant to ``t_{k+1}``. A period
   without command frames holds the previous inputs, as actuators hold their last command.

What crosses the bus is only bytes, so the controller sees the DBC's quantisation of every
sensor and the plant that of every command: the rig is the bench's closed loop with the bus's
quantisation applied in process (:class:`~bench.can.codec.BusController`), and how far that
quantisation moves the commands is measured by :func:`bench.can.tube.command_tube` (from the
values the plant side sent, :attr:`RigResult.sensor`). Unpaced (:func:`run_rig`) the rig is
deterministic; ``hhb ecu --rig`` paces it on the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.can.codec import BusCodec, import_can
from bench.can.ecu import VirtualEcu
from bench.closed_loop import COMMAND_TO_PLANT, MEASURED_SENSOR_FIELDS
from bench.cycles import resample
from bench.driver import Driver, DriverParams
from bench.simulate import Setup, pedal_map, road_load


def virtual_bus(channel: str) -> Any:
    """A python-can virtual bus node on ``channel`` (in-process)."""
    can = import_can()
    return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)


class RigPlant:
    """The plant side: plant, driver and trace of ``setup`` (at the controller period)."""

    def __init__(self, setup: Setup, bus: Any, codec: BusCodec | None = None) -> None:
        import plant as plant_pkg
        from plant.signals import PlantInputs

        self.can = import_can()
        self.bus = bus
        self.codec = codec or BusCodec()
        self.period_s = float(setup.calibration.timing.period_s)
        self.trace = resample(setup.cycle, self.period_s)
        self.n = self.trace.n_ticks
        self.grade = self.trace.grade_rad.tolist()
        self.plant = plant_pkg.Plant(setup.params)
        self.m = self.plant.reset()
        self.driver = Driver(
            self.trace, road_load(setup.params), pedal_map(setup.calibration), DriverParams()
        )
        self._inputs_cls = PlantInputs
        self.inputs = PlantInputs()
        self.command_ids = self.codec.message_ids("command")
        self.status_id = self.codec.message_ids("diag")[0]
        self.latest: dict[int, bytes] = {}
        self.commands: dict[str, np.ndarray] = {
            c.field: np.full(self.n, math.nan)
            for c in self.codec.codings.values()
            if c.section == "command"
        }
        self.diag: dict[str, np.ndarray] = {
            c.field: np.full(self.n, -1, dtype=np.int64)
            for c in self.codec.codings.values()
            if c.section == "diag"
        }
        # what the plant side sent, before the DBC's quantisation (SI; flags as 0/1)
        self.sensor: dict[str, np.ndarray] = {
            c.field: np.full(self.n, math.nan)
            for c in self.codec.codings.values()
            if c.section == "sensor"
        }
        self.missing_periods = 0

    def send_sensors(self, k: int) -> None:
        """Step 1 of the module docstring."""
        m = self.m
        acc, brk = self.driver.step(k, m.vehicle_speed_mps)
        values: dict[str, Any] = {f: getattr(m, f) for f in MEASURED_SENSOR_FIELDS}
        values.update(accel_pedal=acc, brake_pedal=brk, key_on=True)
        for name, arr in self.sensor.items():
            arr[k] = values[name]
        for fid, data in self.codec.encode_values("sensor", values):
            self.bus.send(self.can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def apply_commands(self, k: int) -> None:
        """Step 3 of the module docstring."""
        got: dict[int, bytes] = {}
        while (msg := self.bus.recv(0.0)) is not None:
            got[msg.arbitration_id] = bytes(msg.data)
        if all(fid in got for fid in self.command_ids):
            cmd = self.codec.decode_record("command", got)
            self.inputs = self._inputs_cls(
                **{COMMAND_TO_PLANT[f]: getattr(cmd, f) for f in COMMAND_TO_PLANT},
                grade_rad=self.grade[k],
            )
            for name, arr in self.commands.items():
                arr[k] = getattr(cmd, name)
        else:
            self.missing_periods += 1
            self.inputs = _with_grade(self.inputs, self.grade[k])
        if self.status_id in got:
            for q, v in self.codec.decode_frame(self.status_id, got[self.status_id]).items():
                self.diag[q.partition(".")[2]][k] = int(v)
        if k + 1 < self.n:
            self.m = self.plant.step(self.inputs, self.period_s)


def _with_grade(inputs: Any, grade_rad: float) -> Any:
    import dataclasses

    return dataclasses.replace(inputs, grade_rad=grade_rad)


@dataclass
class RigResult:
    """What the plant side received, one row per period."""

    commands: dict[str, np.ndarray]  # decoded from the command frames
    diag: dict[str, np.ndarray]  # mode, sub_state, braking_tier and the fault masks from the status
    sensor: dict[str, np.ndarray]  # the values the plant side sent, before the quantisation
    n: int
    missing_periods: int


def run_rig(setup: Setup, channel: str = "hhb-rig", calibration: Any | None = None) -> RigResult:
    """Plant and ECU on a virtual bus over ``setup.cycle``, unpaced (module docstring)."""
    from controller import SupervisoryController

    codec = BusCodec()
    plant_bus = virtual_bus(channel)
    ecu_bus = virtual_bus(channel)
    try:
        side = RigPlant(setup, plant_bus, codec)
        ecu = VirtualEcu(SupervisoryController(calibration or setup.calibration), ecu_bus, codec)
        for k in range(side.n):
            side.send_sensors(k)
            ecu.receive()
            ecu.step()
            side.apply_commands(k)
    finally:
        plant_bus.shutdown()
        ecu_bus.shutdown()
    return RigResult(side.commands, side.diag, side.sensor, side.n, side.missing_periods)
