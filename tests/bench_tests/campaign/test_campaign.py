"""The campaign end to end: the CI subset, determinism across processes and executors, the CLI."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from bench.campaign import report
from bench.campaign.generator import TripSpec, generate_trips
from bench.campaign.run import TripOutcome, run_campaign
from bench.cli.campaign import _config, main
from bench.tuning.executors import DaskExecutor, ProcessPoolExecutor, SerialExecutor

pytestmark = pytest.mark.slow

SEED = 12
CI_TRIPS = 20


@pytest.fixture(scope="module")
def config() -> object:
    return _config("baseline", "conventional", "zk6126hg", 10.0)[0]


@pytest.fixture(scope="module")
def subset(config: object) -> tuple[list[TripSpec], list[TripOutcome]]:
    specs = generate_trips(SEED, CI_TRIPS)
    with ProcessPoolExecutor(2) as pool:
        outcomes = run_campaign(specs, config, pool)  # type: ignore[arg-type]
    return specs, outcomes


def test_ci_subset_is_deterministic_across_processes(
    config: object, subset: tuple[list[TripSpec], list[TripOutcome]]
) -> None:
    specs, pooled = subset
    assert [o.spec for o in pooled] == specs
    assert all(o.status in ("pass", "FAIL") for o in pooled), [o.error for o in pooled]
    # the three shortest trips again, in this process: the same rows to the last digit
    short = sorted(range(len(specs)), key=lambda i: specs[i].duration_s)[:3]
    here = run_campaign([specs[i] for i in short], config, SerialExecutor())  # type: ignore[arg-type]
    assert report.results_csv(here) == report.results_csv([pooled[i] for i in short])


def test_ci_subset_passes_every_property(
    subset: tuple[list[TripSpec], list[TripOutcome]],
) -> None:
    _, outcomes = subset
    failing = {o.spec.name: o.failed for o in outcomes if o.status != "pass"}
    assert not failing, failing


def test_dask_cluster_gives_the_process_pool_table(config: object) -> None:
    distributed = pytest.importorskip("dask.distributed", reason="the dask extra is not installed")
    specs = generate_trips(SEED, 3, start=9)  # 53-62 s trips
    with ProcessPoolExecutor(2) as pool:
        local = run_campaign(specs, config, pool)  # type: ignore[arg-type]
    # the scheduler's HTTP server on a free port and no dashboard: its default port 8787 may be
    # held by another run, and distributed's warning about that fails the start under
    # filterwarnings = error (as tests/bench_tests/tuning/toy_bench.py QUIET_LOCAL_CLUSTER)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=":0", scheduler_kwargs={"dashboard": False},
    ) as cluster:  # fmt: skip
        address = "dask://" + cluster.scheduler_address.removeprefix("tcp://")
        with DaskExecutor(address) as dask:
            remote = run_campaign(specs, config, dask)  # type: ignore[arg-type]
    assert report.results_csv(remote) == report.results_csv(local)
    assert report.trips_jsonl(remote) == report.trips_jsonl(local)
    assert len(report.results_csv(local).splitlines()) == 1 + 3


def _rows(path: Path) -> dict[str, dict[str, str]]:
    return {r["trip"]: r for r in csv.DictReader(io.StringIO(path.read_text()))}


def test_cli_writes_table_figure_failures_and_reproduces_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("matplotlib", reason="the plot extra is not installed")
    out = tmp_path / "c"
    argv = ["--trips", "2", "--start", "6", "--out", str(out), "--quiet", "--shrink", "1",
            "--shrink-budget", "2"]  # fmt: skip
    code = main(argv)
    printed = capsys.readouterr().out
    rows = _rows(out / "results.csv")
    assert list(rows) == ["trip-12-0006", "trip-12-0007"]
    failing = [t for t, r in rows.items() if r["status"] != "pass"]
    assert code == (1 if failing else 0)
    assert "2 trips, 2 run" in printed and "wall time" in printed
    for prop in ("faults_latched", "engine_starts_per_km", "trace_rms_kmh"):
        assert f"  {prop}: " in printed
    md = (out / "results.md").read_text()
    assert "## Worst 5 trips by each property" in md and "### distance_dev_pct" in md
    assert (out / "properties.png").stat().st_size > 10000
    info = json.loads((out / "campaign.json").read_text())
    assert info["counts"]["pass"] + info["counts"]["FAIL"] == 2 and info["cpu_time_s"] > 0
    if not failing:  # pragma: no cover - depends on the controller
        return
    trip = failing[0]
    folder = out / "failures" / trip
    assert {p.name for p in folder.iterdir()} == {"trip.json", "cycle.csv", "vehicle.toml",
                                                  "README.md"}  # fmt: skip
    readme = (folder / "README.md").read_text()
    assert f"./run hhb campaign --reproduce {folder / 'trip.json'}" in readme
    assert ".tmp-" not in readme and f"reproduce: `./run hhb campaign --reproduce {folder}" in md
    from plant.params import load_vehicle

    load_vehicle(folder / "vehicle.toml")  # a valid vehicle file
    # the reproduce command gives the campaign's figures again
    assert main(["--reproduce", str(folder / "trip.json")]) == 1
    again = capsys.readouterr().out
    for prop in rows[trip]["failed"].split(";"):
        assert f"  {prop}" in again and "FAIL" in again.split(f"  {prop}")[1].splitlines()[0]
    shrunk = out / "failures" / f"{trip}-shrunk" / "trip.json"
    if shrunk.exists():
        s = TripSpec.from_dict(json.loads(shrunk.read_text()))
        assert (
            s.duration_s
            <= TripSpec.from_dict(json.loads((folder / "trip.json").read_text())).duration_s
        )


def test_cli_bad_input_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "c"
    for argv, words in [
        (["--trips", "0"], "--trips 0"),
        (["--trips", "1", "--dt-ms", "3"], "whole multiple"),
        (["--trips", "1", "--vehicle", "nosuch"], "nosuch"),
        (["--trips", "1", "--executor", "dask://nohost"], "dask://HOST:PORT"),
        (["--reproduce", str(tmp_path / "none.json")], "cannot read"),
    ]:
        assert main([*argv, "--out", str(out), "--quiet"]) == 2, argv
        assert words in capsys.readouterr().err, argv
    assert list(tmp_path.iterdir()) == []
