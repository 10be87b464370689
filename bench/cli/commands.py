"""Bench subcommands of ``hhb``: each area's module adds its own verbs."""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from bench.cli import campaign as campaign_cli
    from bench.cli import can as can_cli
    from bench.cli import coverage as coverage_cli
    from bench.cli import fmu as fmu_cli
    from bench.cli import optimum as optimum_cli
    from bench.cli import replay as replay_cli
    from bench.cli import scenario as scenario_cli
    from bench.cli import simulate as simulate_cli
    from bench.cli import tuning as tuning_cli

    simulate_cli.add_commands(sub)  # simulate, cycles
    replay_cli.add_commands(sub)  # replay, log info
    tuning_cli.add_commands(sub)  # sweep, tune
    scenario_cli.add_commands(sub)  # scenario run, new, schema
    coverage_cli.add_commands(sub)  # coverage
    campaign_cli.add_commands(sub)  # campaign
    can_cli.add_commands(sub)  # ecu
    fmu_cli.add_commands(sub)  # fmu build
    optimum_cli.add_commands(sub)  # optimum
