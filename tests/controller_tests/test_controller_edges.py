"""Every expanded edge of the mode table that the ideal-actuator stand-in can drive.

The scenarios of ``test_controller_scenarios`` take every declared transition row, but a row
with a source list expands to one edge per source. These tests drive the controller into each
mode along the first scenario that reaches it, then do what the row's guards ask (key off, a
latched fault, a stop, a brake at each tier's intensity, braking with regeneration ruled out,
a released brake at three accumulator levels, a full accumulator) and check that the expanded
edge itself fired. Edges these tails leave untaken: a stop during a dynamic hydraulic start
(the stand-in fires the engine within ticks, long before the bus can stop), a stop in the
C1-open tiers (they hand over to the high tier first, c1_relock_before_crawl) and the middle
tier losing the sun's reaction (the stand-in keeps the engine speed, and with it the drag that
reacts the ring torque). The scenario files take what the stand-in allows by overriding it (an
engine that will not fire, a set engine speed), e.g.
``examples/scenarios/stop_from/dynamic_hydraulic_start.toml`` and
``examples/scenarios/reaction_lost/braking_middle.toml``;
``test_every_declared_transition_is_taken`` checks the scenario folder as a whole.
"""

from __future__ import annotations

import pytest
from test_controller_scenarios import SCENARIOS, Z_HIGH, Z_LOW, Z_MIDDLE

from controller.machine import BRAKING, DRIVING, MOVING, REGEN_TIERS
from controller.modes import Mode
from controller.scenario import Scenario, Step, run_scenario

M = Mode


def prefix_to(mode: Mode, min_speed_mps: float = 0.0) -> Scenario | None:
    """The first scenario, cut after the first step that ends in ``mode`` with the held vehicle
    speed at least ``min_speed_mps`` (None: never)."""
    for s in SCENARIOS:
        speed = 0.0
        for i, step in enumerate(s.steps):
            speed = step.inputs.get("vehicle_speed_mps", speed)
            if step.mode is mode and speed >= min_speed_mps:
                return Scenario(f"{s.name} [to {mode.name}]", list(s.steps[: i + 1]),
                                s.calibration, s.overrides)  # fmt: skip
    return None


REACHED = [m for m in Mode if prefix_to(m) is not None]


def edges_after(prefix: Scenario, tail: list[Step]) -> set[tuple[str, Mode, Mode]]:
    """Run prefix + tail; the (trigger, source, dest) edges fired during the tail."""
    fired: list[tuple[str, Mode, Mode]] = []
    run_scenario(Scenario(prefix.name, [*prefix.steps, *tail], prefix.calibration,
                          prefix.overrides),
                 listener=lambda t, s, d: fired.append((t, s, d)))  # fmt: skip
    n_prefix = len(run_scenario_edges(prefix))
    return set(fired[n_prefix:])


def run_scenario_edges(s: Scenario) -> list[tuple[str, Mode, Mode]]:
    fired: list[tuple[str, Mode, Mode]] = []
    run_scenario(s, listener=lambda t, src, d: fired.append((t, src, d)))
    return fired


def test_the_scenarios_reach_every_mode() -> None:
    assert set(REACHED) == set(Mode)


@pytest.mark.parametrize("mode", [m for m in REACHED if m is not M.OFF], ids=lambda m: m.name)
def test_key_off_from_every_mode(mode: Mode) -> None:
    prefix = prefix_to(mode)
    assert prefix is not None
    fired = edges_after(prefix, [Step(2, {"key_on": False}, M.OFF, "000",
                                      note="key off: straight to OFF, all released")])  # fmt: skip
    assert ("key_switched_off", mode, M.OFF) in fired


@pytest.mark.parametrize(
    "mode", [m for m in REACHED if m not in (M.OFF, M.LIMP_HOME)], ids=lambda m: m.name
)
def test_a_latched_fault_from_every_mode_goes_to_limp_home(mode: Mode) -> None:
    prefix = prefix_to(mode)
    assert prefix is not None
    # A NaN pressure latches SENSOR_MISSING once it outlasts missing_debounce_s; at 0 it latches
    # at once, before a short-lived mode (a hydraulic restart takes a few ticks here) has ended.
    prefix = Scenario(prefix.name, prefix.steps, prefix.calibration,
                      {**prefix.overrides, "faults.missing_debounce_s": 0.0})  # fmt: skip
    tail = [Step(2, {"accumulator_pressure_pa": float("nan")}, M.LIMP_HOME, "--0",
                 note="limp home: the P/M declutched")]  # fmt: skip
    fired = edges_after(prefix, tail)
    assert ("fault_to_limp_home", mode, M.LIMP_HOME) in fired


# A dynamic hydraulic start fires the engine within a few ticks, long before the bus (whose
# speed the stand-in rate-limits to a real deceleration) can stop: the direct edge is there for
# a start that outlasts the stop, which this stand-in cannot make.
# The C1-open tiers hand over to the high tier (c1_relock_before_crawl) before the engine could
# no longer lock C1 again, far above the stop speed: they never stop themselves.
STOPPABLE = [
    m
    for m in REACHED
    if m in MOVING and m not in (M.DYNAMIC_HYDRAULIC_START, M.BRAKING_LOW, M.BRAKING_MIDDLE)
]


@pytest.mark.parametrize("mode", STOPPABLE, ids=lambda m: m.name)
def test_stopping_from_every_moving_mode(mode: Mode) -> None:
    prefix = prefix_to(mode)
    assert prefix is not None
    # With the shipped lines the bus leaves these modes on their own low-speed exits before it
    # stops (regeneration ends at 2 km/h, hybrid drive below 0.9 x 20 km/h or with the pedal
    # released), so a stop from them comes through friction braking or engine drive. Lines
    # below the stop speed (1 km/h) let the stop itself end the mode.
    prefix = Scenario(prefix.name, prefix.steps, prefix.calibration,
                      {**prefix.overrides, "braking.regen_min_speed_kmh": 0.5,
                       "hydraulics.hybrid_min_speed_kmh": 0.5})  # fmt: skip
    # The pedal rests between accel_off (0.01) and accel_on (0.02): "released" for the stop,
    # still "pressed" for hybrid drive's exit.
    fired = edges_after(
        prefix, [Step(100, {"vehicle_speed_mps": 0.0, "accel_pedal": 0.015}, M.STANDSTILL)]
    )
    assert ("stopped", mode, M.STANDSTILL) in fired


BRAKE_ENTRIES = {
    "brake_low_tier": (M.BRAKING_LOW, Z_LOW),
    "brake_middle_tier": (M.BRAKING_MIDDLE, Z_MIDDLE),
    "brake_high_tier": (M.BRAKING_HIGH, Z_HIGH),
}
# Braking begins from a mode where the bus moves (regeneration needs 4 km/h to start).
BRAKE_SOURCES = [m for m in DRIVING if prefix_to(m, 2.0) is not None]


def test_the_scenarios_reach_every_driving_mode_at_speed() -> None:
    assert set(BRAKE_SOURCES) == set(DRIVING)


@pytest.mark.parametrize("trigger", list(BRAKE_ENTRIES))
@pytest.mark.parametrize("mode", BRAKE_SOURCES, ids=lambda m: m.name)
def test_each_braking_tier_is_entered_from_every_driving_mode(mode: Mode, trigger: str) -> None:
    prefix = prefix_to(mode, 2.0)
    assert prefix is not None
    tier, pedal = BRAKE_ENTRIES[trigger]
    fired = edges_after(prefix, [Step(3, {"accel_pedal": 0.0, "brake_pedal": pedal}, tier)])
    assert (trigger, mode, tier) in fired


@pytest.mark.parametrize("mode", BRAKE_SOURCES, ids=lambda m: m.name)
def test_braking_without_regeneration_is_friction_only_from_every_driving_mode(
    mode: Mode,
) -> None:
    prefix = prefix_to(mode, 2.0)
    assert prefix is not None
    # Regeneration may start only from 39 km/h here: the bus is slower, the brakes do it all.
    prefix = Scenario(prefix.name, prefix.steps, prefix.calibration,
                      {**prefix.overrides, "braking.regen_enter_speed_kmh": 39.0})  # fmt: skip
    tail = [Step(3, {"accel_pedal": 0.0, "brake_pedal": Z_HIGH}, M.FRICTION_BRAKING)]
    assert ("brake_friction_only", mode, M.FRICTION_BRAKING) in edges_after(prefix, tail)


# Which driving mode a released brake hands over to depends on the accumulator: enough for a
# hydraulic launch (250 bar), enough only to crank the engine (160 bar), or too little (145 bar)
# with the engine then running or started on the way.
RELEASES = {
    "brake_released_hydraulic": (M.HYDRAULIC_DRIVE, 250e5),
    "brake_released_dynamic_start": (M.DYNAMIC_HYDRAULIC_START, 160e5),
    "brake_released_engine": (M.ENGINE_DRIVE, 145e5),
}
RELEASE = {"brake_pedal": 0.0, "accel_pedal": 0.2}


def release_case(mode: Mode, pressure_pa: float) -> tuple[Scenario, list[Step]]:
    """A prefix into braking ``mode`` and a tail that releases the brake in it.

    The stand-in moves the pressure at a finite rate, and a released pedal drops z below every
    tier band, so the tail must release while the mode still holds: low tier, after the pressure
    has settled; high tier and friction braking, at once (from the high tier the drop in z
    would otherwise take it down a tier first); middle tier, entered from the high tier and
    released once the mode dwell (0.3 s) has passed but not the tier dwell (0.5 s).
    """
    p = {"accumulator_pressure_pa": pressure_pa}
    if mode is M.BRAKING_MIDDLE:
        prefix = prefix_to(M.BRAKING_HIGH, 2.0)
        tail = [Step(60, {**p, "brake_pedal": Z_HIGH}), Step(1, {"brake_pedal": Z_MIDDLE}),
                Step(45, RELEASE)]  # fmt: skip
    elif mode is M.BRAKING_LOW:
        prefix = prefix_to(mode, 2.0)
        tail = [Step(60, p), Step(45, RELEASE)]
    else:
        prefix = prefix_to(mode, 2.0)
        tail = [Step(60, {**p, **RELEASE})]
    assert prefix is not None
    return prefix, tail


@pytest.mark.parametrize("trigger", list(RELEASES))
@pytest.mark.parametrize("mode", BRAKING, ids=lambda m: m.name)
def test_a_released_brake_hands_over_to_each_driving_mode(mode: Mode, trigger: str) -> None:
    dest, pressure_pa = RELEASES[trigger]
    prefix, tail = release_case(mode, pressure_pa)
    assert (trigger, mode, dest) in edges_after(prefix, tail)


@pytest.mark.parametrize("trigger", list(BRAKE_ENTRIES))
def test_regeneration_resumes_from_friction_braking_in_each_tier(trigger: str) -> None:
    prefix = prefix_to(M.FRICTION_BRAKING, 2.0)
    assert prefix is not None
    tier, pedal = BRAKE_ENTRIES[trigger]
    tail = [Step(3, {"accumulator_pressure_pa": 200e5, "brake_pedal": pedal}, tier,
                 note="room in the accumulator again")]  # fmt: skip
    assert (trigger, M.FRICTION_BRAKING, tier) in edges_after(prefix, tail)


@pytest.mark.parametrize("mode", REGEN_TIERS, ids=lambda m: m.name)
def test_a_full_accumulator_ends_regeneration_in_every_tier(mode: Mode) -> None:
    prefix = prefix_to(mode, 2.0)
    assert prefix is not None
    tail = [Step(20, {"accumulator_pressure_pa": 340e5}, M.FRICTION_BRAKING,
                 note="at p_max: friction only")]  # fmt: skip
    assert ("regen_lost", mode, M.FRICTION_BRAKING) in edges_after(prefix, tail)
