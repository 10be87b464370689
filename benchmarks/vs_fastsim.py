"""hhb's closed-loop real-time factor against FASTSim 3.1's, Manhattan at 10 ms, in one run.

    ./run python benchmarks/vs_fastsim.py --fastsim-python VENV/bin/python [--rounds 9]

hhb: ``benchmarks/closed_loop.py``'s measurement (the full loop: driver, controller, plant,
logging; the hybrid run only, no baseline, no file output), the median of ``--repeat`` runs.
FASTSim: ``../shared/tools/fastsim_anchor.py --dt 0.01 --no-history`` in the separate venv
whose python ``--fastsim-python`` names (FASTSim is not a dependency of hhb), the median of its
own ``--fastsim-runs`` runs after a warm-up.

The two alternate, FASTSim, hhb, FASTSim, hhb, ..., FASTSim, over ``--rounds`` rounds (9), and
each round's ratio compares hhb with the mean of the FASTSim measurements just before and just
after it. The ratio reported is the median of the rounds' ratios. Why many short rounds: on the
shared machines here the speed a process gets changes by up to 2x within seconds, with the load
average below 1 (FASTSim alone measured 688 and 874, or 1231 and 690, before and after one hhb
measurement). A single before/after pair then decides the ratio by chance; with one hhb run a
round (``--repeat 1``, about a second) each hhb measurement sits between its two FASTSim
references, and the median over rounds that each carry their own reference discards the rounds
a phase change split. One hhb run before the rounds warms its caches (numba's kernels, the
compiled build's imports) and is not counted. Each round's figures are printed, and the medians
of each program's real-time factors. Issue 14's target: ratio >= 0.5 (the project's goal 1.0).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MANHATTAN = SHARED / "cycles" / "manhattan.csv"
ANCHOR = SHARED / "tools" / "fastsim_anchor.py"
MASS_KG = 13900.0  # the anchor's reference figures (shared/tools/README.md)

VENV_RECIPE = """\
Create a FASTSim 3.1.0 venv outside the repository (FASTSim is not a dependency of hhb):

    FS=$(mktemp -d)
    python3 -m venv "$FS/venv" && "$FS/venv/bin/pip" install fastsim==3.1.0

then run  ./run python benchmarks/vs_fastsim.py --fastsim-python "$FS/venv/bin/python"
(details: ../shared/tools/README.md)"""


def fastsim_csv(cycle_csv: Path, out: Path) -> None:
    """The cycle as FASTSim reads it (time_seconds, speed_meters_per_second), as
    ``../shared/tools/to_fastsim_csv.sh`` writes it."""
    import csv

    with cycle_csv.open(newline="") as f, out.open("w") as w:
        w.write("time_seconds,speed_meters_per_second\n")
        for r in csv.DictReader(f):
            w.write(f"{r['time_s']},{float(r['speed_kmh']) / 3.6:.6f}\n")


def run_fastsim(python: str, cycle: Path, runs: int) -> dict[str, float]:
    cmd = [python, str(ANCHOR), "--cycle", str(cycle), "--mass-kg", str(MASS_KG)]
    cmd += ["--dt", "0.01", "--runs", str(runs), "--no-history"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"vs_fastsim: FASTSim anchor failed ({' '.join(cmd)}):\n{out.stderr}")
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1]
    res: dict[str, float] = json.loads(line)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fastsim-python", required=True, help="python of a venv with fastsim==3.1.0")
    ap.add_argument("--cycle", default=str(MANHATTAN), help="cycle CSV (time_s, speed_kmh)")
    ap.add_argument("--repeat", type=int, default=1, help="hhb runs a round; their median")
    ap.add_argument("--rounds", type=int, default=9, help="rounds; the median ratio is reported")
    ap.add_argument("--fastsim-runs", type=int, default=3, help="FASTSim runs per measurement")
    args = ap.parse_args(argv)
    py = Path(args.fastsim_python)
    if not (py.is_file() and os.access(py, os.X_OK)):
        print(f"vs_fastsim: {py} is not an executable python.\n{VENV_RECIPE}", file=sys.stderr)
        return 2
    probe = subprocess.run(
        [str(py), "-c", "import fastsim; print(fastsim.__version__)"],
        capture_output=True,
        text=True,
        check=False,
    )
    if probe.returncode != 0 or probe.stdout.strip() != "3.1.0":
        found = probe.stdout.strip() or "no fastsim"
        print(f"vs_fastsim: {py} has {found}, 3.1.0 needed.\n{VENV_RECIPE}", file=sys.stderr)
        return 2
    cycle = Path(args.cycle)
    for need in (cycle, ANCHOR):
        if not need.is_file():
            print(f"vs_fastsim: {need} absent (../shared beside the repository?)", file=sys.stderr)
            return 2

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from closed_loop import measure

    from bench import cycles

    with tempfile.TemporaryDirectory() as tmp:
        fs_cycle = Path(tmp) / cycle.name
        fastsim_csv(cycle, fs_cycle)
        hhb_cycle = cycles.resolve_cycle(str(cycle), warn=False)
        measure(hhb_cycle, 0.01, "baseline", 1)  # warm-up, not counted
        fs_runs = [run_fastsim(str(py), fs_cycle, args.fastsim_runs)]
        hhb_runs = []
        for _ in range(max(1, args.rounds)):
            hhb_runs.append(measure(hhb_cycle, 0.01, "baseline", args.repeat))
            fs_runs.append(run_fastsim(str(py), fs_cycle, args.fastsim_runs))
    fs_rtfs = [r["sim_time_to_wall_ratio"] for r in fs_runs]
    print(f"cycle             {cycle.name}, dt 10 ms")
    ratios = []
    for i, (wall, _cpu, outcome, _, walls) in enumerate(hhb_runs):
        sim_s = outcome.loop.simulated_s
        hhb_rtf = sim_s / wall
        fs_rtf = (fs_rtfs[i] + fs_rtfs[i + 1]) / 2.0
        ratios.append(hhb_rtf / fs_rtf)
        print(
            f"round {i + 1}           hhb real-time factor {hhb_rtf:.0f} (median of {len(walls)}: "
            f"{', '.join(f'{w:.2f}' for w in walls)} s wall; "
            f"{wall / outcome.loop.n_ticks * 1e6:.1f} us a tick), "
            f"FASTSim {fs_rtf:.0f} (before / after: {fs_rtfs[i]:.0f} / {fs_rtfs[i + 1]:.0f}): "
            f"ratio {ratios[-1]:.3f}"
        )
    hhb_rtfs = [o.loop.simulated_s / w for w, _c, o, _s, _w in hhb_runs]
    print(
        f"medians           hhb real-time factor {statistics.median(hhb_rtfs):.0f}, "
        f"FASTSim {statistics.median(fs_rtfs):.0f} (the ratio of the medians: "
        f"{statistics.median(hhb_rtfs) / statistics.median(fs_rtfs):.3f})"
    )
    print(f"FASTSim version   {fs_runs[0].get('fastsim_version', '?')} ({sim_s:.0f} s simulated)")
    ratio = statistics.median(ratios)
    print(
        f"ratio             {ratio:.3f}  (median of {len(ratios)} rounds, hhb / FASTSim; "
        "target >= 0.5, goal 1.0)"
    )
    print(f"machine load      {os.getloadavg()[0]:.2f} (1-min average, {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
