"""Wall time of one supervisory-controller step, replaying a realistic frame sequence.

    ./run python benchmarks/controller_step.py                  # synthetic city driving
    ./run python benchmarks/controller_step.py --log run/log.csv  # frames of a bench run log

The default sequence is recorded first in closed loop with the controller and the ideal-actuator
stand-in of :mod:`controller.scenario`: repeated city stops (hydraulic launch, acceleration to
30-45 km/h, cruise, regenerative braking, standstill with the engine off), a speed profile
tracked by a proportional driver. With ``--log`` the ``sensor.*`` channels of a run-log CSV
(written by ``hhb simulate``) are replayed instead. The timed pass then replays the recorded
frames into a fresh controller, one ``step`` per frame, and prints the median, p99 and max.
Targets (issue 3, acceptance 6): median <= 15 us, p99 <= 50 us; issue 14: p99 <= 3x the median.

``--rt-priority N`` runs the timed pass under SCHED_FIFO priority N where the OS permits (as the
replay rig's real-time task does, ``bench.replay.engine``): on a machine shared with other jobs
the p99 of a 3 us step is then the controller's own spread, not the other jobs' preemptions
(0, the default: normal scheduling).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import statistics
import sys
import time
from pathlib import Path

from bench.replay.engine import _realtime_scheduler
from controller import SupervisoryController, load_calibration
from controller.scenario import IdealActuators
from controller.signals import SensorFrame

FIELDS = [f.name for f in dataclasses.fields(SensorFrame)]
KINDS = {f.name: f.type for f in dataclasses.fields(SensorFrame)}


def _profile_kmh(t_s: float) -> float:
    """A 60 s city stop cycle: 8 s stand, accelerate, cruise, brake, stand."""
    t = t_s % 60.0
    top = 30.0 if int(t_s // 60.0) % 2 == 0 else 45.0
    if t < 8.0:
        return 0.0
    if t < 23.0:
        return top * (t - 8.0) / 15.0
    if t < 40.0:
        return top
    if t < 52.0:
        return top * (52.0 - t) / 12.0
    return 0.0


def synthetic_frames(calibration: str, seconds: float) -> list[SensorFrame]:
    cal = load_calibration(calibration)
    ctl = SupervisoryController(cal)
    act = IdealActuators(ctl.cal)
    dt = cal.timing.period_s
    frames = []
    v = 0.0
    p = 250e5
    inputs: dict[str, object] = {"key_on": True}
    for k in range(round(seconds / dt)):
        target = _profile_kmh(k * dt) / 3.6
        err = target - v
        accel = min(1.0, max(0.0, 0.4 * err + (0.15 if target > 0.5 else 0.0)))
        brake = min(1.0, max(0.0, -0.3 * err)) if target < v - 0.05 else 0.0
        # crude longitudinal response and accumulator use, enough to move through the modes
        v = max(0.0, v + (1.2 * accel - 1.5 * brake - 0.05) * dt) if target > 0.0 or v > 0 else 0.0
        p = min(330e5, max(150e5, p + (40e5 * brake - 25e5 * accel) * dt))
        inputs.update(
            accel_pedal=accel if brake == 0.0 else 0.0,
            brake_pedal=brake,
            vehicle_speed_mps=v,
            accumulator_pressure_pa=p,
        )
        frame = act.frame(inputs)
        cmd, diag = ctl.step(frame)
        act.answer(cmd, diag)
        frames.append(frame)
    return frames


def log_frames(path: Path) -> list[SensorFrame]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = csv.reader(line for line in fh if not line.startswith("#"))
        header = next(rows)
        idx = {name: header.index(f"sensor.{name}") for name in FIELDS}
        frames = []
        for row in rows:
            values = {}
            for name in FIELDS:
                x = float(row[idx[name]])
                kind = KINDS[name]
                values[name] = (
                    bool(x) if kind in (bool, "bool") else (int(x) if kind in (int, "int") else x)
                )
            frames.append(SensorFrame(**values))  # type: ignore[arg-type]
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calibration", default="baseline", help="name or TOML path")
    parser.add_argument("--log", type=Path, help="replay the sensor channels of a run-log CSV")
    parser.add_argument("--seconds", type=float, default=600.0, help="synthetic sequence length")
    parser.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="replay the sequence this often (more than once: also the fastest pass per frame)",
    )
    parser.add_argument(
        "--rt-priority", type=int, default=0, help="SCHED_FIFO priority of the timed pass (0: off)"
    )
    args = parser.parse_args(argv)
    frames = log_frames(args.log) if args.log else synthetic_frames(args.calibration, args.seconds)
    source = str(args.log) if args.log else f"synthetic city driving, {args.seconds:g} s"
    cal = load_calibration(args.calibration)
    ctl = SupervisoryController(cal)
    step = ctl.step
    clock = time.perf_counter_ns
    times: list[int] = []
    modes: set[int] = set()
    gc.collect()
    restore, scheduler = _realtime_scheduler(args.rt_priority)
    try:
        for _ in range(args.repeat):
            ctl.reset()
            for frame in frames:
                t0 = clock()
                _, diag = step(frame)
                times.append(clock() - t0)
                modes.add(diag.mode)
    finally:
        restore()
    # After reset() every pass does the same work on frame i (the controller is deterministic),
    # so the fastest of the passes on each frame is that frame's cost with the preemption by
    # other jobs taken out: the tail of the controller's own work.
    per_frame = len(frames)
    fastest = sorted(
        min(times[k * per_frame + i] for k in range(args.repeat)) for i in range(per_frame)
    )
    times.sort()
    n = len(times)
    median = statistics.median(times) / 1000.0
    p99 = times[min(n - 1, int(0.99 * n))] / 1000.0
    worst = times[-1] / 1000.0
    print(f"controller step, {n} steps ({source}; {len(modes)} modes visited; {scheduler})")
    print(f"median {median:.2f} us")
    print(f"p99    {p99:.2f} us")
    print(f"max    {worst:.2f} us")
    ok = median <= 15.0 and p99 <= 50.0
    print(f"targets median <= 15 us, p99 <= 50 us: {'met' if ok else 'NOT met'}")
    print(f"p99 / median {p99 / median:.2f} (issue 14: <= 3)")
    if args.repeat > 1:
        own_median = statistics.median(fastest) / 1000.0
        own_p99 = fastest[min(per_frame - 1, int(0.99 * per_frame))] / 1000.0
        print(
            f"fastest of {args.repeat} passes per frame: median {own_median:.2f} us, p99 "
            f"{own_p99:.2f} us, p99 / median {own_p99 / own_median:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
