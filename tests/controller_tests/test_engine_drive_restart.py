"""Engine drive with the engine stopped (controller/control_laws.py, engine_drive): which
restart it takes, at each edge.

Turned by the vehicle through a locked C1 at firing speed or above, at a gearbox speed the
engine may run coupled at, it is fuelled and fires without the starter (FIRING); below firing
speed, with C1 open, or too slow to run coupled, the electric start cranks it instead, once C0
has let go.
"""

from __future__ import annotations

import math
from dataclasses import replace

from test_output_guards import FRAME

from controller import SubState, load_calibration
from controller.compiled import CompiledCalibration
from controller.control_laws import Outputs, engine_drive
from controller.derived import Derived
from controller.fault_policy import FaultPolicy
from controller.sequencer import ClutchSequencer
from controller.starter import Starter

C = CompiledCalibration.from_calibration(load_calibration("baseline"))
# a gearbox input speed well above idle: the engine may run coupled
V_FAST = 2.0 * C.idle_radps * C.wheel_radius_m / C.overall_ratio(FRAME.gear)
STOPPED = replace(FRAME, engine_running=False, c1_locked=True, vehicle_speed_mps=V_FAST)


def _engine_drive(**frame: object) -> Outputs:
    f = replace(STOPPED, **frame)  # type: ignore[arg-type]
    d = Derived()
    d.update(f, C)
    o = Outputs()
    o.begin(d.brake_nm)
    engine_drive(f, C, d, o, ClutchSequencer(), Starter(FaultPolicy(C)))
    return o


def test_fires_when_turned_at_firing_speed_through_c1() -> None:
    o = _engine_drive(engine_speed_radps=C.firing_radps)
    assert o.fuel and o.sub is SubState.FIRING and not o.start
    # below firing speed: the electric start cranks it, unfuelled
    o = _engine_drive(engine_speed_radps=math.nextafter(C.firing_radps, 0.0))
    assert o.start and not o.fuel and o.sub is SubState.CRANKING


def test_not_fired_that_way_with_c1_open() -> None:
    o = _engine_drive(engine_speed_radps=C.firing_radps, c1_locked=False)
    assert o.start  # the electric start, not the vehicle


def test_not_fired_that_way_too_slow_to_run_coupled() -> None:
    d = Derived()
    slow = replace(STOPPED, vehicle_speed_mps=0.2 * V_FAST, engine_speed_radps=C.firing_radps)
    d.update(slow, C)
    assert not C.engine_runs_coupled(d.w_gbin, d.carrier_demand_nm)
    o = _engine_drive(vehicle_speed_mps=0.2 * V_FAST, engine_speed_radps=C.firing_radps)
    assert o.start  # the electric start, not the vehicle


def test_c0_lets_go_first_when_it_still_has_pressure() -> None:
    below = math.nextafter(C.firing_radps, 0.0)
    o = _engine_drive(engine_speed_radps=below, c0_pressure_pa=0.1 * C.release_pa + 1.0)
    assert o.sub is SubState.RELEASING and not o.start
    o = _engine_drive(engine_speed_radps=below, c0_pressure_pa=0.1 * C.release_pa)
    assert o.sub is not SubState.RELEASING
