"""Overrun fuel hold: a brake tap does not stop a running engine.

The regeneration tiers run the engine unfuelled (its drag is part of the braking). Cutting the
fuel at the first tick of braking stopped the engine on every brake tap, and the accelerator
after the tap restarted it: a driver holding a steady speed downhill, or a creeping bus, alternates
brake and accelerator every second or so, and each pair cost an engine stop and a restart
(campaign trip-12-0058, CBD window on -5.4 %: 18 starts in 0.95 km at a steady 35 km/h).

So an engine that runs when braking begins keeps its fuel enabled at zero throttle for
``overrun_fuel_hold_s`` of braking. Above idle that is overrun: the engine's idle governor
injects nothing and it drags as if unfuelled (PHYSICS.md: fuel is cut at or below the drag
curve), so the braking and the regeneration are unchanged; only a release within the hold finds
the engine still running, and engine drive takes over without a restart. The hold ends, and the
fuel is cut as before, once braking has lasted the hold time, as soon as the engine turns slower
than ``overrun_fuel_min_speed_rpm`` (near idle its governor would inject fuel and push against
the braking), and for good once the engine has stopped. It counts ticks of continuous braking
(any braking mode, tier changes included); leaving braking starts it afresh.

| state | unit | meaning |
|---|---|---|
| braking_ticks | tick | ticks since braking began (0 on its first tick and while not braking) |
"""

from __future__ import annotations

from controller.compiled import CompiledCalibration
from controller.signals import SensorFrame


class OverrunHold:
    """Whether a regeneration tier keeps the running engine fuelled this tick (see module)."""

    __slots__ = ("braking_ticks",)

    def __init__(self) -> None:
        self.braking_ticks = 0

    def reset(self) -> None:
        """Not braking."""
        self.braking_ticks = 0

    def step(self, braking: bool, regen: bool, f: SensorFrame, c: CompiledCalibration) -> bool:
        """One tick: ``braking`` (any braking mode), ``regen`` (a regeneration tier, whose law
        cuts the fuel); True while the engine is to stay fuelled in overrun."""
        if not braking:
            self.braking_ticks = 0
            return False
        ticks = self.braking_ticks
        if ticks < c.overrun_hold_ticks:
            self.braking_ticks = ticks + 1
        return (
            regen
            and ticks < c.overrun_hold_ticks
            and f.engine_running
            and f.engine_speed_radps >= c.overrun_min_radps
        )
