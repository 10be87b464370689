"""Supervisory controller of the hydraulic hybrid bus.

It stands alone: it imports neither ``plant`` nor ``bench`` and sees only sensor frames and
its calibration, so that the same code runs in the closed-loop bench and in HIL-style replay.

    from controller import SupervisoryController, load_calibration
    ctl = SupervisoryController(load_calibration("baseline"))
    command, diag = ctl.step(frame)

The per-tick modules load compiled (mypyc) when a build of exactly these sources exists
(:mod:`controller._native`; ``./run`` builds it), else as the pure Python they are.
"""

from controller import _native

_native.activate("controller", __path__)  # before any per-tick module is imported

from controller.calibration import Calibration, CalibrationError, load_calibration  # noqa: E402
from controller.modes import BrakingTier, Fault, Mode, SubState  # noqa: E402
from controller.signals import CommandFrame, Diagnostics, SensorFrame  # noqa: E402
from controller.supervisor import SupervisoryController  # noqa: E402

__all__ = [
    "BrakingTier",
    "Calibration",
    "CalibrationError",
    "CommandFrame",
    "Diagnostics",
    "Fault",
    "Mode",
    "SensorFrame",
    "SubState",
    "SupervisoryController",
    "load_calibration",
]
