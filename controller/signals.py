"""Signals that cross the controller boundary: one sensor frame in, one command frame out.

The supervisory controller runs every 10 ms. It sees nothing of the plant but a
:class:`SensorFrame`, and it answers with a :class:`CommandFrame` (what the actuators are told)
and :class:`Diagnostics` (what the ECU reports about itself). All three are frozen, slotted
records so that a logged frame can be replayed bit-for-bit.

Units are SI and carried in the field name. Speeds are shaft speeds in rad/s, positive in the
forward driving direction of rotation.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """What the ECU measures, sampled once per controller period.

    | name | unit | range | sign / meaning |
    |---|---|---|---|
    | accel_pedal | 1 | [0, 1] | 0 released, 1 floored |
    | brake_pedal | 1 | [0, 1] | 0 released, 1 full service brake |
    | vehicle_speed_mps | m/s | [0, 40] | forward positive (the bus does not reverse here) |
    | engine_speed_radps | rad/s | [0, 320] | crankshaft = sun gear, forward positive |
    | pm_speed_radps | rad/s | [-450, 450] | pump/motor shaft; equals ring speed while C2 is locked |
    | ring_speed_radps | rad/s | [-450, 450] | ring gear of the coupler |
    | carrier_speed_radps | rad/s | [-50, 320] | carrier = coupler output towards C0 and gearbox |
    | accumulator_pressure_pa | Pa | [0, 45e6] | high-pressure accumulator, absolute (as the calibration) |
    | accumulator_gas_temperature_k | K | [200, 450] | nitrogen in the bladder |
    | c0_pressure_pa | Pa | [0, 3e6] | launch clutch apply pressure |
    | c1_pressure_pa | Pa | [0, 3e6] | clutch C1 (sun to carrier) apply pressure |
    | c2_pressure_pa | Pa | [0, 3e6] | clutch C2 (P/M to ring) apply pressure |
    | c0_locked | bool | | launch clutch C0 has no slip |
    | c1_locked | bool | | C1 has no slip |
    | c2_locked | bool | | C2 has no slip |
    | engine_running | bool | | the engine fires on its own (not cranking, not stalled) |
    | gear | 1 | {0, 1..5} | engaged gear; 0 while a shift is in progress or in neutral |
    | key_on | bool | | ignition key |
    """

    accel_pedal: float
    brake_pedal: float
    vehicle_speed_mps: float
    engine_speed_radps: float
    pm_speed_radps: float
    ring_speed_radps: float
    carrier_speed_radps: float
    accumulator_pressure_pa: float
    accumulator_gas_temperature_k: float
    c0_pressure_pa: float
    c1_pressure_pa: float
    c2_pressure_pa: float
    c0_locked: bool
    c1_locked: bool
    c2_locked: bool
    engine_running: bool
    gear: int
    key_on: bool


@dataclass(frozen=True, slots=True)
class CommandFrame:
    """What the controller commands, held by the actuators until the next period.

    | name | unit | range | sign / meaning |
    |---|---|---|---|
    | engine_start_request | bool | | crank with the electric starter (a hydraulic start leaves it False) |
    | fuel_enable | bool | | injection allowed; False stops the engine (fuel cut) |
    | throttle | 1 | [0, 1] | fraction of wide-open-throttle torque; the idle governor acts beneath it |
    | c0_capacity_cmd | 1 | [0, 1] | launch clutch apply pressure, fraction of full clamp |
    | c1_capacity_cmd | 1 | [0, 1] | clutch C1 apply pressure, fraction of full clamp |
    | c2_capacity_cmd | 1 | [0, 1] | clutch C2 apply pressure, fraction of full clamp |
    | pm_displacement_cmd | 1 | [-1, 1] | P/M displacement fraction; torque on the ring is x V_g dp / 2 pi, so x > 0 drives the ring forward (motoring while it turns forward) and x < 0 brakes it (pumping into the accumulator) |
    | friction_brake_torque_nm | N m | [0, 60000] | total service-brake torque at the wheels, opposing motion |
    | requested_gear | 1 | {0, 1..5} | gear the gearbox should engage; 0 neutral |
    """

    engine_start_request: bool
    fuel_enable: bool
    throttle: float
    c0_capacity_cmd: float
    c1_capacity_cmd: float
    c2_capacity_cmd: float
    pm_displacement_cmd: float
    friction_brake_torque_nm: float
    requested_gear: int


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """What the controller reports about itself each period (logged as the ``diag`` group).

    | name | unit | range | meaning |
    |---|---|---|---|
    | mode | enum | :class:`controller.modes.Mode` (0..11) | operating mode; an ``IntEnum``, log it as an integer with the member names as value names |
    | sub_state | enum | :class:`controller.modes.SubState` (0..12) | clutch-sequence phase (releasing, synchronising, engaging) or the mode's activity (cranking, launch, ...) |
    | fault_codes | bitmask | :class:`controller.modes.Fault` bits | faults whose reaction is in force (confirmed and not healed, or latched); non-zero means limp home |
    | braking_tier | enum | :class:`controller.modes.BrakingTier` (0..4) | 0 not braking, 1 low, 2 middle, 3 high, 4 friction only |
    | latched_faults | bitmask | :class:`controller.modes.Fault` bits | faults latched until the key cycles: a technician must look at them (docs/faults.md) |
    | fault_memory | bitmask | :class:`controller.modes.Fault` bits | every fault confirmed since key-on, healed or not, including sequencing occurrences that only degraded the bus |
    """

    mode: int
    sub_state: int
    fault_codes: int
    braking_tier: int
    latched_faults: int = 0
    fault_memory: int = 0


# The signal tables above are wider than the line limit on purpose (one row per field).
# ruff: noqa: E501
