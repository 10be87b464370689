"""Sensor checks and fault debouncing.

Every tick the monitor checks the raw :class:`~controller.signals.SensorFrame`:

| fault | detected how (debounce field in ``faults``) |
|---|---|
| SENSOR_MISSING | a float channel NaN/inf, gear not an integer (``missing_debounce_s``) |
| SENSOR_OUT_OF_RANGE | a channel outside ``VALID_RANGES`` (``range_debounce_s``) |
| SENSOR_IMPLAUSIBLE | speed or pressure rate beyond physics (``implausible_debounce_s``) |
| SENSOR_FROZEN | vehicle speed within ``frozen_speed_tolerance_kmh`` of its window-start value |
| | while the carrier speed (C0 locked, a gear engaged) moves the implied vehicle speed by |
| | more than ``frozen_speed_evidence_kmh``; or pressure within ``frozen_pressure_tolerance_bar`` |
| | while the P/M displaces with C2 locked (window ``frozen_time_s``) |
| ACCUMULATOR_OVERPRESSURE | pressure above ``overpressure_bar`` (``overpressure_debounce_s``) |
| PM_OVERSPEED | abs(P/M speed) above ``pm_overspeed_rpm`` (``pm_overspeed_debounce_s``) |

A steady cruise is no evidence of a frozen speed signal: a CAN wheel-speed signal quantised to
1/256 km/h is bit-identical for seconds at a steady 50 km/h, so the speed check needs a second
witness (the carrier) that the bus's speed changed while the signal did not.

The monitor *detects*: ``confirmed`` holds the bits whose condition has outlasted its debounce
this tick, ``pending`` those whose condition is present at all (debouncing, or a frozen channel
that has not moved since). What a confirmed fault does (limp home, healing, latching) is the
reaction policy's business (:mod:`controller.fault_policy`, docs/faults.md). The clutch and
engine-start faults are raised by the sequencer and the starter through that policy.

The monitor also hands the controller a *sanitised* frame: a NaN channel is replaced by its
last valid value (a safe default before the first one) and an out-of-range one is clamped to
its nominal range, so that no NaN ever reaches the control laws.
"""

from __future__ import annotations

from typing import Any, Final

from controller.compiled import CompiledCalibration
from controller.modes import Fault
from controller.signals import SensorFrame

# name, valid low, valid high (a little wider than nominal: signal noise band), nominal low,
# nominal high, default before the first valid sample.
VALID_RANGES: Final[tuple[tuple[str, float, float, float, float, float], ...]] = (
    ("accel_pedal", -0.02, 1.02, 0.0, 1.0, 0.0),
    ("brake_pedal", -0.02, 1.02, 0.0, 1.0, 0.0),
    ("vehicle_speed_mps", -0.5, 40.0, 0.0, 40.0, 0.0),
    ("engine_speed_radps", -20.0, 320.0, 0.0, 320.0, 0.0),
    ("pm_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),
    ("ring_speed_radps", -450.0, 450.0, -450.0, 450.0, 0.0),
    ("carrier_speed_radps", -50.0, 320.0, -50.0, 320.0, 0.0),
    ("accumulator_pressure_pa", -0.2e6, 45.0e6, 0.0, 45.0e6, 0.0),
    ("accumulator_gas_temperature_k", 200.0, 450.0, 200.0, 450.0, 300.0),
    ("c0_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
    ("c1_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
    ("c2_pressure_pa", -0.2e6, 3.0e6, 0.0, 3.0e6, 0.0),
)
FLOAT_FIELDS: Final = tuple(r[0] for r in VALID_RANGES)
_IDX_V: Final = FLOAT_FIELDS.index("vehicle_speed_mps")
_IDX_WE: Final = FLOAT_FIELDS.index("engine_speed_radps")
_IDX_P: Final = FLOAT_FIELDS.index("accumulator_pressure_pa")
_IDX_WPM: Final = FLOAT_FIELDS.index("pm_speed_radps")
_IDX_WC: Final = FLOAT_FIELDS.index("carrier_speed_radps")


# The nominal ranges of the float channels (VALID_RANGES' fourth and fifth columns).
_NOMINAL_LO: Final[tuple[float, ...]] = tuple(r[3] for r in VALID_RANGES)
_NOMINAL_HI: Final[tuple[float, ...]] = tuple(r[4] for r in VALID_RANGES)


def _all_nominal(values: list[float]) -> bool:
    """Every float channel within its nominal range (NaN is not): the test of the
    all-nominal fast path of FaultMonitor.step, every tick (compiled, a loop of comparisons of
    unboxed floats; the generated chain of comparisons it replaces ran interpreted)."""
    lo = _NOMINAL_LO
    hi = _NOMINAL_HI
    return all(lo[i] <= values[i] <= hi[i] for i in range(len(values)))


_MISSING: Final = Fault.SENSOR_MISSING
_OUT_OF_RANGE: Final = Fault.SENSOR_OUT_OF_RANGE
_IMPLAUSIBLE: Final = Fault.SENSOR_IMPLAUSIBLE
_OVERPRESSURE: Final = Fault.ACCUMULATOR_OVERPRESSURE
_OVERSPEED: Final = Fault.PM_OVERSPEED
_FROZEN_BIT: Final = int(Fault.SENSOR_FROZEN)


def _is_finite(x: float) -> bool:
    return x - x == 0.0  # False for NaN and +-inf, cheaper than math.isfinite on a hot path


class _FrozenWindow:
    """One channel's frozen-signal window: the value at its start, how many samples stayed
    within the tolerance of it, and the range a second witness moved over meanwhile."""

    __slots__ = ("held", "hi", "lo", "n", "start")

    def __init__(self) -> None:
        self.n = 0  # samples in the window (0: no window)
        self.start = 0.0  # the channel's value at the window's start
        self.lo = 0.0  # witness range over the window
        self.hi = 0.0
        self.held = False  # confirmed frozen, not yet seen to move again

    def sample(self, x: float, tol: float, witness: float) -> None:
        if self.n == 0 or abs(x - self.start) > tol:
            self.n = 1
            self.start = x
            self.lo = self.hi = witness
            self.held = False  # moved: alive again
            return
        self.n += 1
        if witness < self.lo:
            self.lo = witness
        elif witness > self.hi:
            self.hi = witness

    def stop(self, x: float | None, tol: float) -> None:
        """The check's precondition does not hold this tick: no window. A channel confirmed
        frozen stays held until its value departs from the frozen one."""
        self.n = 0
        if self.held and x is not None and abs(x - self.start) > tol:
            self.held = False


class FaultMonitor:
    """Debounced sensor and limit monitoring: which fault conditions are present (``pending``)
    and which have outlasted their debounce (``confirmed``), tick by tick."""

    __slots__ = (
        "_cal",
        "_count",
        "_frozen_p",
        "_frozen_v",
        "_last",
        "_last_gear",
        "_last_gear_window",
        "_prev",
        "confirmed",
        "pending",
        "substituted",
    )

    def __init__(self, cal: CompiledCalibration) -> None:
        self._cal = cal
        self.confirmed = 0
        self.pending = 0
        # channels missing or out of their valid range this tick (their value is unknown)
        self.substituted: tuple[int, ...] | list[int] = ()
        self._last = [r[5] for r in VALID_RANGES]
        self._prev: list[float | None] = [None] * len(VALID_RANGES)
        # consecutive-tick counters per fault class
        self._count = {f: 0 for f in Fault if f}
        self._frozen_v = _FrozenWindow()
        self._frozen_p = _FrozenWindow()
        self._last_gear = 0
        self._last_gear_window = 0

    def reset(self) -> None:
        self.__init__(self._cal)  # type: ignore[misc]

    def _debounce(self, fault: Fault, active: bool, ticks: int) -> None:
        if active:
            n = self._count[fault] + 1
            self._count[fault] = n
            self.pending |= int(fault)
            if n >= ticks:
                self.confirmed |= int(fault)
        elif self._count[fault]:
            self._count[fault] = 0

    def step(self, f: SensorFrame, prev_x_cmd: float) -> SensorFrame:
        """Check one raw frame, update debouncers, return a frame safe to compute with.

        ``prev_x_cmd`` is last tick's P/M displacement command (fraction, -1..1), the
        frozen-pressure check's evidence that the pressure must move. In order: sanitise the
        float channels and the gear, debounce missing and out-of-range, check rates, frozen
        signals and limits, remember this tick's trusted values.
        """
        c = self._cal
        self.pending = 0
        self.confirmed = 0
        values = [
            f.accel_pedal,
            f.brake_pedal,
            f.vehicle_speed_mps,
            f.engine_speed_radps,
            f.pm_speed_radps,
            f.ring_speed_radps,
            f.carrier_speed_radps,
            f.accumulator_pressure_pa,
            f.accumulator_gas_temperature_k,
            f.c0_pressure_pa,
            f.c1_pressure_pa,
            f.c2_pressure_pa,
        ]
        # channels off nominal this tick (clamped or substituted), and the subset missing or
        # outside their valid range (their value is unknown); lists only when there are any
        bad: tuple[int, ...] | list[int] = ()
        unknown: tuple[int, ...] | list[int] = ()
        if _all_nominal(values):
            # the usual tick: every channel nominal, nothing to substitute or clamp
            self._last[:] = values
            missing = out_of_range = changed = False
        else:
            bad, unknown, missing, out_of_range = self._sanitise_channels(values)
            changed = True  # something was off nominal, so something was clamped or replaced
        # read untyped: a replayed frame may carry any object here, and the compiled build
        # (controller._native) would refuse a non-int at ``f.gear`` before the check below
        gear: Any = getattr(f, "gear")  # noqa: B009
        if type(gear) is not int or not 0 <= gear <= c.n_gears:  # the usual tick skips this
            gear, gear_missing, gear_out_of_range, gear_changed = self._sanitise_gear(gear)
            missing = missing or gear_missing
            out_of_range = out_of_range or gear_out_of_range
            changed = changed or gear_changed
        self._last_gear = gear
        self.substituted = unknown
        count = self._count
        # A debouncer needs updating only while its condition holds or its counter runs.
        if missing or count[_MISSING]:
            self._debounce(_MISSING, missing, c.missing_ticks)
        if out_of_range or count[_OUT_OF_RANGE]:
            self._debounce(_OUT_OF_RANGE, out_of_range, c.range_ticks)
        implausible = self._rates_implausible(values, bad)
        if implausible or count[_IMPLAUSIBLE]:
            self._debounce(_IMPLAUSIBLE, implausible, c.implausible_ticks)
        self._check_frozen(f, values, bad, gear, prev_x_cmd)
        self._check_limits(values)
        if bad:
            nxt: list[float | None] = list(values)
            for i in bad:
                nxt[i] = None
            self._prev = nxt
        else:
            self._prev = values  # type: ignore[assignment]
        if not changed:
            return f
        return _sanitised_frame(f, values, gear)

    def _sanitise_channels(self, values: list[float]) -> tuple[list[int], list[int], bool, bool]:
        """The channel-by-channel path, for a tick with some channel off its nominal range.

        Replaces in ``values`` a missing channel (NaN, inf, not a number) by its last valid
        value and clamps an off-nominal one to its nominal range (units as in VALID_RANGES).
        Returns (off-nominal channel indices, the subset whose value is unknown: missing or
        outside the valid range, any missing, any out of valid range).
        """
        last = self._last
        bad: list[int] = []
        unknown: list[int] = []
        missing = False
        out_of_range = False
        for i, (_, lo, hi, nlo, nhi, _d) in enumerate(VALID_RANGES):
            x = values[i]
            if nlo <= x <= nhi:
                last[i] = x
                continue
            bad.append(i)
            if not isinstance(x, (int, float)) or not _is_finite(x):
                missing = True
                values[i] = last[i]
                unknown.append(i)
                continue
            if not lo <= x <= hi:
                out_of_range = True
                unknown.append(i)
            values[i] = nlo if x < nlo else nhi
            last[i] = values[i]
        return bad, unknown, missing, out_of_range

    def _sanitise_gear(self, gear: Any) -> tuple[int, bool, bool, bool]:
        """The gear check, for a gear that is not a plain ``int`` in 0..n_gears.

        A whole float is taken as that gear; anything else not an integer is missing, a gear
        outside 0..n_gears out of range, and both are replaced by the last good gear. Returns
        (gear, missing, out of range, replaced).
        """
        missing = out_of_range = changed = False
        if not isinstance(gear, int) or isinstance(gear, bool):
            # The frame passed on must carry the int: the laws index ratio tables by it.
            changed = True
            if isinstance(gear, float) and _is_finite(gear) and gear == int(gear):
                gear = int(gear)
            else:
                missing = True
                gear = self._last_gear
        if not 0 <= gear <= self._cal.n_gears:
            out_of_range = True
            gear = self._last_gear
            changed = True
        return gear, missing, out_of_range, changed

    def _rates_implausible(self, values: list[float], bad: tuple[int, ...] | list[int]) -> bool:
        """Whether vehicle speed (m/s), engine speed (rad/s) or accumulator pressure (Pa)
        changed since last tick by more than physics allows in one tick. A substituted or
        clamped value (this tick or last) is no evidence of a rate: those channels are
        skipped."""
        c = self._cal
        prev = self._prev
        pv = prev[_IDX_V]
        pwe = prev[_IDX_WE]
        pp = prev[_IDX_P]
        return (
            (pv is not None and _IDX_V not in bad and abs(values[_IDX_V] - pv) > c.max_dv_mps)
            or (
                pwe is not None
                and _IDX_WE not in bad
                and abs(values[_IDX_WE] - pwe) > c.max_dw_engine_radps
            )
            or (pp is not None and _IDX_P not in bad and abs(values[_IDX_P] - pp) > c.max_dp_pa)
        )

    def _check_frozen(
        self,
        f: SensorFrame,
        values: list[float],
        bad: tuple[int, ...] | list[int],
        gear: int,
        prev_x_cmd: float,
    ) -> None:
        """Frozen signals: a channel that stays within its tolerance for ``frozen_ticks``
        samples although the physics says it must move (docs/faults.md states the quantisation
        assumed). The vehicle speed (m/s) needs the carrier as witness that the bus's speed
        moved (C0 locked, same gear); the accumulator pressure (Pa) must move while the P/M
        displaces (``prev_x_cmd``, fraction) with C2 locked and its shaft turning (> 10 rad/s).
        Sets SENSOR_FROZEN in ``pending`` and ``confirmed`` while either is held frozen."""
        c = self._cal
        prev = self._prev
        v = values[_IDX_V]
        fv = self._frozen_v
        ratio = c.overall_ratio(gear)
        if (
            prev[_IDX_V] is not None
            and _IDX_V not in bad
            and _IDX_WC not in bad
            and v > c.frozen_min_mps
            and f.c0_locked
            and ratio > 0.0
            and gear == self._last_gear_window
        ):
            # the carrier's witness: the vehicle speed it implies with C0 locked in this gear
            fv.sample(v, c.frozen_tol_mps, values[_IDX_WC] * c.wheel_radius_m / ratio)
            if fv.n >= c.frozen_ticks and fv.hi - fv.lo > c.frozen_evidence_mps:
                fv.held = True
        else:
            fv.stop(None if _IDX_V in bad else v, c.frozen_tol_mps)
        self._last_gear_window = gear
        pa = values[_IDX_P]
        fp = self._frozen_p
        if (
            prev[_IDX_P] is not None
            and _IDX_P not in bad
            and f.c2_locked
            and abs(prev_x_cmd) >= c.frozen_min_x
            and abs(values[_IDX_WPM]) > 10.0
        ):
            fp.sample(pa, c.frozen_tol_pa, 0.0)
            if fp.n >= c.frozen_ticks:
                fp.held = True
        else:
            fp.stop(None if _IDX_P in bad else pa, c.frozen_tol_pa)
        if fv.held or fp.held:
            self.pending |= _FROZEN_BIT
            self.confirmed |= _FROZEN_BIT

    def _check_limits(self, values: list[float]) -> None:
        """Debounce the limits: accumulator pressure above ``overpressure_pa`` (Pa) and
        abs(P/M speed) above ``pm_overspeed_radps`` (rad/s)."""
        c = self._cal
        count = self._count
        over = values[_IDX_P] > c.overpressure_pa
        if over or count[_OVERPRESSURE]:
            self._debounce(_OVERPRESSURE, over, c.overpressure_ticks)
        wpm = values[_IDX_WPM]
        overspeed = (wpm if wpm >= 0.0 else -wpm) > c.pm_overspeed_radps
        if overspeed or count[_OVERSPEED]:
            self._debounce(_OVERSPEED, overspeed, c.pm_overspeed_ticks)


def _sanitised_frame(f: SensorFrame, values: list[float], gear: int) -> SensorFrame:
    """``f`` with its float channels replaced by ``values`` (VALID_RANGES order, SI units) and
    its gear by ``gear``; flags as given."""
    return SensorFrame(
        values[0],
        values[1],
        values[2],
        values[3],
        values[4],
        values[5],
        values[6],
        values[7],
        values[8],
        values[9],
        values[10],
        values[11],
        bool(f.c0_locked),
        bool(f.c1_locked),
        bool(f.c2_locked),
        bool(f.engine_running),
        gear,
        bool(f.key_on),
    )
