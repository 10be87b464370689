"""The mode machine, declared as data: states are :class:`~controller.modes.Mode`, transitions a
priority-ordered list of dicts with named guard functions (all conditions must hold).

For each state the first transition (in list order) whose conditions all hold fires. The
machine is built with ``transitions`` (``auto_transitions=False``); the supervisor evaluates
the current state's precomputed guard list in plain Python every tick and calls into the
machine only when a transition fires, so the per-tick cost stays a few microseconds.

The state chart in the README is generated from the built machine (``hhb diagram``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from transitions import Machine

from controller import guards as g
from controller.modes import Mode

M = Mode
ALL_BUT_OFF = [m for m in Mode if m is not M.OFF]
DRIVING = [M.HYDRAULIC_DRIVE, M.DYNAMIC_HYDRAULIC_START, M.ENGINE_DRIVE, M.HYBRID_DRIVE]
REGEN_TIERS = [M.BRAKING_LOW, M.BRAKING_MIDDLE, M.BRAKING_HIGH]
BRAKING = [*REGEN_TIERS, M.FRICTION_BRAKING]
MOVING = DRIVING + BRAKING

# Priority-ordered: for a given source state, earlier entries win.
TRANSITIONS: list[dict[str, Any]] = [
    # --- always first: key and faults ---
    {
        "trigger": "key_switched_off",
        "source": ALL_BUT_OFF,
        "dest": M.OFF,
        "conditions": [g.key_off],
    },
    {
        "trigger": "fault_to_limp_home",
        "source": [m for m in ALL_BUT_OFF if m is not M.LIMP_HOME],
        "dest": M.LIMP_HOME,
        "conditions": [g.fault_active],
    },
    {
        # every confirmed fault healed (none latched): limp home hands back to engine drive,
        # whose clutch plan it shares
        "trigger": "limp_home_recovered",
        "source": M.LIMP_HOME,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.dwell_elapsed, g.faults_healed],
    },
    {
        # a sequencing fault degraded the bus to engine only for a while
        "trigger": "hydraulics_degraded",
        "source": [M.HYDRAULIC_DRIVE, M.DYNAMIC_HYDRAULIC_START],
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.hydraulics_inhibited],
    },
    {
        "trigger": "hydraulic_restart_inhibited",
        "source": M.STANDSTILL_HYDRAULIC_START,
        "dest": M.STANDSTILL,
        "conditions": [g.hydraulics_inhibited],
    },
    {"trigger": "key_switched_on", "source": M.OFF, "dest": M.STANDSTILL, "conditions": [g.key_on]},
    # --- standstill: launch and restart ---
    {
        "trigger": "hydraulic_launch",
        "source": M.STANDSTILL,
        "dest": M.HYDRAULIC_DRIVE,
        "conditions": [
            g.dwell_elapsed,
            g.accel_pressed,
            g.hydraulic_launch_ready,
            g.hydraulic_launch_holds_grade,
            g.hydraulic_drive_can_carry,
        ],
    },
    {
        "trigger": "hydraulic_restart",
        "source": M.STANDSTILL,
        "dest": M.STANDSTILL_HYDRAULIC_START,
        "conditions": [g.dwell_elapsed, g.hydraulic_restart_wanted],
    },
    {
        "trigger": "engine_launch",
        "source": M.STANDSTILL,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.launch_dwell_elapsed, g.accel_pressed, g.engine_up_to_idle],
    },
    {
        "trigger": "restart_done",
        "source": M.STANDSTILL_HYDRAULIC_START,
        "dest": M.STANDSTILL,
        "conditions": [g.engine_running],
    },
    {
        "trigger": "restart_aborted",
        "source": M.STANDSTILL_HYDRAULIC_START,
        "dest": M.STANDSTILL,
        "conditions": [g.crank_pressure_lost],
    },
    # --- coming to a stop ---
    {
        "trigger": "stopped",
        "source": MOVING,
        "dest": M.STANDSTILL,
        "conditions": [g.vehicle_stopped],
    },
    {
        "trigger": "engine_stalled",
        "source": [M.ENGINE_DRIVE],
        "dest": M.STANDSTILL,
        "conditions": [g.stopped_engine_off],
    },
    # --- braking begins (from driving, or regeneration resumes from friction braking) ---
    {
        "trigger": "brake_high_tier",
        "source": [*DRIVING, M.FRICTION_BRAKING],
        "dest": M.BRAKING_HIGH,
        "conditions": [
            g.brake_pressed,
            g.regen_possible,
            g.regen_spares_engine,
            g.ring_speed_allows_high_tier,
            g.high_tier_wanted,
        ],
    },
    {
        # too slow for the engine to lock C1 again after a C1-open tier: keep C1 (high tier)
        "trigger": "brake_high_tier_c1_kept",
        "source": [*DRIVING, M.FRICTION_BRAKING],
        "dest": M.BRAKING_HIGH,
        "conditions": [
            g.brake_pressed,
            g.regen_possible,
            g.regen_spares_engine,
            g.ring_speed_allows_high_tier,
            g.c1_not_relockable,
        ],
    },
    {
        "trigger": "brake_middle_tier",
        "source": [*DRIVING, M.FRICTION_BRAKING],
        "dest": M.BRAKING_MIDDLE,
        "conditions": [
            g.brake_pressed,
            g.regen_possible,
            g.c1_relockable,
            g.sun_reaction_available,
            g.ring_speed_allows_c1_open,
            g.z_reaches_z1,
        ],
    },
    {
        "trigger": "brake_low_tier",
        "source": [*DRIVING, M.FRICTION_BRAKING],
        "dest": M.BRAKING_LOW,
        "conditions": [
            g.brake_pressed,
            g.regen_possible,
            g.c1_relockable,
            g.sun_reaction_available,
            g.ring_speed_allows_c1_open,
        ],
    },
    {
        "trigger": "brake_friction_only",
        "source": DRIVING,
        "dest": M.FRICTION_BRAKING,
        "conditions": [g.brake_pressed],
    },
    # --- regeneration stops ---
    {
        "trigger": "regen_lost",
        "source": REGEN_TIERS,
        "dest": M.FRICTION_BRAKING,
        "conditions": [g.regen_lost],
    },
    {
        "trigger": "sun_reaction_lost",
        "source": [M.BRAKING_LOW, M.BRAKING_MIDDLE],
        "dest": M.FRICTION_BRAKING,
        "conditions": [g.sun_reaction_lost],
    },
    {
        # slowing in a C1-open tier: lock C1 while the engine can still be governed to the
        # carrier (hysteresis against c1_relockable: c1_relock < c1_open_min speed)
        "trigger": "c1_relock_before_crawl",
        "source": [M.BRAKING_LOW, M.BRAKING_MIDDLE],
        "dest": M.BRAKING_HIGH,
        "conditions": [g.c1_relock_due],
    },
    # --- braking tier changes (hysteresis bands around z1, z2; minimum dwell) ---
    {
        "trigger": "tier_up_to_high",
        "source": [M.BRAKING_LOW, M.BRAKING_MIDDLE],
        "dest": M.BRAKING_HIGH,
        "conditions": [g.tier_dwell_elapsed, g.z_above_z2_band],
    },
    {
        "trigger": "tier_up_to_middle",
        "source": M.BRAKING_LOW,
        "dest": M.BRAKING_MIDDLE,
        "conditions": [g.tier_dwell_elapsed, g.z_above_z1_band],
    },
    {
        "trigger": "tier_down_to_middle",
        "source": M.BRAKING_HIGH,
        "dest": M.BRAKING_MIDDLE,
        "conditions": [
            g.tier_dwell_elapsed,
            g.c1_open_tiers_allowed,
            g.c1_relockable,
            g.z_below_z2_band,
            g.sun_reaction_available,
            g.ring_speed_allows_c1_open,
        ],
    },
    {
        "trigger": "tier_down_to_low",
        "source": M.BRAKING_MIDDLE,
        "dest": M.BRAKING_LOW,
        "conditions": [g.tier_dwell_elapsed, g.z_below_z1_band],
    },
    # --- braking ends ---
    {
        "trigger": "brake_released_hydraulic",
        "source": BRAKING,
        "dest": M.HYDRAULIC_DRIVE,
        "conditions": [
            g.dwell_elapsed,
            g.brake_released,
            g.engine_not_running,
            g.hydraulic_launch_ready,
        ],
    },
    {
        "trigger": "brake_released_dynamic_start",
        "source": BRAKING,
        "dest": M.DYNAMIC_HYDRAULIC_START,
        "conditions": [
            g.dwell_elapsed,
            g.brake_released,
            g.dynamic_start_possible,
            g.engine_can_run_coupled,
        ],
    },
    {
        "trigger": "brake_released_engine",
        "source": BRAKING,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.dwell_elapsed, g.brake_released],
    },
    # --- hydraulic drive ends with a dynamic start ---
    {
        "trigger": "hydraulic_drive_ends",
        "source": M.HYDRAULIC_DRIVE,
        "dest": M.DYNAMIC_HYDRAULIC_START,
        "conditions": [
            g.dwell_elapsed,
            g.hydraulic_drive_should_end,
            g.engine_can_fire,
            g.engine_can_run_coupled,
            g.carrier_fires_coupled,
        ],
    },
    {
        # in a launch the engine's C0 launch outpowers the P/M at this pressure and the driver
        # asks for all of it: a dynamic start hands over while the P/M still drives (the
        # guard asks for a carrier above firing speed and a demand the engine runs coupled
        # at: engine_can_fire and engine_can_run_coupled hold with it), in gear and above the
        # coupled firing floor (carrier_fires_coupled; below it the P/M drives on)
        "trigger": "hydraulic_drive_outpowered",
        "source": M.HYDRAULIC_DRIVE,
        "dest": M.DYNAMIC_HYDRAULIC_START,
        "conditions": [g.dwell_elapsed, g.engine_outpowers_pm, g.carrier_fires_coupled],
    },
    {
        # below idle speed the engine would drive the bus up to it if fired coupled, or
        # nothing turns it to firing speed: engine drive instead, which starts it with C0
        # open and launches through C0 slip
        "trigger": "hydraulic_drive_ends_at_crawl",
        "source": M.HYDRAULIC_DRIVE,
        "dest": M.ENGINE_DRIVE,
        "conditions": [
            g.dwell_elapsed,
            g.hydraulic_drive_should_end,
            g.dynamic_start_out_of_reach,
            g.crawl_handover_due,
        ],
    },
    {
        # the P/M can no longer pump to raise the engine with C1 open (accumulator full):
        # engine drive starts the engine on its own and locks C1 with it
        "trigger": "dynamic_start_pumping_blocked",
        "source": M.DYNAMIC_HYDRAULIC_START,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.dynamic_start_cannot_pump],
    },
    {
        "trigger": "engine_fired",
        "source": M.DYNAMIC_HYDRAULIC_START,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.engine_running],
    },
    # --- engine drive, hybrid drive ---
    {
        "trigger": "hybrid_enter",
        "source": M.ENGINE_DRIVE,
        "dest": M.HYBRID_DRIVE,
        "conditions": [g.dwell_elapsed, g.hybrid_window_entered],
    },
    {
        # the window has ended and the P/M has governed the engine to the carrier speed, where
        # C1 locked again (controller.control_laws.hybrid_drive): engine drive releases C2
        "trigger": "hybrid_exit",
        "source": M.HYBRID_DRIVE,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.hybrid_dwell_elapsed, g.hybrid_window_left, g.c1_locked],
    },
    {
        # the P/M cannot bring the engine to C1 (engine stopped, pressure at the motoring
        # cutoff, a gear change, hydraulics inhibited; each of them also ends the window): at
        # once, engine drive releases C2 and the engine synchronises C1
        "trigger": "hybrid_exit_unsynchronised",
        "source": M.HYBRID_DRIVE,
        "dest": M.ENGINE_DRIVE,
        "conditions": [g.hybrid_relock_out_of_reach],
    },
    {
        "trigger": "engine_to_hydraulic",
        "source": M.ENGINE_DRIVE,
        "dest": M.HYDRAULIC_DRIVE,
        "conditions": [
            g.dwell_elapsed,
            g.accel_pressed,
            g.hydraulic_launch_ready,
            g.hydraulic_launch_holds_grade,
            g.hydraulic_demand_ok,
            g.hydraulic_stretch_worth_a_stop,
            g.engine_ran_long_enough,
            g.pm_not_outpowered,
            g.c0_locked,
        ],
    },
]

TRIGGERS: tuple[str, ...] = tuple(t["trigger"] for t in TRANSITIONS)
assert len(set(TRIGGERS)) == len(TRIGGERS), "trigger names must be unique"


def _sources(t: dict[str, Any]) -> list[Mode]:
    s = t["source"]
    return list(s) if isinstance(s, (list, tuple)) else [s]


def declared_edges() -> list[tuple[str, Mode, Mode]]:
    """Every (trigger, source, dest) the table declares, in priority order."""
    return [(t["trigger"], s, t["dest"]) for t in TRANSITIONS for s in _sources(t)]


GuardRow = tuple[tuple[Callable[..., bool], ...], str, Mode]


def guard_table() -> dict[Mode, tuple[GuardRow, ...]]:
    """Per source state: its candidate transitions in priority order (conditions, trigger, dest)."""
    table: dict[Mode, list[GuardRow]] = {m: [] for m in Mode}
    for t in TRANSITIONS:
        for s in _sources(t):
            table[s].append((tuple(t["conditions"]), t["trigger"], t["dest"]))
    return {m: tuple(rows) for m, rows in table.items()}


class ModeModel:
    """The model object the machine drives; ``state`` is the current :class:`Mode`."""

    state: Mode


class _AfterHook:
    """Called by the machine after one declared transition fired; reports its trigger."""

    __slots__ = ("callback", "trigger")

    def __init__(self, trigger: str, callback: Callable[[str], None]) -> None:
        self.trigger = trigger
        self.callback = callback

    def __call__(self, *args: Any, **kwargs: Any) -> None:
        self.callback(self.trigger)


def build_machine(model: ModeModel, on_fired: Callable[[str], None] | None = None) -> Machine:
    """The ``transitions`` machine over ``model`` from the declared table.

    on_fired(trigger) is attached to every transition as its ``after`` callback (the hook
    transition-coverage collectors use).
    """
    spec = []
    for t in TRANSITIONS:
        d = {k: t[k] for k in ("trigger", "source", "dest", "conditions")}
        if on_fired is not None:
            d["after"] = [_AfterHook(t["trigger"], on_fired)]
        spec.append(d)
    return Machine(
        model=model,
        states=Mode,
        transitions=spec,
        initial=Mode.OFF,
        auto_transitions=False,
        send_event=False,
        ignore_invalid_triggers=False,
    )


def mermaid(
    machine: Machine | None = None, edges: Sequence[tuple[str, Any, Any]] | None = None
) -> str:
    """Mermaid ``stateDiagram-v2`` of the machine: one arrow per declared (source, dest),
    labelled with the trigger and its guards, in priority order."""
    if machine is None:
        machine = build_machine(ModeModel())
    lines = ["stateDiagram-v2", f"    [*] --> {machine.initial}"]
    for trigger in TRIGGERS:
        event = machine.events[trigger]
        for source_name, trans_list in event.transitions.items():
            for tr in trans_list:
                dest = Mode[str(tr.dest)]
                conds = " & ".join(
                    c.func.__name__ if callable(c.func) else str(c.func) for c in tr.conditions
                )
                lines.append(f"    {source_name} --> {dest.name}: {trigger} [{conds}]")
    return "\n".join(lines) + "\n"
