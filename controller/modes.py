"""Operating modes, sub-states, fault codes and the mode -> clutch table.

The integer values are stable: they are logged as integer channels (with these names as value
names) and replayed, so never renumber; append new members at the end.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class Mode(IntEnum):
    """Supervisory operating mode (the state of the mode machine)."""

    OFF = 0
    STANDSTILL = 1
    STANDSTILL_HYDRAULIC_START = 2
    HYDRAULIC_DRIVE = 3
    DYNAMIC_HYDRAULIC_START = 4
    ENGINE_DRIVE = 5
    HYBRID_DRIVE = 6
    BRAKING_LOW = 7
    BRAKING_MIDDLE = 8
    BRAKING_HIGH = 9
    FRICTION_BRAKING = 10
    LIMP_HOME = 11


class SubState(IntEnum):
    """What the current mode is doing: a clutch-sequence phase or a mode-specific activity."""

    NONE = 0
    RELEASING = 1  # clutches the mode wants open are being released (before any engage)
    SYNCHRONISING = 2  # bringing slip within tolerance (P/M governs ring, engine governs sun)
    ENGAGING = 3  # clutch applied within tolerance, waiting for lock-up
    ACTIVE = 4  # clutches as the mode table says; the mode's function runs
    ENGINE_OFF = 5  # standstill, engine stopped (start-stop), drivetrain held ready
    ENGINE_STOPPING = 6  # fuel cut, waiting for the engine to stop
    CRANKING = 7  # engine being cranked (electric starter or P/M)
    IDLING = 8  # standstill, engine idling, launch clutch open
    FIRING = 9  # engine turning above firing speed, fuelled, waiting for it to run
    RETRY_PAUSE = 10  # a start attempt failed; pause before the next one
    LAUNCH = 11  # launch clutch C0 slipping under control
    SHIFTING = 12  # gear change in progress (torque interrupted)
    STOP_TO_RESTART = 13  # engine off and decoupled below idle speed: braking to restart
    CLUTCH_RETRY = 14  # a clutch did not lock in time: held released, retried after a back-off


class Fault(IntFlag):
    """Fault codes; ``Diagnostics.fault_codes`` is the bitmask of latched faults."""

    NONE = 0
    SENSOR_OUT_OF_RANGE = 1 << 0
    SENSOR_MISSING = 1 << 1  # NaN or infinite value
    SENSOR_FROZEN = 1 << 2
    SENSOR_IMPLAUSIBLE = 1 << 3  # rate of change beyond what is physically possible
    CLUTCH_C0_NO_LOCK = 1 << 4
    CLUTCH_C1_NO_LOCK = 1 << 5
    CLUTCH_C2_NO_LOCK = 1 << 6
    ACCUMULATOR_OVERPRESSURE = 1 << 7
    PM_OVERSPEED = 1 << 8
    ENGINE_NO_FIRE = 1 << 9  # no firing after the calibrated number of attempts


class BrakingTier(IntEnum):
    NONE = 0
    LOW = 1
    MIDDLE = 2
    HIGH = 3
    FRICTION_ONLY = 4


class Clutch(IntEnum):
    """What a mode wants of a clutch."""

    OFF = 0  # released (capacity 0)
    ON = 1  # locked (full capacity once slip is within tolerance)
    HOLD = 2  # keep it locked if it is, never newly engage
    LAUNCH = 3  # launch clutch C0 under driveline control (slip control / open / locked)


ON, OFF, HOLD, LAUNCH = Clutch.ON, Clutch.OFF, Clutch.HOLD, Clutch.LAUNCH

# (C0, C1, C2) per mode. STANDSTILL has two configurations chosen by the engine state.
MODE_CLUTCHES: dict[Mode, tuple[Clutch, Clutch, Clutch]] = {
    Mode.OFF: (OFF, OFF, OFF),
    Mode.STANDSTILL: (OFF, ON, OFF),  # idling; see STANDSTILL_ENGINE_OFF
    Mode.STANDSTILL_HYDRAULIC_START: (OFF, ON, ON),
    Mode.HYDRAULIC_DRIVE: (ON, ON, ON),
    Mode.DYNAMIC_HYDRAULIC_START: (ON, ON, ON),
    Mode.ENGINE_DRIVE: (LAUNCH, ON, OFF),
    Mode.HYBRID_DRIVE: (ON, OFF, ON),
    Mode.BRAKING_LOW: (ON, OFF, ON),
    Mode.BRAKING_MIDDLE: (ON, OFF, ON),
    Mode.BRAKING_HIGH: (ON, ON, ON),
    Mode.FRICTION_BRAKING: (LAUNCH, HOLD, HOLD),
    Mode.LIMP_HOME: (LAUNCH, ON, OFF),
}
# Standstill with the engine stopped: everything locked and at rest, ready for a hydraulic
# launch (the P/M turns the whole coupler, C0 and the gear connect it to the wheels).
STANDSTILL_ENGINE_OFF: tuple[Clutch, Clutch, Clutch] = (ON, ON, ON)
# Engine drive while the engine does not yet drive coupled at a crawl handover: C2 held (kept
# if locked, never newly engaged) so that the P/M keeps driving (controller.control_laws).
ENGINE_DRIVE_BRIDGED: tuple[Clutch, Clutch, Clutch] = (LAUNCH, ON, HOLD)
# Hybrid drive while C1 is locked: entering, C2 is engaged before C1 is released (the P/M
# takes its beta / (1 + beta) share while both are locked, so C1 lets go unloaded); leaving,
# C1 locks again once the P/M has governed the engine to the carrier speed
# (controller.control_laws).
HYBRID_DRIVE_COUPLED: tuple[Clutch, Clutch, Clutch] = (ON, ON, ON)
# Engine drive at full load with the engine running coupled (C0 and C1 locked): C2 synchronised
# and locked so that the P/M adds the torque the engine lacks (controller.assist).
ENGINE_DRIVE_ASSISTED: tuple[Clutch, Clutch, Clutch] = (LAUNCH, ON, ON)
# Standstill with the engine stopped where the P/M cannot launch the bus (below the pressure of
# hydraulic_launch_holds_grade): C0 open, as the P/M crank from rest wants it, so that the
# restart the next launch needs does not first wait for C0 to release. Held locked, the crank
# waited 0.45 s for C0 to let go, of the 1.1 s from the accelerator to the first wheel torque,
# while the conventional bus, idling, launched at once (campaign trips 0093, 0181, 0413:
# 165-177 bar on +5 to +7.5 %).
STANDSTILL_CRANK_READY: tuple[Clutch, Clutch, Clutch] = (OFF, ON, ON)  # as the P/M crank's

# Modes in which the engine is meant to fire (fuel enabled once it turns fast enough).
ENGINE_FUELLED_MODES = frozenset(
    {Mode.ENGINE_DRIVE, Mode.HYBRID_DRIVE, Mode.LIMP_HOME, Mode.DYNAMIC_HYDRAULIC_START}
)

MODE_DESCRIPTIONS: dict[Mode, str] = {
    Mode.OFF: "key off: actuators released, parking hold",
    Mode.STANDSTILL: "engine off (start-stop) or idling with C0 open",
    Mode.STANDSTILL_HYDRAULIC_START: "C0 open, C1+C2 on: the P/M cranks the engine",
    Mode.HYDRAULIC_DRIVE: "C1+C2 on: accumulator drives, engine turned unfuelled",
    Mode.DYNAMIC_HYDRAULIC_START: "C1+C2 on: engine fuelled and fires while turning",
    Mode.ENGINE_DRIVE: "C1 on, C2 off: engine drives, C0 slips on launch",
    Mode.HYBRID_DRIVE: "C1 off, C2 on: engine on its operating line, P/M governs its speed",
    Mode.BRAKING_LOW: "C1 off, C2 on: P/M pumps alone",
    Mode.BRAKING_MIDDLE: "C1 off, C2 on: P/M pumps, friction for the rest",
    Mode.BRAKING_HIGH: "C1+C2 on: P/M, engine drag and friction",
    Mode.FRICTION_BRAKING: "friction brakes only (accumulator full, too slow, no reaction)",
    Mode.LIMP_HOME: "fault reaction: C2 off, P/M at zero, engine drive only (any speed)",
}
