"""Helpers of the CAN tests (a name no other test folder uses: helpers are imported bare)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[3]
SHARED = REPO.parent / "shared"
MANHATTAN = SHARED / "cycles" / "manhattan.csv"

# A city micro-trip: launch, cruise, brake, stop (km/h).
TRIP = "time_s,speed_kmh\n0,0\n4,0\n14,28\n22,30\n30,0\n36,0\n"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def native_and_on_bus(setup: Any) -> tuple[Any, Any]:
    """The hybrid run's log of ``setup`` natively and with the controller behind the bus codec
    (sensor frames and commands through the DBC), in that order."""
    from bench import simulate as sim
    from bench.can.codec import BusCodec, BusController

    codec = BusCodec()
    native = sim.run_one(setup, setup.calibration, "hybrid", "baseline").loop.log
    on_bus = sim.run_one(
        setup,
        setup.calibration,
        "hybrid",
        "baseline",
        wrap_controller=lambda c: BusController(c, codec),
    ).loop.log
    return native, on_bus
