"""Issue 12, the mechanisms the 100-trip robustness campaign of seed 12 found at 0f474f7 (84 of
100 trips passed), each with the campaign trip that showed it, run again here through the
campaign's own runner and judge (both buses, the trip's passengers, charge and temperature),
and where the mechanism is a single rule, a unit test of that rule. The mechanisms found and
not fixed yet are listed in docs/campaign.md (Findings).

| trip | what happened | fix |
|---|---|---|
| 0067 | 60 km/h cruise held at 54.5 km/h in 3rd: full-pedal 3 -> 4 line (55 km/h) above the governed speed | rev-limit upshift (``controller.gears``) |
| 0002 | hydraulic launches short of the demand by the P/M's friction (70 N m) | P/M loss feed-forward in hydraulic drive |
| 0019 | a hop's dip at 5 km/h after braking in 3rd: 3 -> 2 -> 1, two torque interruptions in 1.5 s (1.32 % short once the P/M feed-forward was in) | skip downshifts (``controller.gears``) |
| 0149, 0308 | creep blips launched hydraulically fell behind the conventional bus's C0 launch (1.53 and 1.07 %): hydraulic drive fed forward only the engine's drag, not the inertia of the engine, coupler and P/M rotor it accelerates with the bus (about 2 kg m^2 at the carrier) nor the accessories' belt torque once the engine turns at idle speed | ``coupled_load_nm`` in hydraulic drive |
| 0182 | a floored pedal kept hydraulic drive on at 185-220 bar although the P/M, once it had turned the unfuelled engine (drag, accessories), netted half the engine's torque: vehicle-limited trips 1.1-1.5 % behind | the exit line (``hydraulic_drive_should_end``) counts the engine the P/M turns |
| 0080 | crush load at rest on +7.3 %, accumulator drained, full pedal: neither way out of hydraulic drive held (the demand made "can run coupled" true, nothing turned the engine to firing speed); stood at p_min to the end | ``dynamic_start_out_of_reach`` guards ``hydraulic_drive_ends_at_crawl`` |

Found by the 500-trip campaign of seed 12 (the faults and invariant violations left there):

| trip | what happened | fix |
|---|---|---|
| 0368 | cold gas, full accumulator: a dynamic start with C1 open pumped the accumulator from 329 to 344 bar in 0.2 s, pumping was then forbidden and nothing closed C1's slip; a downshift in it put the P/M at 2,700 rpm; CLUTCH_C1_NO_LOCK | ``dynamic_start_pumping_blocked`` (to engine drive); the shift gate judges the P/M speed C1-open while C1 is open |
| 0427 | the engine's P-only synchroniser settled 7-9 rad/s above the carrier against the accessories' 75 N m (tolerance 6.3 rad/s): C1 never locked in engine drive; CLUTCH_C1_NO_LOCK | integral action in the engine synchroniser (``engine_speed_integral_gain_nm_per_rad``) |
| 0257 | a trace above the bus's top speed on -5.3 %: the wheels overran the engine to 2,730 rpm (both buses), and the high tier locked C2 with the P/M at 2,670 rpm; 9,153 invariant ticks | engine overrun brake (``controller.overrun``); ``ring_speed_allows_high_tier`` |
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from bench.campaign.generator import generate_trips
from bench.campaign.properties import judge
from bench.campaign.runner import run_trip
from controller import load_calibration
from controller.compiled import CompiledCalibration
from controller.gears import GearSelector

KMH = 1.0 / 3.6


@pytest.fixture(scope="module")
def compiled() -> CompiledCalibration:
    return CompiledCalibration.from_calibration(load_calibration("baseline"))


def _campaign_trip(index: int) -> tuple[Any, Any]:
    """Trip ``index`` of seed 12, both runs, judged: (verdict, figures)."""
    from plant.params import load_vehicle_data

    _, table = load_vehicle_data("zk6126hg")
    spec = generate_trips(12, 1, start=index)[0]
    if spec.skip_reason:
        pytest.skip(spec.skip_reason)
    figures, _ = run_trip(
        spec,
        load_calibration("baseline"),
        load_calibration("conventional"),
        table,
        "zk6126hg",
        0.01,
    )
    return judge(figures), figures


def test_the_selector_upshifts_out_of_the_engine_governor(compiled: CompiledCalibration) -> None:
    """3rd gear at 54.5 km/h and full pedal: the schedule's line (55 km/h) is above what the
    governed engine reaches in 3rd; the selector must upshift anyway, and not before the rev
    limit at a part pedal that the schedule keeps in 3rd."""
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(54.5 * KMH, 1.0, 3, regen=False, ring_factor=0.0) == 4
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(40.0 * KMH, 1.0, 3, regen=False, ring_factor=0.0) == 3


def test_the_selector_skips_gears_on_a_downshift(compiled: CompiledCalibration) -> None:
    """Braking ended in 3rd at 5 km/h; the accelerator goes down: straight to 1st."""
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(5.0 * KMH, 0.1, 3, regen=False, ring_factor=0.0) == 1
    sel = GearSelector(compiled)
    sel.requested = 3
    assert sel.step(15.0 * KMH, 0.1, 3, regen=False, ring_factor=0.0) == 2


def test_hydraulic_drive_always_has_a_way_out_at_rest(compiled: CompiledCalibration) -> None:
    """At rest, engine stopped, full pedal on a hill: a dynamic start is out of reach."""
    from controller import guards as g
    from controller.signals import SensorFrame

    f = SensorFrame(
        accel_pedal=1.0,
        brake_pedal=0.0,
        vehicle_speed_mps=0.0,
        engine_speed_radps=0.0,
        pm_speed_radps=0.0,
        ring_speed_radps=0.0,
        carrier_speed_radps=0.0,
        accumulator_pressure_pa=140e5,
        accumulator_gas_temperature_k=300.0,
        c0_pressure_pa=20e5,
        c1_pressure_pa=20e5,
        c2_pressure_pa=20e5,
        c0_locked=True,
        c1_locked=True,
        c2_locked=True,
        engine_running=False,
        gear=1,
        key_on=True,
    )
    t = g.Timers()
    assert g.engine_can_run_coupled(f, compiled, t)  # the demand is enough to lug
    assert not g.engine_can_fire(f, compiled, t)
    assert g.dynamic_start_out_of_reach(f, compiled, t)
    # moving and turning the engine above firing speed: the dynamic start stays possible, from
    # the coupled firing floor up (6 km/h: 640 rpm in 1st); below it (4 km/h: 430 rpm) a moving
    # bus hands over to engine drive (the crawl handover: fired coupled there it stalled)
    w = 500.0 * 3.141592653589793 / 30.0
    moving = dataclasses.replace(f, vehicle_speed_mps=6.0 * KMH, engine_speed_radps=w,
                                 carrier_speed_radps=w)  # fmt: skip
    assert not g.dynamic_start_out_of_reach(moving, compiled, t)
    crawl = dataclasses.replace(moving, vehicle_speed_mps=4.0 * KMH)
    assert g.dynamic_start_out_of_reach(crawl, compiled, t)


@pytest.mark.slow
def test_trip_0019_a_dip_to_5_kmh_is_one_downshift() -> None:
    verdict, _ = _campaign_trip(19)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0080_the_bus_does_not_stand_in_hydraulic_drive() -> None:
    """Vehicle-limited (the conventional bus falls behind too); at 0f474f7 plus the P/M
    feed-forward and skip shifts the hybrid stood still from 94 s to the end (25.5 %)."""
    verdict, figures = _campaign_trip(80)
    h, c = figures["hybrid"], figures["conventional"]
    assert h["distance_km"] >= 0.9 * c["distance_km"]
    assert verdict.values["invariant_violations"] == 0


@pytest.mark.slow
def test_trip_0067_a_60_kmh_cruise_reaches_60_kmh() -> None:
    verdict, figures = _campaign_trip(67)
    assert verdict.ok, (verdict.failed, verdict.values)
    assert figures["hybrid"]["trace_rms_kmh"] <= 1.0


@pytest.mark.slow
def test_trip_0002_hydraulic_launches_keep_up_with_the_conventional_bus() -> None:
    """Four hops on up to +7.7 % with the accumulator full: 1.08 % short at 0f474f7."""
    verdict, _ = _campaign_trip(2)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0368_a_dynamic_start_on_a_full_accumulator_latches_nothing() -> None:
    """Before: CLUTCH_C1_NO_LOCK at 54.4 s and 2,639 ticks of P/M over-speed."""
    verdict, figures = _campaign_trip(368)
    assert verdict.values["faults_latched"] == 0, figures["hybrid"].get("faults")
    assert verdict.values["invariant_violations"] == 0
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0427_the_engine_locks_c1_against_its_accessory_load() -> None:
    """Before: CLUTCH_C1_NO_LOCK at 112.0 s after three timeouts in engine drive. (The trip
    still fails trace RMS and distance: its hydraulic launches fall behind the conventional
    bus's, docs/campaign.md.)"""
    verdict, figures = _campaign_trip(427)
    assert verdict.values["faults_latched"] == 0, figures["hybrid"].get("faults")
    assert verdict.values["limp_home_s"] == 0
    assert verdict.values["invariant_violations"] == 0


@pytest.mark.slow
def test_trip_0257_no_engine_or_pm_over_speed_on_a_downhill_above_top_speed() -> None:
    """Before: 3,571 ticks of engine and 5,582 of P/M over-speed (the conventional bus: 3,560
    of engine over-speed)."""
    verdict, figures = _campaign_trip(257)
    assert verdict.values["invariant_violations"] == 0, figures["hybrid"].get("invariant_detail")
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0149_a_hydraulic_creep_blip_keeps_up_with_the_conventional_bus() -> None:
    """A 13 m HD-UDDS window, empty bus, flat: the hydraulic launch to 8 km/h gave 15-40 %
    less wheel torque than the pedal asked (the engine, coupler and P/M rotor that the P/M
    accelerates with the bus, and the accessories' belt torque from 700 rpm), 1.53 % short at
    50e47ec. Needs ../shared/cycles."""
    verdict, _ = _campaign_trip(149)
    assert verdict.ok, (verdict.failed, verdict.values)
    assert verdict.values["distance_dev_pct"] < 0.8


@pytest.mark.slow
def test_trip_0308_a_crush_loaded_creep_launch_keeps_up_with_the_conventional_bus() -> None:
    """19 m, crush load, -0.9 %: one hydraulic launch to 6.7 km/h, 1.07 % short at 50e47ec."""
    verdict, _ = _campaign_trip(308)
    assert verdict.ok, (verdict.failed, verdict.values)


@pytest.mark.slow
def test_trip_0182_a_floored_hydraulic_launch_hands_over_to_the_engine() -> None:
    """The built-in CBD stretched x0.70 (no shared file), 4.7 t of passengers, flat,
    vehicle-limited: at full pedal hydraulic drive stayed on at 185-220 bar with the P/M netting
    half the engine's torque once it had turned the unfuelled engine (its drag and accessories
    were not in the exit line), 1.37 % short at 50e47ec."""
    verdict, _ = _campaign_trip(182)
    assert verdict.ok, (verdict.failed, verdict.values)


# The campaign's module docstring table is wider than the line limit on purpose.
# ruff: noqa: E501
