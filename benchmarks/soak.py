"""Soak: the whole stack at 1 kHz for a set time; memory, answers, callback time, losses.

    source scripts/env.sh
    python benchmarks/soak.py --duration 3600 --out /tmp/soak        # the hour in docs
    python benchmarks/soak.py --duration 60 --json                    # what tests/test_soak.py runs
    python benchmarks/soak.py --duration 600 --storage sqlite3

Starts, as ``ros2 run`` would and each in its own process, ``plant_node`` (the Panda of
``config/panda.yaml``, wall clock at 1 kHz), ``controller_node`` (the same file),
``recorder_node`` (every default topic) and, in this process, a reference that sends
the Panda demo trajectory (``config/trajectories/panda_demo.yaml``, 4 s, rest to rest)
every ``--period`` s, and a witness that takes the header stamp of every
``/joint_states`` and ``~/law_state`` message (raw, no deserialisation; the law
state is the controller's one-per-step record, the controller state comes at
``state_publish_rate``).

Prints and (``--out``) writes as ``soak.json``:

* RSS of each node at the start (after ``--warmup`` s) and at the end, and its
  growth; every ``--sample`` s a line in ``rss.csv``;
* states answered: the controller's control steps against the joint states the
  witness saw, and the controller's max joint state -> command time (its log);
* the bag's size, and the messages it lost: witness stamps within the bag's span
  that the bag lacks (joint states, controller states), and commands the controller
  published (its steps plus the final zero) that the bag lacks;
* crashes: a node that exited before the stop, or with a non-zero code.

Exit status: 0 when the checks hold (``--max-rss-growth-mb`` per node, 0 lost, 0
crashes), 1 otherwise. Rates are figures, never checks: a busy machine answers fewer
states, and that is reported, not failed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import threading
import time
from array import array
from pathlib import Path
from typing import Any, NamedTuple

import rclpy
from rbfntsm_msgs.msg import LawState
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from arm_sim.node_processes import NodeProcess
from arm_sim.ros_experiment import DomainLease
from rbfntsm_controller.bags import bag_info
from rbfntsm_controller.names import (
    COMMAND_TOPIC,
    CONTROLLER_INTAKE_NODE,
    CONTROLLER_LAW_STATE_TOPIC,
    CONTROLLER_TRAJECTORY_TOPIC,
    JOINT_STATES_TOPIC,
    RECORDER_NODE,
)
from rbfntsm_controller.nodes.trajectory_messages import trajectory_to_msg
from rbfntsm_controller.trajectory_file import load_trajectory_file

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "panda.yaml"
TRAJECTORY = REPO / "config" / "trajectories" / "panda_demo.yaml"
STEPS_LINE = re.compile(r"(\d+) control steps, joint state -> command mean (\d+) us, "
                        r"max (\d+) us")
STARTUP_TIMEOUT = 60.0
WITNESS_DEPTH = 1000


def rss_kib(pid: int) -> int | None:
    """Resident set size of a process, KiB (None once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a CDR message that starts with a std_msgs/Header."""
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nanosec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nanosec


class Witness:
    """This process's node: the reference sender and the stamp collector."""

    def __init__(self, domain_id: int, period: float) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("soak_witness", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        reliable = QoSProfile(depth=WITNESS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.stamps: dict[str, array[int]] = {JOINT_STATES_TOPIC: array("q"),
                                              CONTROLLER_LAW_STATE_TOPIC: array("q")}
        for topic, cls in ((JOINT_STATES_TOPIC, JointState),
                           (CONTROLLER_LAW_STATE_TOPIC, LawState)):
            self.node.create_subscription(cls, topic, self._collector(topic), reliable, raw=True)
        self.trajectory = trajectory_to_msg(load_trajectory_file(TRAJECTORY), 0)
        self.publisher = self.node.create_publisher(
            JointTrajectoryMsg, CONTROLLER_TRAJECTORY_TOPIC,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.sent = 0
        self._period = period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _collector(self, topic: str) -> Any:
        stamps = self.stamps[topic]
        return lambda data: stamps.append(header_stamp_ns(data))

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def controller_listens(self) -> bool:
        """The controller's trajectory subscription (its intake's) matched, not only the
        recorder's.
        """
        infos = self.node.get_subscriptions_info_by_topic(CONTROLLER_TRAJECTORY_TOPIC)
        return (any(info.node_name == CONTROLLER_INTAKE_NODE for info in infos)
                and self.publisher.get_subscription_count() >= len(infos))

    def recorder_listens(self) -> bool:
        """The recorder subscribes the joint states (and so the plant may start)."""
        infos = self.node.get_subscriptions_info_by_topic(JOINT_STATES_TOPIC)
        return any(info.node_name == RECORDER_NODE for info in infos)

    def send_reference(self) -> None:
        self.publisher.publish(self.trajectory)
        self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait_until(predicate: Any, timeout: float, what: str, nodes: list[NodeProcess]) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        for node in nodes:
            if not node.running():
                raise RuntimeError(f"{node.name} exited during start-up:\n{node.tail()}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)


class StampLoss(NamedTuple):
    """A stamped topic: what the witness saw against what the bag holds."""

    lost: int
    """Witness stamps within the bag's span that the bag lacks."""
    before_match: int
    """Witness stamps before the bag's first: published before the recorder's
    subscription matched the publisher (DDS discovery), as with ``ros2 bag record``."""
    after_end: int
    witness_missed: int
    """Bag stamps the witness lacks (the witness lagged, not the recorder)."""


def lost_stamps(witnessed: array[int], recorded: list[int]) -> StampLoss:
    """Compare the witness's stamps of a topic with the bag's."""
    if not recorded:
        return StampLoss(len(witnessed), 0, 0, 0)
    first, last = min(recorded), max(recorded)
    seen = {s for s in witnessed if first <= s <= last}
    kept = set(recorded)
    return StampLoss(len(seen - kept), sum(1 for s in witnessed if s < first),
                     sum(1 for s in witnessed if s > last), len(kept - seen))


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The soak run as ``args`` say; its figures."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        raise RuntimeError(f"{bag} exists; give a new --out")
    lease = DomainLease(set())
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    params = ["--ros-args", "--params-file", str(args.config)]
    logs = out / "logs"
    witness = Witness(lease.domain_id, args.period)
    nodes: dict[str, NodeProcess] = {}
    try:
        nodes["recorder"] = NodeProcess(
            "recorder", "rbfntsm_controller", "recorder_node",
            ["--ros-args", "-p", f"output:={bag}", "-p", f"storage:={args.storage}"],
            logs / "recorder.log", env)
        nodes["controller"] = NodeProcess("controller", "rbfntsm_controller", "controller_node",
                                          params, logs / "controller.log", env)
        wait_until(lambda: witness.controller_listens() and witness.recorder_listens(),
                   STARTUP_TIMEOUT, "the controller and the recorder", list(nodes.values()))
        nodes["plant"] = NodeProcess("plant", "arm_sim", "plant_node", params,
                                     logs / "plant.log", env)
        wait_until(lambda: len(witness.stamps[JOINT_STATES_TOPIC]) > 0, STARTUP_TIMEOUT,
                   "joint states", list(nodes.values()))
        started = time.monotonic()
        next_reference = started
        rss_start: dict[str, int | None] = {}
        rss_end: dict[str, int | None] = {}
        crashed: dict[str, int] = {}
        next_sample = started + args.warmup
        with (out / "rss.csv").open("w") as csv:
            csv.write("elapsed_s," + ",".join(f"{name}_kib" for name in nodes) + "\n")
            while (now := time.monotonic()) < started + args.duration:
                if now >= next_reference:
                    witness.send_reference()
                    next_reference += args.period
                if now >= next_sample:
                    sample = {name: rss_kib(node.process.pid) for name, node in nodes.items()}
                    if not rss_start:
                        rss_start = sample
                    csv.write(f"{now - started:.0f}," + ",".join(
                        str(v) for v in sample.values()) + "\n")
                    csv.flush()
                    next_sample += args.sample
                for name, node in nodes.items():
                    if not node.running() and name not in crashed:
                        crashed[name] = node.returncode or 0
                time.sleep(0.05)
        rss_end = {name: rss_kib(node.process.pid) for name, node in nodes.items()}
        if not rss_start:
            rss_start = rss_end
        # plant first (its last states acknowledged), controller (zero effort), recorder
        codes = {name: nodes[name].stop(timeout=30.0)
                 for name in ("plant", "controller", "recorder")}
    finally:
        for node in nodes.values():
            node.stop(timeout=10.0)
        witness.close()
        lease.release()
    return figures(args, bag, logs, witness, rss_start, rss_end, crashed, codes)


def figures(args: argparse.Namespace, bag: Path, logs: Path, witness: Witness,
            rss_start: dict[str, int | None], rss_end: dict[str, int | None],
            crashed: dict[str, int], codes: dict[str, int]) -> dict[str, Any]:
    """The run's figures from its logs, its bag and the witness."""
    from rbfntsm_controller.bags import read_bag_raw

    controller_log = (logs / "controller.log").read_text(errors="replace")
    steps = STEPS_LINE.search(controller_log)
    control_steps = int(steps.group(1)) if steps else 0
    info = bag_info(bag)
    recorded: dict[str, list[int]] = {JOINT_STATES_TOPIC: [], CONTROLLER_LAW_STATE_TOPIC: []}
    for message in read_bag_raw(bag, list(recorded)):
        recorded[message.topic].append(header_stamp_ns(message.data))
    lost = {}
    for topic, stamps in recorded.items():
        loss = lost_stamps(witness.stamps[topic], stamps)
        lost[topic] = {**loss._asdict(), "recorded": len(stamps),
                       "witnessed": len(witness.stamps[topic])}
    commands = info.counts.get(COMMAND_TOPIC, 0)
    # the controller's steps, plus its final zero effort
    lost[COMMAND_TOPIC] = {"lost": max(0, control_steps + 1 - commands), "recorded": commands,
                           "published": control_steps + 1}
    growth = {name: (None if rss_end.get(name) is None or rss_start.get(name) is None
                     else (rss_end[name] or 0) - (rss_start[name] or 0)) for name in rss_start}
    bag_bytes = sum(f.stat().st_size for f in bag.rglob("*") if f.is_file())
    states = len(witness.stamps[JOINT_STATES_TOPIC])
    result: dict[str, Any] = {
        "duration_s": args.duration, "storage": args.storage, "config": str(args.config),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "platform": platform.platform(),
                    "load_average_at_end": os.getloadavg()},
        "references_sent": witness.sent,
        "rss_kib_start": rss_start, "rss_kib_end": rss_end, "rss_growth_kib": growth,
        "joint_states_witnessed": states, "control_steps": control_steps,
        "states_answered": control_steps / states if states else 0.0,
        "max_callback_us": int(steps.group(3)) if steps else None,
        "mean_callback_us": int(steps.group(2)) if steps else None,
        "bag_bytes": bag_bytes, "bag_messages": info.message_count,
        "bag_not_closed": info.recovery is not None,
        "lost": lost, "messages_lost": sum(v["lost"] for v in lost.values()),
        "crashes": crashed, "exit_codes": codes,
    }
    limit = args.max_rss_growth_mb * 1024
    result["checks"] = {
        "rss_growth": all(g is not None and g < limit for g in growth.values()),
        "no_loss": result["messages_lost"] == 0,
        "no_crash": not crashed and all(code == 0 for code in codes.values()),
        "bag_closed": not result["bag_not_closed"],
    }
    return result


def print_figures(result: dict[str, Any]) -> None:
    load = ", ".join(f"{x:.2f}" for x in result["machine"]["load_average_at_end"])
    print(f"soak: {result['duration_s']:.0f} s, {result['storage']}, {result['config']}; "
          f"load average at the end {load}")
    for name, start in result["rss_kib_start"].items():
        end, growth = result["rss_kib_end"].get(name), result["rss_growth_kib"].get(name)
        print(f"  RSS {name:<10} start {start} KiB, end {end} KiB, growth {growth} KiB")
    print(f"  states answered: {result['control_steps']} control steps / "
          f"{result['joint_states_witnessed']} joint states = {result['states_answered']:.4f}; "
          f"callback mean {result['mean_callback_us']} us, max {result['max_callback_us']} us")
    print(f"  bag: {result['bag_bytes'] / 2**20:.1f} MiB, {result['bag_messages']} messages; "
          f"lost {result['messages_lost']}: " + ", ".join(
              f"{topic} {v['lost']}" for topic, v in result["lost"].items()))
    for topic, v in result["lost"].items():
        if "before_match" in v:
            print(f"    {topic}: {v['recorded']} recorded, {v['witnessed']} witnessed; "
                  f"{v['before_match']} before the recorder matched, {v['after_end']} after "
                  f"its last, {v['witness_missed']} the witness missed")
    print(f"  crashes: {result['crashes'] or 'none'}; exit codes {result['exit_codes']}")
    print("  checks: " + ", ".join(f"{k} {'ok' if v else 'FAILED'}"
                                   for k, v in result["checks"].items()))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s of steady run")
    parser.add_argument("--out", default="results/soak", help="directory for the bag and logs")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--config", type=Path, default=CONFIG)
    parser.add_argument("--period", type=float, default=5.0,
                        help="s between two sends of the 4 s demo trajectory")
    parser.add_argument("--warmup", type=float, default=10.0,
                        help="s after the first joint state before the start RSS is taken")
    parser.add_argument("--sample", type=float, default=60.0, help="s between RSS samples")
    parser.add_argument("--max-rss-growth-mb", type=float, default=5.0,
                        help="largest RSS growth per node that passes, MiB")
    parser.add_argument("--json", action="store_true", help="print the JSON document too")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    result = run(args)
    (Path(args.out) / "soak.json").write_text(json.dumps(result, indent=1))
    print_figures(result)
    if args.json:
        print(json.dumps(result))
    return 0 if all(result["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
