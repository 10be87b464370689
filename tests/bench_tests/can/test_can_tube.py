"""bench.can.tube: the tolerance tube the DBC's quantisation gives around the controller's
commands (the rig test's comparison), on a short trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from can_helpers import TRIP, native_and_on_bus

from bench import cycles as cyc
from bench import simulate as sim
from bench.can.codec import BusCodec
from bench.can.tube import command_tube


@pytest.fixture(scope="module")
def trip(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The launch and cruise of the micro-trip (16 s), natively and on the bus."""
    path: Path = tmp_path_factory.mktemp("tube") / "trip.csv"
    path.write_text(TRIP)
    setup = sim.prepare(
        cyc.cycle_head(cyc.resolve_cycle(str(path), warn=False), 16.0), baseline=False
    )
    native, on_bus = native_and_on_bus(setup)
    codec = BusCodec()
    sensor = {
        c.field: native.channels[c.qname].values
        for c in codec.codings.values()
        if c.section == "sensor"
    }
    return {"setup": setup, "native": native, "on_bus": on_bus, "sensor": sensor, "codec": codec}


@pytest.mark.slow
def test_with_exact_sensors_the_tube_is_half_a_command_step(trip: dict) -> None:
    codec = trip["codec"]
    tube = command_tube(trip["setup"].calibration, trip["sensor"], codec, sensor_steps=0.0)
    floats = [c for c in codec.codings.values() if c.section == "command" and c.kind == "float"]
    assert sorted(tube.reference) == sorted(c.field for c in floats)
    for c in floats:
        # the reference is the native loop's controller, replayed from its frames
        np.testing.assert_array_equal(
            tube.reference[c.field], trip["native"].channels[c.qname].values
        )
        np.testing.assert_array_equal(tube.tolerance[c.field], 0.5 * c.lsb_si() * (1 + 1e-9))
    assert set(tube.mode_ticks_moved.values()) == {0}
    # one twin per continuous sensor, direction and pattern
    n_sensors = sum(
        1 for c in codec.codings.values() if c.section == "sensor" and c.kind == "float"
    )
    assert len(tube.mode_ticks_moved) == 4 * n_sensors


@pytest.mark.slow
def test_the_tube_holds_the_bus_loop_and_catches_a_command_one_step_off(trip: dict) -> None:
    codec, on_bus = trip["codec"], trip["on_bus"]
    own = {
        c.field: on_bus.channels[c.qname].values
        for c in codec.codings.values()
        if c.section == "sensor"
    }
    tube = command_tube(trip["setup"].calibration, own, codec)
    commands = {f: on_bus.channels[f"command.{f}"].values for f in tube.reference}
    assert not any(len(v) for v in tube.outside(commands).values())
    # the sensors widen the tube only where the controller uses them: the throttle while the
    # engine drives, by at least a hundredth of a step somewhere
    lsb = codec.codings["command.throttle"].lsb_si()
    assert tube.tolerance["throttle"].max() > 0.51 * lsb
    # a command one step off, where the tube is narrower than a step, is caught there
    for name, ref in tube.reference.items():
        step = codec.codings[f"command.{name}"].lsb_si()
        narrow = tube.tolerance[name] < step
        off = dict(commands, **{name: ref + step})
        np.testing.assert_array_equal(tube.outside(off)[name], np.flatnonzero(narrow))
        assert narrow.any()
