"""Shared helpers for the plant tests: parameter variants and scripted runs."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from plant import Plant, PlantInputs, VehicleParams
from plant.params import load_vehicle_data, vehicle_from_data

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED = REPO_ROOT.parent / "shared"


def vehicle_with(overrides: dict[str, dict[str, Any]] | None = None) -> VehicleParams:
    """The default vehicle with section-wise overrides, e.g. ``{"accumulator": {"...": 1}}``."""
    _, data = load_vehicle_data()
    data = copy.deepcopy(data)
    for section, values in (overrides or {}).items():
        node = data
        for part in section.split("."):
            node = node.setdefault(part, {})
        node.update(values)
    return vehicle_from_data(data, "<test overrides>")


def run(
    plant: Plant,
    inputs: PlantInputs,
    seconds: float,
    dt: float = 0.01,
    probe: Any = None,
) -> Any:
    """Step ``plant`` for ``seconds`` with ``inputs`` held; ``probe(plant, m)`` after each step."""
    m = None
    for _ in range(round(seconds / dt)):
        m = plant.step(inputs, dt)
        if probe is not None:
            probe(plant, m)
    return m


CAT_DIR = SHARED / "components"
CAT_WOT = CAT_DIR / "engine_cat3126e_7.2L_205kW_wot.csv"
CAT_FUEL = CAT_DIR / "engine_cat3126e_7.2L_205kW_fuel_map_gps.csv"


def cat_map_vehicle_file(tmp_path: Path) -> Path:
    """The default vehicle's parameter file with the Cat 3126E map engine (in ../shared)."""
    text = (REPO_ROOT / "plant" / "params" / "zk6126hg.toml").read_text(encoding="utf-8")
    text = text.replace(
        'model = "parametric"',
        f'model = "map"\nmap_wot_csv = "{CAT_WOT}"\nmap_fuel_csv = "{CAT_FUEL}"',
    )
    path = tmp_path / "cat_bus.toml"
    path.write_text(text, encoding="utf-8")
    return path
