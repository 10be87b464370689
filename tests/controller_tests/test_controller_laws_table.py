"""The control-law table (issue 18): one named law per mode, generated into the README by
``hhb diagram --laws``, and the README copy must equal it."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from controller import cli, control_laws
from controller.control_laws import CONTROL_LAWS, law_doc, laws_table
from controller.modes import MODE_CLUTCHES, Mode

ROOT = Path(__file__).resolve().parents[2]


def _hhb(tmp_path: Path, *argv: str) -> int:
    parser = argparse.ArgumentParser(prog="hhb")
    cli.add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["diagram", *argv])
    return int(args.handler(args))


def _readme_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return text.split(cli.LAWS_BEGIN, 1)[1].split(cli.LAWS_END, 1)[0]


def test_readme_laws_table_equals_hhb_diagram_laws(tmp_path: Path) -> None:
    out = tmp_path / "laws.md"
    assert _hhb(tmp_path, "--laws", "--out", str(out)) == 0
    assert _readme_block() == cli.laws_block(out.read_text(encoding="utf-8")), (
        "README control-law table is stale: ./run hhb diagram --laws --readme README.md"
    )


def test_every_mode_has_a_named_documented_law() -> None:
    assert set(CONTROL_LAWS) == set(Mode)
    for mode, law in CONTROL_LAWS.items():
        assert law.__name__ != "<lambda>", mode
        assert law_doc(law).strip(), f"{law.__name__} has no docstring"


def test_table_rows_follow_the_law_table_and_the_clutch_table() -> None:
    rows = [ln for ln in laws_table().splitlines()[2:]]
    assert len(rows) == len(Mode)
    for row, (mode, law) in zip(rows, CONTROL_LAWS.items(), strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == mode.name
        targets = [t.name for t in MODE_CLUTCHES[mode]]
        assert [c.split(" ")[0] for c in cells[1:4]] == targets
        assert cells[4] == f"`{law.__name__}`"
        assert cells[5] == law_doc(law).strip().splitlines()[0]


def test_table_is_generated_from_the_law_table_not_a_copy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def braking_probe(*_args: object) -> None:
        """A probe law."""

    monkeypatch.setitem(control_laws.CONTROL_LAWS, Mode.BRAKING_HIGH, braking_probe)
    assert "| BRAKING_HIGH | ON | ON | ON | `braking_probe` | A probe law. |" in laws_table()


def test_readme_option_refreshes_only_the_table(tmp_path: Path) -> None:
    md = tmp_path / "R.md"
    md.write_text(f"# top\n\n{cli.LAWS_BEGIN}\nstale\n{cli.LAWS_END}\n\nkept\n", encoding="utf-8")
    assert _hhb(tmp_path, "--laws", "--readme", str(md)) == 0
    text = md.read_text(encoding="utf-8")
    assert text.startswith("# top\n\n" + cli.LAWS_BEGIN)
    assert "stale" not in text and text.endswith(cli.LAWS_END + "\n\nkept\n")
    assert cli.laws_block(laws_table()) in text


def test_readme_option_without_markers_fails_and_leaves_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    md = tmp_path / "R.md"
    md.write_text("# no markers\n", encoding="utf-8")
    assert _hhb(tmp_path, "--laws", "--readme", str(md)) == 1
    assert md.read_text(encoding="utf-8") == "# no markers\n"
    assert "control-laws:begin" in capsys.readouterr().err
