"""The rig: plant on one side of a python-can virtual bus, the ECU on the other, one process,
over the first 60 s of Manhattan (the built-in CBD when ../shared is absent)."""

from __future__ import annotations

import numpy as np
import pytest
from can_helpers import MANHATTAN, native_and_on_bus

from bench import cycles as cyc
from bench import simulate as sim
from bench.can.codec import BusCodec
from bench.can.rig import run_rig
from bench.can.tube import Tube, command_tube

DURATION_S = 60.0


@pytest.fixture(scope="module")
def runs() -> dict:
    cycle = (
        cyc.resolve_cycle(str(MANHATTAN), warn=False) if MANHATTAN.is_file() else cyc.cbd_cycle()
    )
    setup = sim.prepare(cyc.cycle_head(cycle, DURATION_S), baseline=False)
    native, on_bus = native_and_on_bus(setup)
    return {
        "rig": run_rig(setup, channel="rig-test"),
        "native": native,
        "on_bus": on_bus,
        "calibration": setup.calibration,
    }


@pytest.mark.slow
def test_the_rig_is_the_closed_loop_on_the_bus_bit_for_bit(runs: dict) -> None:
    rig, ref = runs["rig"], runs["on_bus"]
    assert rig.n == DURATION_S / 0.01 + 1 and rig.missing_periods == 0
    for name, values in rig.commands.items():
        np.testing.assert_array_equal(values, ref.channels[f"command.{name}"].values, name)
    for name, values in rig.diag.items():
        np.testing.assert_array_equal(values, ref.channels[f"diag.{name}"].values, name)


@pytest.mark.slow
def test_the_rig_reproduces_the_native_modes_and_discrete_commands_tick_for_tick(
    runs: dict,
) -> None:
    rig, nat = runs["rig"], runs["native"]
    modes = nat.channels["diag.mode"].values
    assert len(np.flatnonzero(np.diff(modes))) >= 5  # the trip has mode changes to reproduce
    np.testing.assert_array_equal(rig.diag["mode"], modes)
    np.testing.assert_array_equal(rig.diag["sub_state"], nat.channels["diag.sub_state"].values)
    for name, values in rig.commands.items():
        if BusCodec().codings[f"command.{name}"].kind != "float":
            np.testing.assert_array_equal(values, nat.channels[f"command.{name}"].values, name)


def _outside(tube: Tube, commands: dict, mask: np.ndarray | None = None) -> dict[str, list[str]]:
    """Per command leaving the tube (on the ticks of ``mask``): its first five ticks."""
    out = {}
    for name, idx in tube.outside(commands).items():
        ticks = [int(k) for k in idx if mask is None or mask[k]]
        ref, tol, got = tube.reference[name], tube.tolerance[name], commands[name]
        if ticks:
            out[name] = [
                f"{k * 0.01:.2f} s: |rig - ref| {abs(got[k] - ref[k]):.3g} > {tol[k]:.3g}"
                for k in ticks[:5]
            ] + [f"{len(ticks)} ticks"]
    return out


@pytest.mark.slow
def test_the_rig_commands_are_the_controllers_within_the_dbc_quantisation(runs: dict) -> None:
    """On the rig's own plant trajectory: every continuous command, every tick, within the tube
    the DBC gives (bench.can.tube: half the command's step plus each sensor's half step carried
    through the controller) around what the unquantised controller answers to the same frames.
    Measured on Manhattan: 100 % of the ticks; the tube is half a step on half the ticks and 57.6
    displacement steps at its widest (the C1 synchroniser's gain on the 0.25 rpm speeds)."""
    rig = runs["rig"]
    tube = command_tube(runs["calibration"], rig.sensor, sensor_steps=0.5)
    assert all(n == 0 for n in tube.mode_ticks_moved.values()), tube.mode_ticks_moved
    outside = _outside(tube, rig.commands)
    assert not outside, outside


@pytest.mark.slow
def test_the_rig_reproduces_the_native_commands_where_the_trajectories_agree(runs: dict) -> None:
    """Against the unquantised native closed loop: where the rig's plant sends frames within
    half a DBC step of the native plant's (every continuous sensor), its commands are within
    the tube around the native commands for sensors one step off (half a step of quantisation,
    half of trajectory). The closed loop does not drift: the plants end the trip within half a
    step. Measured on Manhattan: 5942 of 6001 ticks agree; the 59 that do not (27.44-28.06 s)
    follow the one tick (27.43 s) where the accelerator, 0.999859 %, read 1.000 % on the bus, at
    the threshold below which the driver's demand is zero (pedals.accel_off, 1 %): the throttle
    dropped out a tick later than natively and the driver model answered the difference."""
    rig, nat = runs["rig"], runs["native"]
    codec = BusCodec()
    native_sensor = {
        c.field: nat.channels[c.qname].values
        for c in codec.codings.values()
        if c.section == "sensor"
    }
    agree = np.ones(rig.n, dtype=bool)
    for c in codec.codings.values():
        if c.section == "sensor" and c.kind == "float":
            agree &= np.abs(rig.sensor[c.field] - native_sensor[c.field]) <= 0.5 * c.lsb_si()
    assert agree[-1], "the rig's plant ends the trip more than half a DBC step from the native's"
    # not a tolerance: a guard that the comparison below covers nearly the whole trip (a
    # trajectory that drifted away would otherwise pass it on a few ticks)
    assert agree.mean() >= 0.95, f"only {agree.sum()} of {rig.n} ticks agree"
    tube = command_tube(runs["calibration"], native_sensor, codec, sensor_steps=1.0)
    for name, ref in tube.reference.items():  # the reference is the native loop's controller
        np.testing.assert_array_equal(ref, nat.channels[f"command.{name}"].values, name)
    outside = _outside(tube, rig.commands, agree)
    assert not outside, (outside, f"{agree.sum()} of {rig.n} ticks agree")
