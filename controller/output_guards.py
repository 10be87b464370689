"""The output guards: arbitration between the parts, then limits on every command.

:func:`guard_outputs` makes the tick's command, last of the parts. It arbitrates first: a
synchroniser's command overrides the control law's use of the same actuator; the brake pedal
overrides propulsion until a braking mode takes over; no P/M torque in neutral; the sequencing
phase is the sub-state while it is not ACTIVE; the clutch interlock holds back engagements in a
tick that releases a clutch. Then it limits: the P/M is kept still while C2 is open and not
synchronising, and at zero in limp home, at key-off and with the hydraulics disabled; no P/M
motoring at or below p_min, no pumping at or above p_max, no motoring above its maximum speed;
no throttle without fuel or above the engine's maximum speed; no starter above its cut-out
speed; friction brake torque within [0, brake_max]; every command clamped finite into its range
(NaN becomes the lower bound).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import TYPE_CHECKING, Any, Final

from controller.compiled import CompiledCalibration
from controller.derived import Derived
from controller.modes import Mode, SubState
from controller.signals import CommandFrame, SensorFrame

if TYPE_CHECKING:
    from controller.control_laws import Outputs
    from controller.sequencer import ClutchSequencer

_M_OFF: Final = Mode.OFF
_M_STANDSTILL: Final = Mode.STANDSTILL
_M_LIMP_HOME: Final = Mode.LIMP_HOME
_S_ACTIVE: Final = SubState.ACTIVE
_S_NONE: Final = SubState.NONE
_S_SHIFTING: Final = SubState.SHIFTING
# propulsion modes: a pressed brake pedal cancels P/M motoring until a braking mode takes over
_PROPULSION: Final = frozenset(
    {
        Mode.HYDRAULIC_DRIVE,
        Mode.DYNAMIC_HYDRAULIC_START,
        Mode.ENGINE_DRIVE,
        Mode.HYBRID_DRIVE,
        Mode.LIMP_HOME,
    }
)


def clamp(x: float, lo: float, hi: float) -> float:
    """Clamp into [lo, hi]; NaN becomes lo (so that no NaN ever leaves the controller)."""
    if x >= lo:
        return x if x <= hi else hi
    return lo


def _positional_constructor(cls: type) -> Callable[..., Any]:
    """A positional constructor for a frozen, slotted dataclass that skips its ``__init__``.

    A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` by name;
    this fills an instance of a plain twin class with the same slots by ordinary attribute
    stores and then gives it ``cls`` as its class (same slots, same base: Python allows the
    assignment), about a third of the time of calling each slot descriptor's ``__set__``. The
    result is an ordinary, equally frozen instance equal to ``cls(*args)``. Only for classes
    without ``__post_init__`` (nothing to validate is skipped) whose only base is ``object``.
    """
    slots = getattr(cls, "__slots__", None)
    assert not hasattr(cls, "__post_init__") and slots and cls.__bases__ == (object,)
    names = [f.name for f in fields(cls)]
    twin = type(f"_{cls.__name__}Filling", (), {"__slots__": tuple(slots)})
    ns: dict[str, Any] = {"_new": object.__new__, "_twin": twin, "_cls": cls}
    args = ", ".join(f"a{i}" for i in range(len(names)))
    lines = [f"def make({args}):", "    o = _new(_twin)"]
    lines += [f"    o.{name} = a{i}" for i, name in enumerate(names)]
    lines += ["    o.__class__ = _cls", "    return o"]
    exec("\n".join(lines), ns)  # generated code: one slot store per field, nothing else
    make: Callable[..., Any] = ns["make"]
    return make


# CommandFrame(*args) for the per-tick command (same fields, same order).
make_command: Callable[..., CommandFrame] = _positional_constructor(CommandFrame)


def guard_outputs(
    f: SensorFrame,
    c: CompiledCalibration,
    d: Derived,
    o: Outputs,
    seq: ClutchSequencer,
    mode: Mode,
    gear: int,
    hydraulics_inhibited: bool = False,
) -> CommandFrame:
    """The command of this tick: the parts arbitrated, every output limited.

    Sets ``o.sub`` to its final value, clamps the sequencer's clutch commands ``seq.cmd`` in
    place and keeps them as its ``prev``; ``gear`` is the gear to request;
    ``hydraulics_inhibited``: degraded to engine only (the fault policy), the P/M kept at zero.
    """
    # arbitration: synchronisers over the control law, brake over propulsion, neutral
    x = o.x
    x_sync = o.x_sync
    if x_sync is not None:
        x = x_sync
    throttle = o.throttle
    fuel = o.fuel
    if o.throttle_sync is not None:
        throttle = o.throttle_sync
        fuel = True
    if d.brake_on and x > 0.0 and x_sync is None and mode in _PROPULSION:
        x = 0.0  # brake overrides propulsion until the braking mode takes over
    sub = o.sub
    if f.gear == 0 and mode is not _M_OFF and mode is not _M_STANDSTILL:
        if sub is _S_ACTIVE:
            sub = _S_SHIFTING
        if x_sync is None:
            x = 0.0  # no P/M torque on the free coupler while the gearbox is in neutral
    if seq.phase is not _S_ACTIVE:
        sub = seq.phase
    if mode is _M_OFF:
        sub = _S_NONE
    o.sub = sub
    seq.interlock()
    cmd = seq.cmd
    # limits
    if cmd[2] == 0.0 and not seq.syncing[2]:
        x = 0.0  # P/M unloaded and not synchronising: keep it still
    if mode is _M_LIMP_HOME or mode is _M_OFF or not c.hydraulics or hydraulics_inhibited:
        x = 0.0
    # clamp inlined on the per-tick outputs (the same expressions: NaN becomes lo)
    x = (x if x <= 1.0 else 1.0) if x >= -1.0 else -1.0
    p = f.accumulator_pressure_pa
    wpm = f.pm_speed_radps
    if p <= c.p_min_pa and (x * wpm > 0.0 or (x != 0.0 and abs(wpm) < 1.0)):
        x = 0.0  # no motoring at or below p_min
    elif p >= c.p_max_pa and x * wpm < 0.0:
        x = 0.0  # no pumping at or above p_max
    if abs(wpm) > c.pm_max_speed_radps and x * wpm > 0.0:
        x = 0.0
    throttle = (throttle if throttle <= 1.0 else 1.0) if throttle >= 0.0 else 0.0
    we = f.engine_speed_radps
    if not fuel or we > c.engine_max_radps:
        throttle = 0.0
    fmax = c.brake_max_nm
    friction = o.friction
    friction = (friction if friction <= fmax else fmax) if friction >= 0.0 else 0.0
    c0, c1, c2 = cmd
    c0 = cmd[0] = (c0 if c0 <= 1.0 else 1.0) if c0 >= 0.0 else 0.0
    c1 = cmd[1] = (c1 if c1 <= 1.0 else 1.0) if c1 >= 0.0 else 0.0
    c2 = cmd[2] = (c2 if c2 <= 1.0 else 1.0) if c2 >= 0.0 else 0.0
    seq.prev = cmd
    return make_command(
        o.start and not (we >= c.starter_limit_radps),
        fuel,
        throttle,
        c0,
        c1,
        c2,
        x,
        friction,
        gear,
    )
