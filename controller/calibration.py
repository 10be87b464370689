"""Calibration schema of the supervisory controller, and loading of calibration TOML files.

A calibration is what a calibration engineer tunes: thresholds, hysteresis widths, debounce
times, tables (pedal map, engine operating line, shift schedule, braking deceleration) and the
few constants of the vehicle the ECU has to know (ratios, displacement, mass). It is a pydantic
model with ``extra="forbid"``; every field carries bounds, a unit and a description, and
cross-field validators check orderings, hysteresis widths and table shapes.

Units in the file are engineering units named in the field (``_bar``, ``_rpm``, ``_kmh``);
:mod:`controller.compiled` converts everything to SI and to tick counts once, so that the
per-step code never touches pydantic.

Load by name (``load_calibration("baseline")`` finds ``calibrations/baseline.toml``) or by path.
Any problem raises :class:`CalibrationError` with one line per problem naming the file, the
field (dotted path), the offending value and the allowed range. Tuning tools can build one from
a dict with ``Calibration.model_validate(data)`` (``set_by_path`` helps with dotted paths).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator


class CalibrationError(ValueError):
    """A calibration file or dict is invalid. ``problems`` holds one line per problem."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = problems
        super().__init__("\n".join(problems))


def F(
    ge: float | None, le: float | None, unit: str, description: str, default: Any = ..., **kw: Any
) -> Any:
    """A field with bounds, unit and description (the unit goes into the JSON Schema); required
    unless a ``default`` is given."""
    return Field(
        default,
        ge=ge,
        le=le,
        description=description,
        json_schema_extra={"unit": unit},
        allow_inf_nan=False,
        **kw,
    )


def T(unit: str, description: str, ge: float, le: float, min_length: int = 2) -> Any:
    """A required table (list of floats) whose elements are bounded."""
    return Field(
        ...,
        description=description,
        min_length=min_length,
        max_length=32,
        json_schema_extra={"unit": unit, "element_minimum": ge, "element_maximum": le},
    )


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, allow_inf_nan=False)


def _problem(field: str, value: Any, message: str) -> ValueError:
    # The loader turns this into "<file>: <section.field> = <value>: <message>".
    return ValueError(f"@{field}@{value!r}@{message}")


def _check_table(name: str, values: list[float], lo: float, hi: float) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v) or v < lo or v > hi:
            raise _problem(f"{name}[{i}]", v, f"out of range: allowed [{lo:g}, {hi:g}]")


def _check_increasing(name: str, values: list[float], strict: bool = True) -> None:
    for i in range(1, len(values)):
        if values[i] < values[i - 1] or (strict and values[i] == values[i - 1]):
            kind = "strictly increasing" if strict else "non-decreasing"
            raise _problem(
                f"{name}[{i}]",
                values[i],
                f"table not monotonic: must be {kind} (previous element {values[i - 1]!r})",
            )


class Meta(_Section):
    name: str = Field(..., min_length=1, max_length=40, description="Short name of the set")
    description: str = Field(..., max_length=400, description="What this set is for")


class Timing(_Section):
    period_s: float = F(0.001, 0.1, "s", "Controller period; timers count ticks of this length")


class Vehicle(_Section):
    """Vehicle knowledge: constants of the bus the ECU needs (must match the plant's defaults)."""

    test_mass_kg: float = F(3000, 40000, "kg", "Vehicle test mass (curb + hydraulics + load)")
    wheel_inertia_kgm2: float = F(0, 500, "kg m^2", "Rotating inertia reflected to the wheels")
    wheel_radius_m: float = F(0.2, 0.8, "m", "Tyre rolling radius")
    final_drive_ratio: float = F(1, 12, "1", "Final drive ratio")
    gear_ratios: list[float] = T("1", "Gearbox ratios, gear 1 first, strictly decreasing", 0.3, 10)
    gearbox_efficiency: float = F(0.5, 1, "1", "Gearbox efficiency (torque ratio, any gear)")
    final_drive_efficiency: float = F(0.5, 1, "1", "Final drive efficiency (torque ratio)")
    planetary_ratio: float = F(1.2, 5, "1", "beta = Z_ring / Z_sun of the coupler")
    pm_displacement_cc: float = F(10, 1000, "cm^3/rev", "P/M maximum displacement")
    pm_max_speed_rpm: float = F(500, 6000, "rpm", "P/M maximum continuous speed")
    pm_inertia_kgm2: float = F(0.001, 2, "kg m^2", "P/M rotor inertia (C2 open: its shaft alone)")
    pm_displacement_lag_s: float = F(0, 1, "s", "P/M displacement actuator time constant")
    engine_inertia_kgm2: float = F(0.1, 10, "kg m^2", "Engine inertia with flywheel (sun side)")
    coupler_inertia_kgm2: float = F(
        0,
        5,
        "kg m^2",
        "Coupler inertia at the carrier with C1 locked (sun, ring, carrier, planets): what the "
        "P/M accelerates with the engine in hydraulic drive",
    )
    accessory_power_w: float = F(
        0,
        50000,
        "W",
        "Estimated crank power of the belt-driven accessories while the engine turns at idle "
        "speed or above (fan, alternator, compressor); fed forward where the P/M turns the "
        "unfuelled engine",
    )
    engine_idle_speed_rpm: float = F(400, 1200, "rpm", "Engine idle speed")
    engine_max_speed_rpm: float = F(1500, 4000, "rpm", "Engine maximum speed")
    engine_firing_speed_rpm: float = F(100, 800, "rpm", "Speed above which fuelling fires it")
    engine_stall_speed_rpm: float = F(200, 900, "rpm", "Loaded engine stalls below this")
    engine_breakaway_torque_nm: float = F(0, 2000, "N m", "Torque a stopped engine resists with")
    engine_speed_axis_rpm: list[float] = T("rpm", "Speed axis of the engine curves", 0, 5000)
    engine_wot_torque_nm: list[float] = T("N m", "Wide-open-throttle torque over speed", 0, 5000)
    engine_drag_torque_nm: list[float] = T(
        "N m", "Estimated motoring drag magnitude (fuel cut) over speed", 0, 2000
    )
    reservoir_pressure_bar: float = F(0, 50, "bar", "Low-pressure reservoir pressure")
    friction_brake_max_torque_nm: float = F(1000, 200000, "N m", "Service brakes, total at wheels")
    c0_capacity_nm: float = F(
        100, 20000, "N m", "Launch clutch C0 kinetic capacity at full command"
    )
    c1_capacity_nm: float = F(100, 20000, "N m", "Clutch C1 kinetic capacity at full command")
    c2_capacity_nm: float = F(100, 20000, "N m", "Clutch C2 kinetic capacity at full command")

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table("gear_ratios", self.gear_ratios, 0.3, 10)
        for i in range(1, len(self.gear_ratios)):
            if self.gear_ratios[i] >= self.gear_ratios[i - 1]:
                raise _problem(
                    f"gear_ratios[{i}]",
                    self.gear_ratios[i],
                    "table not monotonic: gear ratios must be strictly decreasing",
                )
        n = len(self.engine_speed_axis_rpm)
        _check_table("engine_speed_axis_rpm", self.engine_speed_axis_rpm, 0, 5000)
        _check_increasing("engine_speed_axis_rpm", self.engine_speed_axis_rpm)
        for name in ("engine_wot_torque_nm", "engine_drag_torque_nm"):
            values = getattr(self, name)
            if len(values) != n:
                raise _problem(
                    name,
                    f"{len(values)} elements",
                    f"wrong table shape: needs {n} elements (one per engine_speed_axis_rpm)",
                )
            _check_table(name, values, 0, 5000 if name == "engine_wot_torque_nm" else 2000)
        if not (
            self.engine_firing_speed_rpm
            < self.engine_stall_speed_rpm
            < self.engine_idle_speed_rpm
            < self.engine_max_speed_rpm
        ):
            raise _problem(
                "engine_firing_speed_rpm",
                self.engine_firing_speed_rpm,
                "broken ordering: need firing < stall < idle < max engine speed",
            )
        return self


class Accumulator(_Section):
    precharge_bar: float = F(10, 400, "bar", "Gas pre-charge pressure")
    min_pressure_bar: float = F(10, 400, "bar", "Working minimum p_min: never motor at or below")
    max_pressure_bar: float = F(10, 450, "bar", "Working maximum p_max: never pump at or above")
    relief_pressure_bar: float = F(10, 450, "bar", "Relief valve cracking pressure")
    gas_volume_l: float = F(1, 2000, "L", "Gas volume at the pre-charge pressure (bladder size)")

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not (
            self.precharge_bar
            < self.min_pressure_bar
            < self.max_pressure_bar
            < self.relief_pressure_bar
        ):
            raise _problem(
                "min_pressure_bar",
                self.min_pressure_bar,
                "broken ordering: need precharge < min_pressure < max_pressure < relief_pressure",
            )
        return self


class Pedals(_Section):
    accel_on: float = F(0.001, 0.5, "1", "Accelerator counts as pressed at or above this")
    accel_off: float = F(0, 0.5, "1", "Accelerator counts as released below this")
    brake_on: float = F(0.001, 0.5, "1", "Brake pedal counts as pressed at or above this")
    brake_off: float = F(0, 0.5, "1", "Brake pedal counts as released below this")
    stop_speed_kmh: float = F(0.1, 10, "km/h", "Vehicle counts as stopped below this")
    standstill_hold_torque_nm: float = F(
        0, 60000, "N m", "Friction brake held at standstill while the accelerator is released"
    )
    launch_hold_torque_nm: float = Field(
        8000.0,
        ge=0,
        le=60000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "N m"},
        description=(
            "Hill hold: the standstill hold stays on into the launch until the estimated drive "
            "torque at the wheels reaches the lesser of this and the driver's demand (the wheel "
            "torque that holds the design grade: 8 % at a 20 t crush load is 7.8 kN m)"
        ),
    )
    launch_gain_min_mps2: float = Field(
        0.1,
        ge=0,
        le=5,
        allow_inf_nan=False,
        json_schema_extra={"unit": "m/s^2"},
        description=(
            "A hydraulic launch below the stop speed gaining at least this (the filtered "
            "acceleration estimate) goes on in hydraulic drive to the stop speed, where engine "
            "drive's crawl bridge keeps the P/M driving while the engine starts, rather than "
            "ending into a standstill restart (guards.crawl_handover_due)"
        ),
    )
    launch_hold_timeout_s: float = Field(
        3.0,
        ge=0,
        le=10,
        allow_inf_nan=False,
        json_schema_extra={"unit": "s"},
        description="Hill hold: released at the latest this long after the accelerator is pressed",
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not self.accel_off < self.accel_on:
            raise _problem("accel_off", self.accel_off, "hysteresis: need accel_off < accel_on")
        if not self.brake_off < self.brake_on:
            raise _problem("brake_off", self.brake_off, "hysteresis: need brake_off < brake_on")
        return self


class PedalMap(_Section):
    """Wheel torque demanded by the accelerator, over vehicle speed (rows) and pedal (columns)."""

    speed_axis_kmh: list[float] = T("km/h", "Row axis: vehicle speed", 0, 150)
    pedal_axis: list[float] = T("1", "Column axis: accelerator pedal position", 0, 1)
    wheel_torque_nm: list[list[float]] = Field(
        ...,
        description="Demanded wheel torque, one row per speed, one column per pedal; "
        "non-decreasing along the pedal",
        min_length=2,
        max_length=32,
        json_schema_extra={"unit": "N m", "element_minimum": 0, "element_maximum": 100000},
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table("speed_axis_kmh", self.speed_axis_kmh, 0, 150)
        _check_increasing("speed_axis_kmh", self.speed_axis_kmh)
        _check_table("pedal_axis", self.pedal_axis, 0, 1)
        _check_increasing("pedal_axis", self.pedal_axis)
        if self.pedal_axis[0] != 0.0 or self.pedal_axis[-1] != 1.0:
            raise _problem("pedal_axis", self.pedal_axis, "axis must run from 0 to 1")
        rows, cols = len(self.speed_axis_kmh), len(self.pedal_axis)
        if len(self.wheel_torque_nm) != rows:
            raise _problem(
                "wheel_torque_nm",
                f"{len(self.wheel_torque_nm)} rows",
                f"wrong table shape: needs {rows} rows (one per speed_axis_kmh) of {cols}",
            )
        for r, row in enumerate(self.wheel_torque_nm):
            if len(row) != cols:
                raise _problem(
                    f"wheel_torque_nm[{r}]",
                    f"{len(row)} columns",
                    f"wrong table shape: needs {cols} columns (one per pedal_axis)",
                )
            _check_table(f"wheel_torque_nm[{r}]", row, 0, 100000)
            _check_increasing(f"wheel_torque_nm[{r}]", row, strict=False)
        return self


class OperatingLine(_Section):
    """Engine operating line for hybrid drive: speed to hold for a torque (near best BSFC)."""

    engine_torque_axis_nm: list[float] = T("N m", "Engine torque axis", 0, 3000)
    engine_speed_rpm: list[float] = T("rpm", "Engine speed on the line, non-decreasing", 0, 5000)

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table("engine_torque_axis_nm", self.engine_torque_axis_nm, 0, 3000)
        _check_increasing("engine_torque_axis_nm", self.engine_torque_axis_nm)
        if len(self.engine_speed_rpm) != len(self.engine_torque_axis_nm):
            raise _problem(
                "engine_speed_rpm",
                f"{len(self.engine_speed_rpm)} elements",
                f"wrong table shape: needs {len(self.engine_torque_axis_nm)} elements",
            )
        _check_table("engine_speed_rpm", self.engine_speed_rpm, 0, 5000)
        _check_increasing("engine_speed_rpm", self.engine_speed_rpm, strict=False)
        return self


class Shift(_Section):
    """Shift schedule over vehicle speed; a row per gear change, columns at pedal 0 and pedal 1."""

    upshift_speed_kmh: list[list[float]] = Field(
        ...,
        description="Upshift n -> n+1 above this speed; rows n = 1..N-1, cols [pedal 0, pedal 1]",
        min_length=1,
        max_length=10,
        json_schema_extra={"unit": "km/h"},
    )
    downshift_speed_kmh: list[list[float]] = Field(
        ...,
        description="Downshift n+1 -> n below this speed; rows n = 1..N-1, cols [pedal 0, pedal 1]",
        min_length=1,
        max_length=10,
        json_schema_extra={"unit": "km/h"},
    )
    regen_downshift_speed_kmh: list[float] = T(
        "km/h",
        "While regenerating: downshift n+1 -> n below this speed, rows n = 1..N-1",
        0,
        150,
        1,
    )
    min_hysteresis_kmh: float = F(0.5, 30, "km/h", "Least gap between an up- and a downshift line")
    min_time_between_shifts_s: float = F(0, 10, "s", "Least time from one shift to the next")
    pm_speed_margin: float = F(0.5, 1, "1", "Regen gear keeps the P/M below this x its max speed")

    @model_validator(mode="after")
    def _check(self) -> Self:
        for name in ("upshift_speed_kmh", "downshift_speed_kmh"):
            table = getattr(self, name)
            for r, row in enumerate(table):
                if len(row) != 2:
                    raise _problem(
                        f"{name}[{r}]",
                        f"{len(row)} columns",
                        "wrong table shape: needs 2 columns [pedal 0, pedal 1]",
                    )
                _check_table(f"{name}[{r}]", row, 0, 150)
            for c in range(2):
                _check_increasing(f"{name}[*][{c}]", [row[c] for row in table])
        if len(self.downshift_speed_kmh) != len(self.upshift_speed_kmh):
            raise _problem(
                "downshift_speed_kmh",
                f"{len(self.downshift_speed_kmh)} rows",
                f"wrong table shape: needs {len(self.upshift_speed_kmh)} rows like upshift",
            )
        if len(self.regen_downshift_speed_kmh) != len(self.upshift_speed_kmh):
            raise _problem(
                "regen_downshift_speed_kmh",
                f"{len(self.regen_downshift_speed_kmh)} elements",
                f"wrong table shape: needs {len(self.upshift_speed_kmh)} elements",
            )
        _check_increasing("regen_downshift_speed_kmh", self.regen_downshift_speed_kmh)
        for r, (up, down) in enumerate(
            zip(self.upshift_speed_kmh, self.downshift_speed_kmh, strict=True)
        ):
            for c in range(2):
                if down[c] > up[c] - self.min_hysteresis_kmh:
                    raise _problem(
                        f"downshift_speed_kmh[{r}][{c}]",
                        down[c],
                        f"hysteresis too narrow: must be <= upshift {up[c]!r} - "
                        f"min_hysteresis_kmh {self.min_hysteresis_kmh!r}",
                    )
        return self


class Hydraulics(_Section):
    """Hybrid strategy: when the accumulator launches, restarts the engine, or assists."""

    enabled: bool = Field(..., description="False: hydraulics never used (conventional bus)")
    start_stop_enabled: bool = Field(..., description="Stop the engine at standstill")
    engine_stop_delay_s: float = F(0, 30, "s", "Standstill time before the engine is stopped")
    restart_min_pressure_bar: float = F(
        0, 450, "bar", "Engine may stay off at standstill only at or above this pressure"
    )
    crank_min_pressure_bar: float = F(0, 450, "bar", "Hydraulic (P/M) cranking needs this much")
    launch_min_pressure_bar: float = F(0, 450, "bar", "Hydraulic drive may start at or above this")
    launch_exit_pressure_bar: float = F(0, 450, "bar", "Hydraulic drive ends below this")
    engine_min_run_s: float = F(
        0,
        60,
        "s",
        "Engine drive stops the running engine for hydraulic drive only once it has run this "
        "long since it started; 0: at once",
        default=0.0,
    )
    takeover_min_stretch_s: float = F(
        0,
        60,
        "s",
        "Engine drive stops the running engine for hydraulic drive only when the "
        "accumulator's energy down to the exit pressure (the gas expanding adiabatically) "
        "covers the power the P/M would give (the demand and the engine it turns) for at "
        "least this long; 0: no such check",
        default=0.0,
    )
    motoring_cutoff_margin_bar: float = F(
        0.1, 50, "bar", "Motoring modes end this far above min_pressure (p_min)"
    )
    pumping_cutoff_margin_bar: float = F(
        0.1, 50, "bar", "Regeneration ends this far below max_pressure (p_max)"
    )
    hydraulic_drive_max_speed_kmh: float = F(1, 100, "km/h", "Hydraulic drive ends above this")
    hydraulic_drive_speed_hysteresis_kmh: float = F(
        0.5, 30, "km/h", "Hydraulic drive may start only this far below its max speed"
    )
    hydraulic_drive_max_torque_fraction: float = F(
        0.1, 3, "1", "Demand above this fraction of P/M capacity ends hydraulic drive"
    )
    hydraulic_drive_enter_torque_fraction: float = F(
        0.1, 3, "1", "Engine drive hands over to hydraulic drive only below this fraction"
    )
    hydraulic_drive_handover_margin: float = F(
        1.0,
        3.0,
        "1",
        "In a launch (gearbox input below the launch speed) hydraulic drive hands over to "
        "the engine once what the engine would give through C0 slip at the launch speed is "
        "this factor above the P/M's net torque at the pressure and the driver asks at "
        "least that much",
        default=1.1,
    )
    full_load_assist: bool = Field(
        False,
        description="Engine drive at full load with C0 and C1 locked: C2 is synchronised and "
        "the P/M adds what the driver asks beyond the engine's full-load torque "
        "(controller.assist)",
    )
    assist_enter_pressure_bar: float = F(
        0,
        450,
        "bar",
        "The full-load assist begins only at or above this pressure; its torque is the whole "
        "shortfall from this pressure up",
        default=185.0,
    )
    assist_min_pressure_bar: float = F(
        0,
        450,
        "bar",
        "The full-load assist's torque falls linearly to zero from assist_enter_pressure down "
        "to this pressure, where C2 is let go (hysteresis against assist_enter_pressure)",
        default=170.0,
    )
    assist_min_torque_nm: float = F(
        0,
        1000,
        "N m",
        "The full-load assist begins only for a shortfall (carrier torque the demand asks "
        "beyond the engine's full-load torque) of at least this much",
        default=50.0,
    )
    assist_release_s: float = F(
        0,
        10,
        "s",
        "The full-load assist lets C2 go once it has asked no torque for this long",
        default=0.5,
    )
    crank_ring_torque_nm: float = F(0, 3000, "N m", "P/M torque cranking the engine")
    dynamic_start_throttle: float = F(0, 1, "1", "Throttle while the engine fires in a start")
    hybrid_enabled: bool = Field(..., description="Allow hybrid drive (C1 off, C2 on)")
    hybrid_enter_pressure_bar: float = F(0, 450, "bar", "Hybrid drive may start at or above")
    hybrid_exit_pressure_bar: float = F(0, 450, "bar", "Hybrid drive ends below this")
    hybrid_min_speed_kmh: float = F(0, 100, "km/h", "Hybrid drive window: lowest speed")
    hybrid_max_speed_kmh: float = F(0, 120, "km/h", "Hybrid drive window: highest speed")
    hybrid_max_engine_torque_nm: float = F(
        0,
        3000,
        "N m",
        "Hybrid drive may start only where the engine's share of the demand (1 / (1 + beta) of "
        "the carrier torque: sun, ring and carrier stand as 1 : beta : -(1 + beta)) is at most "
        "this; it ends above this plus hybrid_torque_hysteresis_nm",
    )
    hybrid_min_engine_torque_nm: float = F(
        0,
        3000,
        "N m",
        "Hybrid drive may start only where the engine's share of the demand is at least this "
        "(a demand worth splitting); it ends below this less hybrid_torque_hysteresis_nm",
        default=0.0,
    )
    hybrid_torque_hysteresis_nm: float = F(
        0,
        500,
        "N m",
        "Hysteresis of the hybrid-drive torque window: it ends this far outside the engine "
        "torques it may start at",
        default=0.0,
    )
    hybrid_speed_hysteresis_kmh: float = F(
        0,
        20,
        "km/h",
        "Hysteresis of the hybrid-drive speed window: it ends this far outside "
        "[hybrid_min_speed_kmh, hybrid_max_speed_kmh]",
        default=0.0,
    )
    hybrid_shift_margin_kmh: float = F(
        0,
        20,
        "km/h",
        "Hybrid drive ends this far inside the shift schedule's up- and downshift speeds of "
        "the gear engaged (a gear change is made in engine drive, not with C1 open) and may "
        "start only twice as far inside them",
        default=0.0,
    )
    hybrid_min_gear: int = F(
        1,
        10,
        "1",
        "Hybrid drive may start only in this gear or above: in 1st the P/M (ring) reaches the "
        "shift gate's speed limit at 13 km/h, so that a launch leaves hybrid drive within a "
        "second of entering it, by a resynchronisation of C1 under full demand",
        default=1,
    )
    hybrid_min_dwell_s: float = F(
        0,
        30,
        "s",
        "Least time in hybrid drive before its window may end it (braking, a stop, a fault "
        "end it at once)",
        default=0.0,
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not self.launch_exit_pressure_bar < self.launch_min_pressure_bar:
            raise _problem(
                "launch_exit_pressure_bar",
                self.launch_exit_pressure_bar,
                "hysteresis: need launch_exit_pressure < launch_min_pressure",
            )
        if not self.crank_min_pressure_bar <= self.restart_min_pressure_bar:
            raise _problem(
                "crank_min_pressure_bar",
                self.crank_min_pressure_bar,
                "broken ordering: need crank_min_pressure <= restart_min_pressure",
            )
        if not self.hybrid_exit_pressure_bar < self.hybrid_enter_pressure_bar:
            raise _problem(
                "hybrid_exit_pressure_bar",
                self.hybrid_exit_pressure_bar,
                "hysteresis: need hybrid_exit_pressure < hybrid_enter_pressure",
            )
        if not self.hybrid_min_engine_torque_nm < self.hybrid_max_engine_torque_nm:
            raise _problem(
                "hybrid_min_engine_torque_nm",
                self.hybrid_min_engine_torque_nm,
                "broken ordering: need hybrid_min_engine_torque < hybrid_max_engine_torque",
            )
        if not self.assist_min_pressure_bar < self.assist_enter_pressure_bar:
            raise _problem(
                "assist_min_pressure_bar",
                self.assist_min_pressure_bar,
                "hysteresis: need assist_min_pressure < assist_enter_pressure",
            )
        if not self.hybrid_min_speed_kmh < self.hybrid_max_speed_kmh:
            raise _problem(
                "hybrid_min_speed_kmh",
                self.hybrid_min_speed_kmh,
                "broken ordering: need hybrid_min_speed < hybrid_max_speed",
            )
        if (
            not self.hydraulic_drive_enter_torque_fraction
            < self.hydraulic_drive_max_torque_fraction
        ):
            raise _problem(
                "hydraulic_drive_enter_torque_fraction",
                self.hydraulic_drive_enter_torque_fraction,
                "hysteresis: need enter fraction < hydraulic_drive_max_torque_fraction",
            )
        if self.hydraulic_drive_speed_hysteresis_kmh >= self.hydraulic_drive_max_speed_kmh:
            raise _problem(
                "hydraulic_drive_speed_hysteresis_kmh",
                self.hydraulic_drive_speed_hysteresis_kmh,
                "hysteresis wider than the hydraulic drive speed range",
            )
        return self


class Braking(_Section):
    pedal_axis: list[float] = T("1", "Brake pedal axis", 0, 1)
    decel_mps2: list[float] = T("m/s^2", "Demanded deceleration over brake pedal", 0, 12)
    z1: float = F(0.005, 1, "1", "Braking intensity threshold low -> middle tier")
    z2: float = F(0.005, 1, "1", "Braking intensity threshold middle -> high tier")
    z_hysteresis: float = F(0.001, 0.2, "1", "Full width of the hysteresis band around z1 and z2")
    regen_min_speed_kmh: float = F(0, 30, "km/h", "Regeneration ends below this speed")
    regen_enter_speed_kmh: float = F(0, 40, "km/h", "Regeneration may start at or above this")
    reaction_margin: float = F(
        0.1, 1, "1", "Fraction of the estimated sun reaction (drag/breakaway) the P/M may use"
    )
    min_regen_ring_torque_nm: float = F(
        0, 2000, "N m", "Low/middle tiers need a sun reaction worth at least this ring torque"
    )
    min_dwell_s: float = F(0, 5, "s", "Least time in a braking tier before changing tier")
    high_tier_while_c1_locked: bool = Field(
        False,
        description=(
            "Braking that begins with C1 locked (engine or hydraulic drive) at or above "
            "high_tier_while_c1_locked_min_speed_kmh takes the high tier whatever z, and the high "
            "tier hands over to the C1-open tiers only below that speed: no C1 release and "
            "resynchronisation at brake onset. Off: the tiers follow z (PHYSICS.md 9)"
        ),
    )
    c1_open_min_speed_rpm: float = Field(
        1000.0,
        ge=0,
        le=3000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "rpm"},
        description=(
            "The C1-open tiers (low, middle) are entered only while the gearbox input (carrier "
            "at C0 lock-up) turns at least this fast: slower, C1 could not be locked again by the "
            "engine (it idles faster), so braking keeps C1 in the high tier"
        ),
    )
    c1_relock_speed_rpm: float = Field(
        850.0,
        ge=0,
        le=3000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "rpm"},
        description=(
            "A C1-open tier hands over to the high tier (C1 locked again) once the gearbox input "
            "falls below this, while the engine could still be governed to it (above idle)"
        ),
    )
    regen_stop_horizon_s: float = F(
        0,
        20,
        "s",
        "Below the C1-relock speed a running engine idles through friction braking (brake "
        "taps at a creep), except when the bus, braked, decelerates to rest within this "
        "time (speed over its measured deceleration): the engine would stop at rest anyway, "
        "so regeneration takes the braking; 0: never",
        default=0.0,
    )
    overrun_fuel_hold_s: float = Field(
        0.0,
        ge=0,
        le=10,
        allow_inf_nan=False,
        json_schema_extra={"unit": "s"},
        description=(
            "An engine running when braking begins stays fuelled in overrun (zero throttle: above "
            "idle its governor injects nothing, the same drag as unfuelled) for this long into the "
            "braking, so that a brake tap does not stop it and the accelerator after it needs no "
            "restart; 0: the regeneration tiers cut the fuel at once"
        ),
    )
    overrun_fuel_min_speed_rpm: float = Field(
        800.0,
        ge=0,
        le=3000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "rpm"},
        description=(
            "The overrun fuel hold ends as soon as the engine turns slower than this (above "
            "idle: nearer idle its governor would inject fuel and push against the braking)"
        ),
    )
    high_tier_while_c1_locked_min_speed_kmh: float = Field(
        18.0,
        ge=0,
        le=100,
        allow_inf_nan=False,
        json_schema_extra={"unit": "km/h"},
        description=(
            "Speed floor of high_tier_while_c1_locked: slower, the tiers follow z (the engine's "
            "drag in 1st and 2nd gear costs more than the C1 release)"
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table("pedal_axis", self.pedal_axis, 0, 1)
        _check_increasing("pedal_axis", self.pedal_axis)
        if len(self.decel_mps2) != len(self.pedal_axis):
            raise _problem(
                "decel_mps2",
                f"{len(self.decel_mps2)} elements",
                f"wrong table shape: needs {len(self.pedal_axis)} elements (one per pedal_axis)",
            )
        _check_table("decel_mps2", self.decel_mps2, 0, 12)
        _check_increasing("decel_mps2", self.decel_mps2, strict=False)
        if not self.z1 < self.z2:
            raise _problem("z1", self.z1, f"broken ordering: need z1 < z2 (z2 = {self.z2!r})")
        h = self.z_hysteresis
        if not (self.z1 - h / 2 > 0 and self.z1 + h / 2 < self.z2 - h / 2):
            raise _problem(
                "z_hysteresis",
                h,
                "hysteresis too wide: bands z1 +- h/2 and z2 +- h/2 must be positive and apart",
            )
        if not self.c1_relock_speed_rpm < self.c1_open_min_speed_rpm:
            raise _problem(
                "c1_relock_speed_rpm",
                self.c1_relock_speed_rpm,
                "hysteresis: need c1_relock_speed < c1_open_min_speed",
            )
        if not self.regen_min_speed_kmh < self.regen_enter_speed_kmh:
            raise _problem(
                "regen_min_speed_kmh",
                self.regen_min_speed_kmh,
                "hysteresis: need regen_min_speed < regen_enter_speed",
            )
        return self


class Clutches(_Section):
    slip_tolerance_rpm: float = F(1, 500, "rpm", "A clutch may be applied only within this slip")
    lock_timeout_s: float = F(0.1, 10, "s", "From asking for a clutch to its lock-up, else fault")
    release_pressure_bar: float = F(0, 20, "bar", "A clutch counts as released below this")
    release_timeout_s: float = F(0.01, 5, "s", "Longest wait for a release before going on")
    launch_engine_speed_rpm: float = F(500, 2000, "rpm", "Engine speed held while C0 slips")
    launch_torque_gain: float = F(0.1, 5, "1", "C0 capacity = gain x carrier torque demand")
    min_mode_dwell_s: float = F(0, 5, "s", "Least time in a driving mode before leaving it")
    coupled_fire_min_speed_rpm: float = Field(
        550.0,
        ge=0,
        le=2000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "rpm"},
        description=(
            "Least gearbox input speed (in gear) at which a stopped engine is fired coupled "
            "(C1 and C0 locked, turned by the bus): above its stall speed by a margin for the "
            "load steps of a gear engagement. Below it the engine is started with C0 open "
            "while the P/M, C2 held, keeps driving"
        ),
    )
    coupled_below_idle_min_torque_nm: float = Field(
        350.0,
        ge=0,
        le=5000,
        allow_inf_nan=False,
        json_schema_extra={"unit": "N m"},
        description=(
            "Below idle speed the engine runs coupled (C1 and C0 locked: fired while turned by "
            "the bus, or lugging) only while the driver asks at least this carrier torque; "
            "less, and its idle governor would drive the bus faster than asked: C0 opens and "
            "the engine launches through C0 slip"
        ),
    )


class Control(_Section):
    pm_speed_bandwidth_radps: float = F(0.5, 50, "rad/s", "P/M speed governor bandwidth")
    engine_speed_bandwidth_radps: float = F(0.5, 50, "rad/s", "Engine speed governor bandwidth")
    sync_max_displacement: float = F(0.01, 1, "1", "Largest displacement used to synchronise")
    pm_loss_feedforward: float = F(
        0,
        0.5,
        "1",
        "Displacement that balances the P/M's own friction (its Coulomb loss, proportional to "
        "the pressure): fed forward by the free-shaft governor (C2 open) and by hydraulic drive",
    )
    pm_speed_integral_gain: float = F(
        0, 10, "1/rad", "P/M free-shaft governor: integral gain, displacement per rad of error"
    )
    engine_speed_integral_gain_nm_per_rad: float = F(
        0,
        200,
        "N m/rad",
        "Engine synchroniser (C1, C0): integral gain, torque per rad of speed error; removes "
        "the steady error of loads the drag feed-forward does not know (accessories)",
    )
    hybrid_speed_gain_nm_per_radps: float = F(
        0, 1000, "N m/(rad/s)", "Hybrid drive: extra ring torque per rad/s engine over-speed"
    )
    acceleration_filter_s: float = F(
        0.001,
        1,
        "s",
        "Time constant of the gearbox-input acceleration estimate (the inertia feed-forward of "
        "hydraulic drive)",
    )


class EngineStart(_Section):
    crank_timeout_s: float = F(0.2, 10, "s", "An attempt fails if the engine has not fired by then")
    max_attempts: int = Field(
        ...,
        ge=1,
        le=10,
        description="Attempts before the fault latches",
        json_schema_extra={"unit": "1"},
    )
    retry_pause_s: float = F(0, 10, "s", "Pause between attempts")
    starter_speed_limit_rpm: float = F(100, 800, "rpm", "Electric starter released above this")


class Faults(_Section):
    range_debounce_s: float = F(0, 2, "s", "Out-of-range must persist this long")
    missing_debounce_s: float = F(0, 2, "s", "NaN / missing must persist this long")
    frozen_time_s: float = F(0.1, 30, "s", "A live signal unchanged this long is frozen")
    implausible_debounce_s: float = F(0, 2, "s", "Implausible rate must persist this long")
    overpressure_bar: float = F(10, 500, "bar", "Accumulator over-pressure limit")
    overpressure_debounce_s: float = F(0, 2, "s", "Over-pressure must persist this long")
    pm_overspeed_rpm: float = F(500, 8000, "rpm", "P/M over-speed limit")
    pm_overspeed_debounce_s: float = F(0, 2, "s", "Over-speed must persist this long")
    max_vehicle_accel_mps2: float = F(1, 100, "m/s^2", "Faster vehicle-speed change is implausible")
    max_engine_accel_radps2: float = F(
        100, 1e5, "rad/s^2", "Faster engine-speed change is implausible"
    )
    max_pressure_rate_bar_per_s: float = F(
        10, 1e5, "bar/s", "Faster accumulator-pressure change is implausible"
    )
    frozen_min_speed_kmh: float = F(0, 100, "km/h", "Vehicle speed is checked for freezing above")
    frozen_min_displacement: float = F(
        0.01, 1, "1", "Pressure is checked for freezing while |displacement cmd| is above this"
    )
    frozen_speed_tolerance_kmh: float = Field(
        0.1,
        ge=0.001,
        le=5,
        allow_inf_nan=False,
        json_schema_extra={"unit": "km/h"},
        description=(
            "Vehicle speed counts as unchanged while within this of its value at the window's "
            "start (25 quanta of a CAN wheel-speed signal's 1/256 km/h)"
        ),
    )
    frozen_speed_evidence_kmh: float = Field(
        1.0,
        ge=0.001,
        le=20,
        allow_inf_nan=False,
        json_schema_extra={"unit": "km/h"},
        description=(
            "Vehicle speed is frozen only if, over the window, the carrier speed (C0 locked, "
            "gear engaged) shows the bus's speed changing by more than this"
        ),
    )
    frozen_pressure_tolerance_bar: float = Field(
        0.05,
        ge=0.001,
        le=10,
        allow_inf_nan=False,
        json_schema_extra={"unit": "bar"},
        description=(
            "Pressure counts as unchanged while within this of its value at the window's start "
            "(a few quanta of a 0-400 bar sensor read with 14 bits, 0.024 bar)"
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not self.frozen_speed_tolerance_kmh < self.frozen_speed_evidence_kmh:
            raise _problem(
                "frozen_speed_tolerance_kmh",
                self.frozen_speed_tolerance_kmh,
                "broken ordering: need frozen_speed_tolerance < frozen_speed_evidence",
            )
        return self


class FaultReaction(_Section):
    """What a detected fault does (docs/faults.md): retry, degrade, heal, latch."""

    clutch_retries: int = Field(
        2,
        ge=0,
        le=10,
        json_schema_extra={"unit": "1"},
        description=(
            "A clutch not locked within lock_timeout_s is released and synchronised again this "
            "many times before the sequencing fault counts as an occurrence"
        ),
    )
    clutch_retry_backoff_s: float = Field(
        0.5,
        ge=0,
        le=10,
        allow_inf_nan=False,
        json_schema_extra={"unit": "s"},
        description="Pause with the clutch released before the first retry; doubles each retry",
    )
    degrade_time_s: float = Field(
        30.0,
        ge=0,
        le=600,
        allow_inf_nan=False,
        json_schema_extra={"unit": "s"},
        description=(
            "After an occurrence (retries exhausted) the hydraulic functions are inhibited "
            "(engine only) this long, then allowed again"
        ),
    )
    clutch_latch_occurrences: int = Field(
        3,
        ge=1,
        le=20,
        json_schema_extra={"unit": "1"},
        description="A clutch fault latches (limp home until key-off) at this many occurrences",
    )
    sensor_heal_time_s: float = Field(
        2.0,
        ge=0,
        le=60,
        allow_inf_nan=False,
        json_schema_extra={"unit": "s"},
        description="A healable sensor fault heals once its condition has been absent this long",
    )
    sensor_latch_occurrences: int = Field(
        3,
        ge=1,
        le=20,
        json_schema_extra={"unit": "1"},
        description="A healable sensor fault latches at its n-th occurrence in one key cycle",
    )


class Calibration(BaseModel):
    """One complete calibration set. Every section is required."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    meta: Meta
    timing: Timing
    vehicle: Vehicle
    accumulator: Accumulator
    pedals: Pedals
    pedal_map: PedalMap
    operating_line: OperatingLine
    shift: Shift
    hydraulics: Hydraulics
    braking: Braking
    clutches: Clutches
    control: Control
    engine_start: EngineStart
    faults: Faults
    fault_reaction: FaultReaction = Field(
        FaultReaction.model_validate({}),
        description="Fault reaction policy (docs/faults.md); optional, defaults as shown",
    )

    @model_validator(mode="after")
    def _cross(self) -> Self:
        acc, hyd = self.accumulator, self.hydraulics
        n_gears = len(self.vehicle.gear_ratios)
        if len(self.shift.upshift_speed_kmh) != n_gears - 1:
            raise _problem(
                "shift.upshift_speed_kmh",
                f"{len(self.shift.upshift_speed_kmh)} rows",
                f"wrong table shape: needs {n_gears - 1} rows for {n_gears} gears",
            )
        low = acc.min_pressure_bar + hyd.motoring_cutoff_margin_bar
        high = acc.max_pressure_bar - hyd.pumping_cutoff_margin_bar
        for name in (
            "launch_exit_pressure_bar",
            "launch_min_pressure_bar",
            "crank_min_pressure_bar",
            "restart_min_pressure_bar",
            "hybrid_exit_pressure_bar",
            "hybrid_enter_pressure_bar",
            "assist_min_pressure_bar",
            "assist_enter_pressure_bar",
        ):
            v = getattr(hyd, name)
            if not low <= v <= high:
                raise _problem(
                    f"hydraulics.{name}",
                    v,
                    f"broken ordering: must lie in [p_min + motoring margin, p_max - pumping "
                    f"margin] = [{low:g}, {high:g}] bar",
                )
        if not acc.max_pressure_bar < self.faults.overpressure_bar:
            raise _problem(
                "faults.overpressure_bar",
                self.faults.overpressure_bar,
                f"broken ordering: must exceed accumulator.max_pressure_bar {acc.max_pressure_bar}",
            )
        if not self.vehicle.pm_max_speed_rpm < self.faults.pm_overspeed_rpm:
            raise _problem(
                "faults.pm_overspeed_rpm",
                self.faults.pm_overspeed_rpm,
                f"broken ordering: must exceed vehicle.pm_max_speed_rpm "
                f"{self.vehicle.pm_max_speed_rpm}",
            )
        b = self.braking
        if b.overrun_fuel_hold_s > 0 and not (
            b.overrun_fuel_min_speed_rpm > self.vehicle.engine_idle_speed_rpm
        ):
            raise _problem(
                "braking.overrun_fuel_min_speed_rpm",
                self.braking.overrun_fuel_min_speed_rpm,
                f"broken ordering: must exceed vehicle.engine_idle_speed_rpm "
                f"{self.vehicle.engine_idle_speed_rpm}",
            )
        if not self.pedals.standstill_hold_torque_nm <= self.vehicle.friction_brake_max_torque_nm:
            raise _problem(
                "pedals.standstill_hold_torque_nm",
                self.pedals.standstill_hold_torque_nm,
                "out of range: must not exceed vehicle.friction_brake_max_torque_nm",
            )
        idle = self.vehicle.engine_idle_speed_rpm
        if not idle < self.braking.c1_relock_speed_rpm:
            raise _problem(
                "braking.c1_relock_speed_rpm",
                self.braking.c1_relock_speed_rpm,
                f"broken ordering: must exceed vehicle.engine_idle_speed_rpm {idle:g} (the "
                "engine must be able to govern the sun to it)",
            )
        ol = self.operating_line.engine_speed_rpm
        v = self.vehicle
        if ol[0] < v.engine_idle_speed_rpm or ol[-1] > v.engine_max_speed_rpm:
            raise _problem(
                "operating_line.engine_speed_rpm",
                ol,
                f"out of range: must lie within idle {v.engine_idle_speed_rpm:g} and max "
                f"{v.engine_max_speed_rpm:g} rpm",
            )
        return self


# --- loading ---------------------------------------------------------------------------------


def _describe_bounds(model: type[BaseModel], loc: tuple[Any, ...]) -> str:
    """The allowed range of the field at loc, from its metadata, for error messages."""
    cls: Any = model
    info = None
    for part in loc:
        if not isinstance(part, str) or not (
            isinstance(cls, type) and issubclass(cls, BaseModel) and part in cls.model_fields
        ):
            break
        info = cls.model_fields[part]
        cls = info.annotation
    if info is None:
        return ""
    lo = hi = None
    for m in info.metadata:
        lo = getattr(m, "ge", lo)
        hi = getattr(m, "le", hi)
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    unit = extra.get("unit", "")
    if lo is None and hi is None:
        lo, hi = extra.get("element_minimum"), extra.get("element_maximum")
    if lo is None and hi is None:
        return f" [{unit}]" if unit else ""
    return f" (allowed [{lo}, {hi}] {unit})".rstrip()


def _format_errors(source: str, err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        msg = str(e["msg"])
        value = e.get("input")
        if e["type"] == "value_error" and "@" in msg:
            # Our own cross-field problem: "@field@value@message", field relative to the section.
            _, field, val, text = msg.split("@", 3)
            path = ".".join(str(p) for p in loc)
            dotted = f"{path}.{field}" if path and not field.startswith(path) else field
            if "." in field and not path:
                dotted = field
            lines.append(f"{source}: {dotted} = {val}: {text}")
            continue
        dotted = ".".join(str(p) for p in loc)
        kind = e["type"]
        if kind == "missing":
            lines.append(f"{source}: {dotted}: missing field [missing]")
        elif kind == "extra_forbidden":
            lines.append(f"{source}: {dotted} = {value!r}: unknown field [extra_forbidden]")
        else:
            bounds = _describe_bounds(Calibration, loc)
            lines.append(f"{source}: {dotted} = {value!r}: {msg} [{kind}]{bounds}")
    return lines


def validate_calibration(data: dict[str, Any], source: str = "<dict>") -> Calibration:
    """Validate a dict (as read from TOML); raise CalibrationError with one line per problem."""
    try:
        return Calibration.model_validate(data)
    except ValidationError as err:
        raise CalibrationError(source, _format_errors(source, err)) from None


def resolve_calibration_path(name_or_path: str | Path) -> Path:
    """A shipped name (``baseline``) or a path to a TOML file."""
    text = str(name_or_path)
    if not text.endswith(".toml") and "/" not in text and "\\" not in text:
        from calibrations import calibration_dir, shipped_names

        if text not in shipped_names():
            raise CalibrationError(
                text,
                [
                    f"{text}: no shipped calibration of that name (known: "
                    f"{', '.join(shipped_names())}) and not a .toml path"
                ],
            )
        return calibration_dir() / f"{text}.toml"
    return Path(text)


def read_toml(
    path: Path, error: Callable[[str, list[str]], Exception] = CalibrationError
) -> dict[str, Any]:
    """A TOML file's contents; an unreadable or malformed file raises ``error(file, [line])``
    with the file named (calibration and scenario files share this)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise error(str(path), [f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(str(path), [f"{path}: not valid TOML: {exc}"]) from None


def load_calibration_dict(name_or_path: str | Path) -> tuple[Path, dict[str, Any]]:
    path = resolve_calibration_path(name_or_path)
    return path, read_toml(path)


def load_calibration(name_or_path: str | Path) -> Calibration:
    """Load and validate a calibration by shipped name or by path."""
    path, data = load_calibration_dict(name_or_path)
    return validate_calibration(data, str(path))


def get_by_path(cal: Calibration | dict[str, Any], dotted: str) -> Any:
    """Value at a dotted path (``braking.z1``, ``vehicle.gear_ratios.0``)."""
    node: Any = cal.model_dump() if isinstance(cal, Calibration) else cal
    for part in dotted.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def set_by_path(cal: Calibration | dict[str, Any], dotted: str, value: Any) -> Calibration:
    """A validated copy of cal with the field at the dotted path set to value."""
    data = cal.model_dump() if isinstance(cal, Calibration) else _deepcopy(cal)
    parts = dotted.split(".")
    node: Any = data
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node[part]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        if last not in node:
            raise CalibrationError(dotted, [f"<set>: {dotted}: unknown field [extra_forbidden]"])
        node[last] = value
    return validate_calibration(data, f"<set {dotted}>")


def _deepcopy(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _deepcopy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deepcopy(v) for v in x]
    return x


def field_unit(dotted: str) -> str:
    """The unit of the field at a dotted path ('' if unknown)."""
    cls: Any = Calibration
    info = None
    for part in dotted.split("."):
        if isinstance(cls, type) and issubclass(cls, BaseModel) and part in cls.model_fields:
            info = cls.model_fields[part]
            cls = info.annotation
        else:
            break
    if info is None or not isinstance(info.json_schema_extra, dict):
        return ""
    return str(info.json_schema_extra.get("unit", ""))


def flatten(cal: Calibration) -> dict[str, Any]:
    """Every leaf field as dotted path -> value (tables stay lists)."""
    out: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            out[prefix] = node

    walk("", cal.model_dump())
    return out
