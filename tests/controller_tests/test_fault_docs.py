"""Issue 12, acceptance 6: docs/faults.md tables every fault code of controller/faults.py, and
every test it names exists."""

from __future__ import annotations

import re
from pathlib import Path

from controller.modes import Fault

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "faults.md"
COLUMNS = ("fault", "detection", "debounce", "reaction", "recovery", "latch condition", "tests")


def _rows() -> dict[str, list[str]]:
    rows: dict[str, list[str]] = {}
    header = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            assert tuple(header) == COLUMNS, header
            continue
        if set("".join(cells)) <= set("-: "):
            continue
        rows[cells[0]] = cells
    return rows


def test_every_fault_code_has_a_row_with_every_column_filled() -> None:
    rows = _rows()
    codes = [f.name for f in Fault if f]
    assert sorted(rows) == sorted(codes), set(rows) ^ set(codes)
    for name, cells in rows.items():
        assert len(cells) == len(COLUMNS) and all(cells), name


def test_every_test_the_table_names_exists() -> None:
    for name, cells in _rows().items():
        named = re.findall(r"`([\w/]+\.py)::(\w+)`", cells[-1])
        assert named, f"{name}: no test named"
        for path, test in named:
            source = (ROOT / "tests" / path).read_text(encoding="utf-8")
            assert re.search(rf"def {test}\(", source), f"{name}: {path}::{test} not found"
