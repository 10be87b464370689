"""Guard functions of the mode machine: named, pure functions of (frame, calibration, timers).

Each guard reads only the sanitised sensor frame, the compiled calibration and the tick-counted
:class:`Timers` record, and returns a bool. The transition table in :mod:`controller.machine`
lists them as ``conditions`` (all must hold); their names appear in the state chart.
Braking intensity is ``z = decel_demand(brake_pedal) / g``.
"""

from __future__ import annotations

from collections.abc import Callable

from controller.compiled import G_MPS2, CompiledCalibration
from controller.signals import SensorFrame


class Timers:
    """Tick counters and the outputs of the tick-counted monitors that guards read.

    | name | unit | meaning |
    |---|---|---|
    | ticks_in_mode | tick | ticks since the current mode was entered (0 on the entry tick) |
    | ticks_at_rest | tick | ticks since a standstill mode (STANDSTILL, or its P/M restart) |
    | | | was entered from another mode (0 on the entry tick): a restart at rest and its |
    | | | hand-over back to STANDSTILL do not restart it |
    | active_faults | bitmask | :class:`~controller.modes.Fault` bits whose reaction is in force |
    | | | (confirmed and not yet healed, or latched): limp home |
    | hydraulics_inhibited | bool | a sequencing fault degraded the bus to engine only for a while |
    | engine_run_ticks | tick | ticks the engine has run without a break (0 while it is not) |
    | vehicle_accel_mps2 | m/s^2 | the last tick's filtered acceleration estimate (0 in neutral) |
    """

    __slots__ = (
        "active_faults",
        "engine_run_ticks",
        "hydraulics_inhibited",
        "ticks_at_rest",
        "ticks_in_mode",
        "vehicle_accel_mps2",
    )

    def __init__(self) -> None:
        self.ticks_in_mode = 0
        self.ticks_at_rest = 0
        self.engine_run_ticks = 0
        self.vehicle_accel_mps2 = 0.0
        self.active_faults = 0
        self.hydraulics_inhibited = False


Guard = Callable[[SensorFrame, CompiledCalibration, Timers], bool]

_GAMMA = 1.4  # nitrogen's ratio of specific heats
_GAMMA_EXP = (_GAMMA - 1.0) / _GAMMA


def _z(f: SensorFrame, c: CompiledCalibration) -> float:
    return c.decel_demand_mps2(f.brake_pedal) / G_MPS2


# --- global ------------------------------------------------------------------------------------


def key_off(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return not f.key_on


def key_on(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return bool(f.key_on)


def fault_active(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """A fault's reaction is in force (confirmed, not healed; or latched): limp home."""
    return t.active_faults != 0


def faults_healed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """No fault's reaction is in force any more (every confirmed fault healed)."""
    return t.active_faults == 0


def hydraulics_inhibited(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Degraded to engine only (a sequencing fault's reaction): no hydraulic function."""
    return t.hydraulics_inhibited


def _hydraulics(c: CompiledCalibration, t: Timers) -> bool:
    return c.hydraulics and not t.hydraulics_inhibited


def dwell_elapsed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The minimum dwell time of a driving mode has passed."""
    return t.ticks_in_mode >= c.mode_dwell_ticks


def launch_dwell_elapsed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """A standstill may launch: its dwell has passed, or the bus has stood in the standstill
    modes for the dwell, a restart at rest included (``ticks_at_rest``), and C2, which the
    P/M crank held and the idling standstill releases, is at the release pressure (the
    sequencer's own test; the engine launch applies C0 at once: release before engage).
    The crank, itself a standstill of 0.4-0.8 s, hands back to STANDSTILL on the tick the
    engine runs; with the dwell counted again from that hand-over the bus stood a further
    0.3 s with the pedal pressed and the engine at idle, behind the conventional bus's
    idling C0 launch (campaign trips 0093, 0222, 0063, 0413)."""
    if t.ticks_in_mode >= c.mode_dwell_ticks:
        return True
    return t.ticks_at_rest >= c.mode_dwell_ticks and f.c2_pressure_pa <= c.release_pa


def tier_dwell_elapsed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The minimum dwell time of a braking tier has passed."""
    return t.ticks_in_mode >= c.tier_dwell_ticks


# --- driver ------------------------------------------------------------------------------------


def accel_pressed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return f.accel_pedal >= c.accel_on


def brake_pressed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return f.brake_pedal >= c.brake_on


def brake_released(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return f.brake_pedal < c.brake_off


def vehicle_stopped(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Below the stop speed with the accelerator released."""
    return f.vehicle_speed_mps < c.stop_mps and f.accel_pedal < c.accel_on


# --- engine and accumulator ----------------------------------------------------------------------


def engine_running(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return bool(f.engine_running)


def engine_not_running(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The engine is not running. Braking hands over to hydraulic drive, which runs the
    engine unfuelled, only then: an engine still running as the brake is released (the
    overrun fuel hold, :mod:`controller.fuel_hold`) goes on in engine drive, whose own way to
    hydraulic drive checks the demand in the gear engaged and the engine's run time (in 3rd
    at 19 km/h hydraulic drive had stopped it, could not carry the accelerator that followed
    and restarted it 0.6 s later: campaign trip-12-0404)."""
    return not f.engine_running


def engine_up_to_idle(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Running at idle speed (within the slip tolerance): a freshly fired engine, still
    climbing from firing speed, would stall if the launch clutch loaded it now."""
    return bool(f.engine_running) and f.engine_speed_radps >= c.idle_radps - c.slip_tol_radps


def engine_can_fire(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The engine turns (or the carrier would turn it) above firing speed."""
    return f.engine_speed_radps >= c.firing_radps or f.carrier_speed_radps >= c.firing_radps


def engine_can_run_coupled(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """An engine fired with C1 and C0 locked may run there: the gearbox input turns at idle
    speed or above, or the driver asks enough torque to lug it below idle
    (coupled_below_idle_min_torque_nm); otherwise its idle governor would drive the bus."""
    w = c.gearbox_input_radps(f.vehicle_speed_mps, f.gear)
    return c.engine_runs_coupled(w, _carrier_demand_nm(f, c))


def engine_cannot_run_coupled(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return not engine_can_run_coupled(f, c, t)


def _below_coupled_fire_floor(f: SensorFrame, c: CompiledCalibration) -> bool:
    """In gear, the gearbox input below the least speed a stopped engine is fired coupled at
    (coupled_fire_min_speed_rpm: its stall speed plus a margin). In neutral (mid-shift) not:
    the gear to come decides."""
    if f.gear <= 0:
        return False
    return c.gearbox_input_radps(f.vehicle_speed_mps, f.gear) < c.coupled_fire_radps


def carrier_fires_coupled(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """In gear, the bus turns the gearbox input at or above coupled_fire_min_speed_rpm: an
    engine fired there, coupled, runs above its stall speed. A dynamic start at a crawl fired
    the engine at 350-450 rpm as hydraulic drive's downshift engaged 1st (the carrier snapped
    from 160 to 350 rpm), and it stalled on the next load step (campaign trips 0030, 0295,
    0352: +4.5-6.8 %, heavy)."""
    return f.gear > 0 and not _below_coupled_fire_floor(f, c)


def dynamic_start_out_of_reach(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """No dynamic start can follow: the engine could not run coupled, or the bus stands
    (below the stop speed) with nothing turning the engine to firing speed. A bus still
    moving stays in hydraulic drive until it turns the engine fast enough (engine drive then
    fires it as the bus turns it). Without the standing case a crush-loaded bus at rest on
    +7.3 % with the accumulator drained (demand enough to lug, so "can run coupled") had
    neither way out and stood in hydraulic drive at p_min to the end of the trip (campaign
    trip-12-0080). Below coupled_fire_min_speed_rpm in gear engine drive takes over too: it
    starts the engine with C0 open while the P/M, C2 held, keeps driving."""
    if not engine_can_run_coupled(f, c, t) or _below_coupled_fire_floor(f, c):
        return True
    return f.vehicle_speed_mps < c.stop_mps and not engine_can_fire(f, c, t)


def hydraulic_launch_ready(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Enough pressure for a hydraulic launch, slow enough for hydraulic drive."""
    return (
        _hydraulics(c, t)
        and f.accumulator_pressure_pa >= c.p_launch_pa
        and f.vehicle_speed_mps < c.hd_enter_max_mps
    )


def hydraulic_launch_holds_grade(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The P/M at this pressure can launch the bus from rest: in 1st gear it gives at least the
    launch hold torque at the wheels (what holds the design grade with a crush load), beyond
    the breakaway drag of the engine it turns and its own friction. Less, and the conventional
    bus's way is taken: the engine launches through C0 slip. At 170 bar (the launch threshold)
    a crush-loaded bus on +7.5 % did not move in hydraulic drive: standstill, hydraulic launch,
    engine drive (nothing turned the engine) and back to standstill every 0.6 s for 4.6 s
    while the conventional bus drove off (campaign trip-12-0413). Engine drive hands over to
    hydraulic drive only with such a P/M too: a crush-loaded creep on +5.8 % at 170 bar went
    to hydraulic drive and back to the engine (outpowered) every 0.3-3 s (trip-12-0449)."""
    return c.pm_launch_capable(f.accumulator_pressure_pa)


def hydraulic_restart_wanted(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Engine off, the P/M can crank it, and it is needed (driver wants to go, or the reserve
    for a later hydraulic restart is running out)."""
    return (
        _hydraulics(c, t)
        and not f.engine_running
        and f.accumulator_pressure_pa >= c.p_crank_pa
        and (f.accel_pedal >= c.accel_on or f.accumulator_pressure_pa < c.p_restart_pa)
    )


def dynamic_start_possible(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Engine stopped, enough pressure for the P/M to turn it (and the bus) to firing speed;
    with C1 open, room to pump too (the P/M raises the sun by braking the ring, PHYSICS.md 3):
    the regeneration entry threshold, as regen_possible has it."""
    return (
        _hydraulics(c, t)
        and not f.engine_running
        and f.accumulator_pressure_pa >= c.p_crank_pa
        and (f.c1_locked or f.accumulator_pressure_pa < 2.0 * c.p_pumping_off_pa - c.p_max_pa)
    )


def dynamic_start_cannot_pump(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """A dynamic start with C1 still open whose P/M can no longer pump: the accumulator reached
    the pumping cut-off (regen_lost's, with dynamic_start_possible's entry threshold below it as
    the hysteresis). With C1 open the P/M raises the stopped engine to the carrier by braking
    the ring (pumping); once the output guard forbids pumping nothing closes C1's slip, and the
    engine, unfuelled until C1 locks, runs down. Seen with cold gas and a full accumulator: the
    start entered at 329 bar, the first 0.2 s of pumping took it to 344, and C1 timed out three
    times (CLUTCH_C1_NO_LOCK latched, campaign trip-12-0368); engine drive then starts the
    engine on its own with C1 open and the engine locks C1 itself."""
    return (
        not f.c1_locked and not f.engine_running and f.accumulator_pressure_pa >= c.p_pumping_off_pa
    )


def stopped_engine_off(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Below the stop speed with the engine not running (restart at standstill)."""
    return f.vehicle_speed_mps < c.stop_mps and not f.engine_running


def crank_pressure_lost(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Too little pressure left to go on motoring the P/M."""
    return f.accumulator_pressure_pa < c.p_motoring_off_pa


def _carrier_demand_nm(f: SensorFrame, c: CompiledCalibration) -> float:
    ratio = c.overall_ratio(f.gear)
    if ratio <= 0.0:
        return 0.0
    return c.wheel_torque_demand_nm(f.vehicle_speed_mps, f.accel_pedal) / (ratio * c.eta_driveline)


def c0_locked(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """C0 is locked: engine drive is not launching through C0 slip. Hydraulic drive locks C0
    at once (the launch's partial apply counts as applied), so leaving a C0 launch for it
    clamped C0 across the slip between the engine at launch speed (1000 rpm) and a creeping
    gearbox input (300 rpm): a 12-27 kN m jolt at the wheels, the driver braked, and the
    engine stopped and was restarted (campaign trip-12-0224, creep at 2.6-7.8 km/h: engine
    drive charged the accumulator to the launch pressure and handed over, 8 times)."""
    return bool(f.c0_locked)


def hydraulic_demand_ok(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The driver asks no more than the P/M can comfortably give (entry, with hysteresis), in
    the gear engaged. In neutral (a shift under way) the demand on the carrier is not known:
    read as 0 it let engine drive stop the engine for hydraulic drive at full pedal in the
    middle of a shift, and the new gear's demand ended hydraulic drive 0.4 s later with a
    dynamic restart (campaign trip-12-0404: 4 such stop-restart pairs in 0.97 km). This
    refusal was taken out once (63b1827) because it sent crush-loaded hill trips into
    hydraulic launches at 170 bar that could not hold the bus (0413, 0222); the launch now
    asks for a P/M that holds the grade (hydraulic_launch_holds_grade)."""
    if c.overall_ratio(f.gear) <= 0.0:
        return False
    return _carrier_demand_nm(f, c) <= c.hd_enter_torque_fraction * c.pm_max_ring_nm(
        f.accumulator_pressure_pa
    )


def hydraulic_stretch_worth_a_stop(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Stopping the running engine for hydraulic drive commits to a restart when the
    accumulator reaches its exit pressure: only when its energy down to that pressure (the gas
    expanding adiabatically, pV = p0 V0) carries the power the P/M would give now (the wheel
    power the pedal asks, in any gear or none, plus the drag and accessories of the engine it
    turns) for at least takeover_min_stretch_s. A dynamic start from a C1-open
    braking tier pumps the accumulator just above the launch pressure; as the driver eased off
    after the start (pedal 0.35-0.45 at 15-24 km/h in 2nd, 70-100 kW) engine drive stopped the
    engine for 1.3-3.3 s of hydraulic drive and restarted it: two starts per dip (campaign
    trips 0325, 0404: 15.3 and 10.3 starts/km against bounds of 12.2 and 8.15). A driver easing
    off towards a stop asks little power and still hands over (trip 0002)."""
    horizon = c.takeover_min_stretch_s
    if horizon <= 0.0:
        return True
    p = f.accumulator_pressure_pa
    if p <= c.p_launch_exit_pa:
        return False
    v = f.vehicle_speed_mps
    # the wheel power the pedal asks (no gear needed: mid-shift, in neutral, too) and the
    # engine the P/M turns, at the gearbox input speed (in neutral: the engine's own)
    w = c.gearbox_input_radps(v, f.gear) if f.gear >= 1 else f.engine_speed_radps
    wheel_w = c.wheel_torque_demand_nm(v, f.accel_pedal) * v / (c.wheel_radius_m * c.eta_driveline)
    power_w = wheel_w + c.turned_engine_nm(w, False) * w
    # a stretch of seconds against a gas time constant of tens: the gas expands adiabatically
    # (nitrogen, gamma 1.4), 0.7 of the isothermal work over 180 -> 150 bar; pV = p0 V0
    energy_j = c.p0v0_j / (_GAMMA - 1.0) * (1.0 - (c.p_launch_exit_pa / p) ** _GAMMA_EXP)
    return energy_j >= power_w * horizon


def hydraulic_drive_can_carry(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hydraulic drive would not end at once (hydraulic_drive_should_end false): a launch from
    rest into it only then. A crush-loaded bus on +7.5 % at 180 bar with the pedal floored:
    the launch could not hold the bus, ended at rest for engine drive with the engine off,
    which fell back to standstill, which launched hydraulically again, every 0.3 s for the rest
    of the trip, rolling back (847 ticks of reverse motion, 43 % short, campaign trip-12-0413;
    the same on 0222); refused, standstill starts the engine and the bus launches on it. (A
    second, demand-only copy of this rule from another branch was merged into this one.)"""
    return not hydraulic_drive_should_end(f, c, t)


def engine_ran_long_enough(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The running engine has run for at least engine_min_run_s since it started."""
    return t.engine_run_ticks >= c.engine_min_run_ticks


def hydraulic_drive_should_end(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Accumulator drained to its exit pressure, too fast, or more demand than the P/M has:
    the carrier demand plus what the P/M spends on the unfuelled engine it turns (drag, the
    accessories from idle speed) above hd_max_torque_fraction of its torque. Without the
    engine's share a floored pedal at 185-220 bar kept hydraulic drive on with the P/M netting
    half the engine's torque, and vehicle-limited trips fell 1.1-1.5 % behind the conventional
    bus (campaign trips 0182, 0489, 0028, 0250)."""
    if f.accumulator_pressure_pa < c.p_launch_exit_pa or f.vehicle_speed_mps > c.hd_max_mps:
        return True
    ratio = c.overall_ratio(f.gear)
    if ratio <= 0.0:
        return False
    carrier_nm = c.wheel_torque_demand_nm(f.vehicle_speed_mps, f.accel_pedal) / (
        ratio * c.eta_driveline
    )
    # the P/M also turns the unfuelled engine: its drag and accessories come off what it has
    carrier_nm += c.turned_engine_nm(f.engine_speed_radps, f.engine_running)
    return carrier_nm > c.hd_max_torque_fraction * c.pm_max_ring_nm(f.accumulator_pressure_pa)


def crawl_handover_due(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hydraulic drive may end into engine drive at a crawl, unless a launch below the stop
    speed still gains launch_gain_min_mps2 or more (the filtered acceleration estimate).
    Engine drive there finds the engine off below the stop speed (engine_stalled) and goes to
    standstill, where the bus rolls back to rest and the P/M cranks the engine before the
    engine launches; from the stop speed up engine drive's crawl bridge keeps the P/M driving
    while the engine starts. A hydraulic launch at 178 bar on +7.6 % with 3.5 t of passengers
    handed over at 0.99 km/h as the pedal rose, rolled back to rest, and the engine launched
    1.1 s later (campaign trip-12-0222, 2.1 % short of the conventional bus)."""
    return not (f.vehicle_speed_mps < c.stop_mps and t.vehicle_accel_mps2 >= c.launch_gain_min_mps2)


def engine_outpowers_pm(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """A launch (the gearbox input below the engine's launch speed) in which the engine would
    give more through a slipping C0 at the launch speed than the P/M at this pressure, by
    hydraulic_drive_handover_margin (1.0), and the driver asks at least that: all the engine
    has. The carrier must turn fast enough to fire the engine coupled (a dynamic start keeps
    the P/M driving while it fires). Judged on the P/M's shortfall alone, a 10 % pedal peak in
    2nd on a downhill started the engine for 0.3 s (trip-12-0260). Without the rule hydraulic
    launches on a hill at full pedal went on to 1.5 x the P/M's torque, 189 bar, and handed
    over 4-5 km/h behind the conventional bus (campaign trips 0413, 0418; docs/campaign.md,
    Findings)."""
    if f.carrier_speed_radps < c.firing_radps or c.overall_ratio(f.gear) <= 0.0:
        return False
    w = c.gearbox_input_radps(f.vehicle_speed_mps, f.gear)
    if w >= c.launch_radps:
        return False
    engine_nm = c.engine_drive_nm(w)
    pm_nm = c.pm_drive_nm(f.accumulator_pressure_pa, f.engine_speed_radps)
    return engine_nm > c.hd_handover_margin * pm_nm and _carrier_demand_nm(f, c) > engine_nm


def pm_not_outpowered(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hydraulic drive may take over from the engine: in a launch (gearbox input below the
    launch speed, engine_outpowers_pm's domain) where the engine gives more than the P/M at
    this pressure, only for a demand within the entry fraction of what the P/M gives
    (hydraulic_drive_enter_torque_fraction of its net torque: hysteresis against
    engine_outpowers_pm). Without it engine drive handed back at 0.8 of the P/M's
    full-displacement torque and the engine took over again 0.3 s later, 3 times in 1.3 s
    (trip-12-0413)."""
    if c.overall_ratio(f.gear) <= 0.0:
        return True
    w = c.gearbox_input_radps(f.vehicle_speed_mps, f.gear)
    if w >= c.launch_radps:
        return True
    pm_nm = c.pm_drive_nm(f.accumulator_pressure_pa, f.engine_speed_radps)
    if c.engine_drive_nm(w) <= pm_nm:
        return True
    return _carrier_demand_nm(f, c) <= c.hd_enter_torque_fraction * pm_nm


# --- braking -----------------------------------------------------------------------------------


def regen_possible(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Regeneration may start: room in the accumulator and fast enough (entry, with hysteresis);
    with C2 open, enough pressure to motor the free P/M shaft up to ring speed first."""
    return (
        _hydraulics(c, t)
        and f.accumulator_pressure_pa < 2.0 * c.p_pumping_off_pa - c.p_max_pa
        and f.accumulator_pressure_pa > (c.p_min_pa if f.c2_locked else c.p_motoring_off_pa)
        and f.vehicle_speed_mps >= c.regen_enter_mps
    )


def regen_lost(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Regeneration must stop: accumulator full or too slow (exit)."""
    return (
        not _hydraulics(c, t)
        or f.accumulator_pressure_pa >= c.p_pumping_off_pa
        or f.vehicle_speed_mps < c.regen_min_mps
    )


def sun_reaction_available(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Engine drag (or breakaway) on the sun can react enough ring torque (C1 open tiers)."""
    reaction = c.beta * c.reaction_margin * c.drag_nm_at(f.engine_speed_radps)
    return reaction >= c.min_regen_ring_nm


def ring_speed_allows_c1_open(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """With C1 open the engine comes to rest and the ring runs at (1 + beta) / beta x the carrier
    speed: the C1-open tiers only while that stays within the P/M's speed limit, with the gear
    choice's margin, in the gear engaged. Until 7b665d2 only in top gear: below it the C1-open
    tier was entered and the gear choice shifted up to make room for the P/M (Manhattan: 3 -> 4
    at 38 km/h as braking began, 13 times), and the rest of the braking stayed in that gear
    (regeneration does not downshift): below 30 km/h in 4th the high tier's P/M at full
    displacement fell short of the demand, 1.14 MJ of friction in 49 s, where the DP brakes in
    1st to 3rd. Without the upshift the braking begins with friction (or the high tier at z2)
    until the P/M's speed allows C1 open: corrected fuel -0.9 % on Manhattan (59.76 -> 59.23
    l/100 km), -1.0 % on HD-UDDS, -0.1 % on OCBC, CBD unchanged."""
    carrier = f.vehicle_speed_mps / c.wheel_radius_m * c.overall_ratio(f.gear)
    return carrier * (1.0 + c.beta) / c.beta <= c.pm_speed_margin * c.pm_max_speed_radps


def ring_speed_allows_high_tier(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The high tier locks C1 and C2: the P/M turns with the carrier. In top gear, where no
    upshift can bring it down, the high tier only while that stays within the P/M's speed
    limit, with the gear choice's margin (as ring_speed_allows_c1_open for the C1-open tiers).
    Without it braking at 100 km/h in 5th on a downhill locked C2 with the P/M at 2,570-2,670
    rpm, over its 2,400 rpm, for 30 s (campaign trip-12-0257); friction braking instead."""
    if f.gear < c.n_gears:
        return True
    carrier = f.vehicle_speed_mps / c.wheel_radius_m * c.overall_ratio(f.gear)
    return carrier <= c.pm_speed_margin * c.pm_max_speed_radps


def sun_reaction_lost(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return not sun_reaction_available(f, c, t)


def z_reaches_z1(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return _z(f, c) >= c.z1


def high_tier_wanted(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """z at or above z2; or the C1-open tiers would over-speed the P/M in the gear engaged
    (ring_speed_allows_c1_open); or, where so calibrated, C1 still locked as braking begins
    fast enough.

    The ring-speed case: braking that began at 38-40 km/h in 3rd below z2 (the pedal still
    rising) had no C1-open tier and took friction only until the bus had slowed to 35 km/h
    (Manhattan: 42 s, 0.77 MJ of friction); the high tier instead, the unfuelled engine's drag
    and the P/M: corrected fuel -0.9 % on Manhattan (59.23 -> 58.68 l/100 km), -0.6 % on
    HD-UDDS, -0.4 % on OCBC."""
    return (
        _z(f, c) >= c.z2
        or not ring_speed_allows_c1_open(f, c, t)
        or (
            c.high_tier_while_c1_locked
            and f.c1_locked
            and f.vehicle_speed_mps >= c.high_tier_while_c1_locked_min_mps
        )
    )


def c1_open_tiers_allowed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The high tier may hand over to the C1-open tiers (where calibrated to keep C1: only below
    the switch's speed floor)."""
    return (
        not c.high_tier_while_c1_locked or f.vehicle_speed_mps < c.high_tier_while_c1_locked_min_mps
    )


def c1_relockable(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The gearbox input turns fast enough (c1_open_min_speed_rpm) for the engine to lock C1
    again after a C1-open tier: only then may braking open C1."""
    return c.gearbox_input_radps(f.vehicle_speed_mps, f.gear) >= c.c1_open_min_radps


def c1_not_relockable(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return not c1_relockable(f, c, t)


def regen_spares_engine(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """The engine is off, or the gearbox input turns at least at c1_relock_speed_rpm, fast
    enough for regeneration to be worth stopping it: at a crawl a running engine keeps idling
    through friction braking (a creeping bus's brake taps had stopped and restarted it every
    second). The C1-relock speed, not the C1-open one: from 850 to 1000 rpm the high tier
    keeps C1 (measured on Manhattan: saving 37.7 % with the 1000 rpm bound)."""
    if not f.engine_running:
        return True
    if c.gearbox_input_radps(f.vehicle_speed_mps, f.gear) >= c.c1_relock_radps:
        return True
    return braking_stops_the_bus(f, c, t)


def braking_stops_the_bus(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Braking, the bus decelerates (measured) fast enough to come to rest within
    regen_stop_horizon_s: a stop, not a tap. The engine stops at rest anyway, so idling it
    through friction braking saves no start and loses what regeneration would store: a stop from
    11 km/h in 2nd, 0.5 s after a dynamic start, went by friction alone and the next launch, on
    +7.7 %, was 10 bar short (campaign trip-12-0002). The measured deceleration, not the
    pedal's: on a downhill creep the brake holds the speed (trips 0410, 0342: 17 s at 4-5 km/h
    on -4.3 %), and a creeping driver's taps (0.3 m/s^2 at 6 km/h) stay taps."""
    horizon = c.regen_stop_horizon_s
    if horizon <= 0.0 or f.brake_pedal < c.brake_on:
        return False
    if f.accumulator_pressure_pa < c.p_restart_pa:
        # at rest the P/M would crank the stopped engine again for the reserve at once
        # (hydraulic_restart_wanted): 3 starts in 16 m instead of 2 (trip 0153)
        return False
    decel = -t.vehicle_accel_mps2
    return decel > 0.0 and f.vehicle_speed_mps <= decel * horizon


def c1_relock_due(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """In a C1-open tier, the gearbox input (a gear engaged) has fallen below
    c1_relock_speed_rpm: lock C1 now, while the engine can still be governed to it."""
    w = c.gearbox_input_radps(f.vehicle_speed_mps, f.gear)
    return 0.0 < w < c.c1_relock_radps


def z_above_z1_band(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return _z(f, c) >= c.z1 + c.z_half_hyst


def z_below_z1_band(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return _z(f, c) < c.z1 - c.z_half_hyst


def z_above_z2_band(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return _z(f, c) >= c.z2 + c.z_half_hyst


def z_below_z2_band(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    return _z(f, c) < c.z2 - c.z_half_hyst


# --- hybrid drive ------------------------------------------------------------------------------
# Hybrid drive (C1 open, C2 on) is the speed coupling: sun (engine), ring (P/M) and carrier
# torques stand as 1 : beta : -(1 + beta), so the engine gives 1 / (1 + beta) of the carrier
# demand on its operating line and the P/M the rest, holding the engine's speed. Its window is
# where the optimum (bench.optimum, `hhb optimum`) uses it: accelerations asking for more than
# the engine gives well on its own, with the accumulator well charged. It is entered from
# engine drive (C0 and C1 locked, C2 engaged first: controller.control_laws) and left back to
# it once C1 is locked again (the P/M governs the engine to the carrier speed first).


def _hybrid_engine_nm(f: SensorFrame, c: CompiledCalibration) -> float:
    """The engine's share of the carrier torque the accelerator asks for (0 in neutral)."""
    ratio = c.overall_ratio(f.gear)
    if ratio <= 0.0:
        return 0.0
    carrier_nm = c.wheel_torque_demand_nm(f.vehicle_speed_mps, f.accel_pedal) / (
        ratio * c.eta_driveline
    )
    return carrier_nm / (1.0 + c.beta)


def _hybrid_pm_radps(f: SensorFrame, c: CompiledCalibration, v: float) -> float:
    """The P/M (ring) speed the shift gate judges hybrid drive by at vehicle speed v (m/s) in
    the gear engaged: the gearbox input speed times (1 + beta) / beta (the engine at rest; with
    it running the ring turns slower)."""
    return c.gearbox_input_radps(v, f.gear) * (1.0 + c.beta) / c.beta


def _hybrid_shift_room_mps(f: SensorFrame, c: CompiledCalibration, v: float) -> float:
    """How far vehicle speed v (m/s) is inside the shift schedule's lines of the gear engaged
    at this pedal (m/s; the smaller of the distances to the upshift and the downshift speed; a
    large number where the gear has no such line)."""
    g = f.gear
    room = 1.0e9
    if 1 <= g < c.n_gears:
        room = c.upshift_mps(g, f.accel_pedal) - v
    if g >= 2:
        below = v - c.downshift_mps(g, f.accel_pedal)
        if below < room:
            room = below
    return room


def hybrid_window_entered(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Engine drive may hand over to hybrid drive: hybrid enabled, engine running coupled (C0
    and C1 locked, a gear engaged), accelerator pressed, pressure at or above
    hybrid_enter_pressure_bar, speed in [hybrid_min_speed_kmh, hybrid_max_speed_kmh] and twice
    hybrid_shift_margin_kmh inside the gear's shift lines, the engine's share of the demand in
    [hybrid_min_engine_torque_nm, hybrid_max_engine_torque_nm], the P/M's share within 0.9 of
    its torque at the pressure and its speed within 0.9 of the shift gate's limit (which
    forces an upshift there), in hybrid_min_gear or above."""
    if not (
        c.hybrid
        and not t.hydraulics_inhibited
        and f.engine_running
        and f.c0_locked
        and f.c1_locked
        and f.gear >= c.hybrid_min_gear
        and f.accel_pedal >= c.accel_on
    ):
        return False
    if f.accumulator_pressure_pa < c.p_hybrid_enter_pa:
        return False
    if not c.hybrid_min_mps <= f.vehicle_speed_mps <= c.hybrid_max_mps:
        return False
    v = f.vehicle_speed_mps
    if _hybrid_shift_room_mps(f, c, v) < 2.0 * c.hybrid_shift_margin_mps:
        return False
    if _hybrid_pm_radps(f, c, v) > 0.9 * c.pm_speed_margin * c.pm_max_speed_radps:
        return False
    te = _hybrid_engine_nm(f, c)
    return (
        c.hybrid_min_engine_nm <= te <= c.hybrid_max_engine_nm
        and c.beta * te <= 0.9 * c.pm_max_ring_nm(f.accumulator_pressure_pa)
    )


def hybrid_outside_window(f: SensorFrame, c: CompiledCalibration) -> bool:
    """The hybrid-drive window no longer holds, with its hysteresis (the exit side of
    :func:`hybrid_window_entered`): engine not running, neutral, accelerator released, pressure
    below hybrid_exit_pressure_bar, speed more than hybrid_speed_hysteresis_kmh outside the
    window or within hybrid_shift_margin_kmh of a shift line, the engine's share more than
    hybrid_torque_hysteresis_nm outside its window, the P/M's share beyond its torque or its
    speed beyond 0.95 of the shift gate's limit. The hybrid-drive law and the clutch targets read it
    too (the P/M then governs the engine to the carrier speed and C1 locks again)."""
    if not f.engine_running or f.gear == 0 or f.accel_pedal < c.accel_off:
        return True
    if f.accumulator_pressure_pa < c.p_hybrid_exit_pa:
        return True
    v = f.vehicle_speed_mps
    hyst = c.hybrid_speed_hyst_mps
    if not c.hybrid_min_mps - hyst <= v <= c.hybrid_max_mps + hyst:
        return True
    if _hybrid_shift_room_mps(f, c, v) < c.hybrid_shift_margin_mps:
        return True
    if _hybrid_pm_radps(f, c, v) > 0.95 * c.pm_speed_margin * c.pm_max_speed_radps:
        return True
    te = _hybrid_engine_nm(f, c)
    band = c.hybrid_torque_hyst_nm
    if not c.hybrid_min_engine_nm - band <= te <= c.hybrid_max_engine_nm + band:
        return True
    return c.beta * te > c.pm_max_ring_nm(f.accumulator_pressure_pa)


def hybrid_window_left(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hybrid drive should end: hydraulics inhibited or :func:`hybrid_outside_window`."""
    return t.hydraulics_inhibited or hybrid_outside_window(f, c)


def hybrid_dwell_elapsed(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hybrid drive has lasted hybrid_min_dwell_s (its window may end it only then)."""
    return t.ticks_in_mode >= c.hybrid_dwell_ticks


def c1_locked(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """C1 locked (sun and carrier turn together)."""
    return bool(f.c1_locked)


def hybrid_relock_out_of_reach(f: SensorFrame, c: CompiledCalibration, t: Timers) -> bool:
    """Hybrid drive cannot lock C1 again itself: the engine has stopped, the hydraulics are
    inhibited, or the P/M can no longer govern the engine (pressure below the motoring cutoff,
    a gear change under way). Engine drive then releases C2 and the engine synchronises C1."""
    return (
        not f.engine_running
        or t.hydraulics_inhibited
        or f.gear == 0
        or f.accumulator_pressure_pa < c.p_motoring_off_pa
    )
