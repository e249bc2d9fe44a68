"""The full stack in real time: what share of the plant's states the controller answers.

    source scripts/env.sh
    python benchmarks/full_stack.py [--config config/panda.yaml] [--law rbfntsmstw]
        [--runs 3] [--out DIR]
    python benchmarks/full_stack.py --lockstep [--config config/paper_2dof_stable.yaml]
    python benchmarks/full_stack.py --bag DIR/rbfntsmstw/bag     # an existing wall-clock bag
    python benchmarks/full_stack.py --thread-priority 0     # every node ordinary scheduling

Wall clock (default): runs ``rbfntsm-run --mode wallclock`` (plant, controller,
reference and recorder, each a process, on this machine's cores) ``--runs`` times and
reads each bag: of the joint states the plant published inside the trajectory's
window (its start for the run's duration, as ``rbfntsm-report`` cuts it), how many the
controller answered (a ``~/law_state``, its one-per-step record, with that stamp), and
the plant's period (the differences of those states' stamps: median, p99, max). Goals
at 1 kHz: >= 99.9 % answered, period p99 <= 1.5 ms.

``--lockstep``: runs ``rbfntsm-run`` in lockstep mode ``--runs`` times and prints the
wall time of the closed loop (its first step to its last, as rbfntsm-run's monitor saw
the controller states) and the real-time factor, and the time from the plant's launch
(its Python start-up, a few seconds on a busy machine, included). Goal on the 10 s
paper run: the loop >= 10x real time.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def answered(bag: Path, duration: float) -> dict[str, float]:
    """Share of the window's joint states answered, and the plant's period, from a bag."""
    from rbfntsm_controller.analysis.bag_runs import trajectory_windows
    from rbfntsm_controller.bags.reader import read_bag
    from rbfntsm_controller.conversions import stamp_to_ns
    from rbfntsm_controller.names import CONTROLLER_LAW_STATE_TOPIC, JOINT_STATES_TOPIC

    windows = trajectory_windows(bag)
    if not windows:
        raise SystemExit(f"{bag}: no accepted trajectory")
    start = windows[-1].start_ns
    end = start + round(duration * 1e9)
    states, answers = [], set()
    for topic, _, msg in read_bag(bag, [JOINT_STATES_TOPIC, CONTROLLER_LAW_STATE_TOPIC]):
        stamp = stamp_to_ns(msg.header.stamp)
        if topic == JOINT_STATES_TOPIC:
            states.append(stamp)
        else:
            answers.add(stamp)
    stamps = np.array(sorted(states), dtype=np.int64)
    window = stamps[(stamps >= start) & (stamps < end)]
    hit = sum(1 for stamp in window.tolist() if stamp in answers)
    periods = np.diff(window) * 1e-6
    return {"states": len(window), "answered": hit, "share": hit / max(1, len(window)),
            "median_ms": float(np.median(periods)), "p99_ms": float(np.percentile(periods, 99)),
            "max_ms": float(periods.max()), "late": int((periods > 1.5 * np.median(periods)).sum())}


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} (1 / 5 min), {os.cpu_count()} cores"


def with_thread_priority(config: Path, priority: int, out: Path) -> Path:
    """A copy of ``config`` in ``out`` whose controller and plant run at ``priority``
    and the recorder at 4/5 of it (below them, as by default: 50 and 40; 0: all ordinary).
    """
    import yaml

    from rbfntsm_controller.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE

    document = yaml.safe_load(config.read_text())
    for node in (CONTROLLER_NODE, PLANT_NODE):
        document[node]["ros__parameters"]["thread_priority"] = priority
    document[RECORDER_NODE] = {"ros__parameters": {"thread_priority": priority * 4 // 5}}
    out.mkdir(parents=True, exist_ok=True)
    copy = out / f"{config.stem}_thread_priority_{priority}.yaml"
    copy.write_text(yaml.safe_dump(document, sort_keys=False))
    return copy


def run(config: Path, law: str, mode: str, out: Path) -> str:
    command = ["rbfntsm-run", "--config", str(config), "--law", law, "--mode", mode,
               "--out", str(out)]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({result.returncode}):\n"
                         f"{result.stderr[-3000:]}")
    return result.stderr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", type=Path)
    parser.add_argument("--law", default="rbfntsmstw")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--lockstep", action="store_true")
    parser.add_argument("--bag", type=Path, help="evaluate this wall-clock bag only")
    parser.add_argument("--duration", type=float, help="the window, s (default: the config's "
                        "trajectory)")
    parser.add_argument("--thread-priority", type=int,
                        help="the controller's and the plant's thread_priority (SCHED_FIFO; "
                             "by default the nodes' own, 50 as ros2_control's, and the "
                             "recorder's 40), the recorder's 4/5 of it; 0: ordinary "
                             "scheduling for all")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "arm_sim"))
    from arm_sim.experiment import load_experiment

    config = args.config or REPO / "config" / ("paper_2dof_stable.yaml" if args.lockstep
                                               else "panda.yaml")
    experiment = load_experiment(config)
    duration = args.duration or experiment.trajectory.points[-1].time
    if args.bag:
        figures = answered(args.bag, duration)
        print(f"{args.bag}: {figures}")
        return 0
    out = args.out or Path(tempfile.mkdtemp(prefix="full_stack_"))
    if args.thread_priority is not None:
        config = with_thread_priority(config, args.thread_priority, out)
    mode = "lockstep" if args.lockstep else "wallclock"
    rate = experiment.plant["rate"]
    print(f"{mode}, {config.name}, law {args.law}, {rate:g} Hz, {duration:g} s; {load()}")
    rows = []
    for k in range(args.runs):
        log = run(config, args.law, mode, out / f"run{k}")
        if args.lockstep:
            match = re.search(r"(\d+) steps \(([\d.]+) s simulated\) in ([\d.]+) s from plant "
                              r"start \(([\d.]+) s from the first step to the last\)", log)
            if not match:
                raise SystemExit(f"no step line in rbfntsm-run's log:\n{log[-2000:]}")
            steps, simulated = int(match[1]), float(match[2])
            whole, loop = float(match[3]), float(match[4])
            rows.append(loop)
            print(f"run {k}: {steps} steps, {simulated:g} s simulated: the loop {loop:.2f} s "
                  f"({simulated / loop:.1f}x real time), {whole:.2f} s with the plant's "
                  f"start-up ({simulated / whole:.1f}x); {load()}")
        else:
            figures = answered(out / f"run{k}" / args.law / "bag", duration)
            rows.append(figures["share"])
            print(f"run {k}: {figures['answered']} of {figures['states']} states answered "
                  f"({100 * figures['share']:.2f} %), plant period median "
                  f"{figures['median_ms']:.3f} ms, p99 {figures['p99_ms']:.3f} ms, max "
                  f"{figures['max_ms']:.2f} ms, {figures['late']} late ticks (> 1.5 median); "
                  f"{load()}")
    if args.lockstep:
        print(f"median {np.median(rows):.2f} s: {duration / np.median(rows):.1f}x real time "
              "(goal >= 10x)")
    else:
        print(f"median answered {100 * np.median(rows):.2f} % (goal >= 99.9 %); bags in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
