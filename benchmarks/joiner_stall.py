"""Does a process joining the graph stall the control loop? Plant and controller running,
new subscriber processes started one after another.

    source scripts/env.sh
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET   # LOCALHOST: rmw picks the transports
    python benchmarks/joiner_stall.py [--joiners 8] [--hogs 1] [--rate 1000]
        [--thread-priority 50] [--config config/paper_2dof_stable.yaml]
    FASTDDS_BUILTIN_TRANSPORTS=DEFAULT python benchmarks/joiner_stall.py  # shared memory

Starts ``plant_node`` (wall clock, at ``--rate``) and ``controller_node`` (holding the
measured position), each a process, in a ROS_DOMAIN_ID of their own. This process
watches: it subscribes to ``/joint_states`` and the controller's ``~/law_state`` and
keeps their stamps (the plant stamps each state with its wall clock at the tick, the
controller its answer with the state's stamp), so the gaps are the plant's and the
controller's, not this process's. Then ``--joiners`` times, one after another, a new
Python process joins the graph the way ``ros2 topic echo /joint_states`` would
(rclpy.init, subscribe, take 20 states, exit), while ``--hogs`` CPU-bound processes
load the machine. Prints, for the quiet lead-in and for the joiners' phase, the largest
gap between two joint states and between two answered states, and how many gaps
exceeded 100 ms.

What it shows (docs/benchmarks.md): with Fast DDS's shared-memory transport the plant's
tick and the controller's step stall for 333 ms now and then as processes join
(:mod:`rbfntsm_controller.nodes.middleware` says why); over UDP, the two nodes' default
outside LOCALHOST discovery, they do not. ``FASTDDS_BUILTIN_TRANSPORTS`` set here reaches
every process (plant, controller, joiners).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
JOINER = """
import sys, rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
rclpy.init()
node = Node("joiner_%d")
seen = []
node.create_subscription(JointState, "/joint_states", seen.append, 10)
while len(seen) < 20 and rclpy.ok():
    rclpy.spin_once(node, timeout_sec=1.0)
node.destroy_node()
rclpy.shutdown()
"""
HOG = "while True: pass"


class Watcher:
    """The stamps of the plant's joint states and of the states the controller answered
    (its ``~/law_state``, one per step, stamped with the state's stamp): their gaps are
    the plant's and the controller's, whenever this process gets to read them.
    """

    def __init__(self) -> None:
        import rclpy
        from rbfntsm_msgs.msg import LawState
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from rbfntsm_controller.conversions import stamp_to_ns
        from rbfntsm_controller.names import CONTROLLER_LAW_STATE_TOPIC, JOINT_STATES_TOPIC

        rclpy.init()
        self.node = Node("joiner_stall_watcher")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.states: list[int] = []
        self.commands: list[int] = []
        self.node.create_subscription(
            JointState, JOINT_STATES_TOPIC,
            lambda msg: self.states.append(stamp_to_ns(msg.header.stamp)), qos)
        self.node.create_subscription(
            LawState, CONTROLLER_LAW_STATE_TOPIC,
            lambda msg: self.commands.append(stamp_to_ns(msg.header.stamp)), qos)
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def gaps(stamps: list[int], start: int, end: int) -> tuple[float, int]:
    """Largest gap (ms) between the stamps in [start, end) and how many exceed 100 ms."""
    window = np.array(sorted(t for t in stamps if start <= t < end), dtype=np.int64)
    if window.size < 2:
        return float("nan"), 0
    differences = np.diff(window) * 1e-6
    return float(differences.max()), int((differences > 100.0).sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--joiners", type=int, default=8)
    parser.add_argument("--hogs", type=int, default=1, help="CPU-bound processes alongside")
    parser.add_argument("--rate", type=float, default=1000.0, help="the plant's rate, Hz")
    parser.add_argument("--thread-priority", type=int, default=50,
                        help="the controller's and the plant's thread_priority (50: their "
                             "default; 0: ordinary scheduling)")
    parser.add_argument("--config", type=Path,
                        default=REPO / "config" / "paper_2dof_stable.yaml")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "arm_sim"))
    from arm_sim.node_processes import resolve_executable
    from arm_sim.ros_experiment import DomainLease

    lease = DomainLease(set())
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    logs = Path(tempfile.mkdtemp(prefix="joiner_stall_"))
    priority = ["-p", f"thread_priority:={args.thread_priority}"]
    commands = {
        "plant": [str(resolve_executable("arm_sim", "plant_node")), "--ros-args",
                  "--params-file", str(args.config), "-p", f"rate:={args.rate}",
                  "-p", "wait_for_subscribers:=2", *priority],
        "controller": [str(resolve_executable("rbfntsm_controller", "controller_node")),
                       "--ros-args", "--params-file", str(args.config), *priority],
    }
    transport = os.environ.get("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT (shared memory + UDP)")
    print(f"{args.config.name}, plant at {args.rate:g} Hz, thread_priority "
          f"{args.thread_priority}, Fast DDS transports {transport}, {args.hogs} CPU hog(s), "
          f"{args.joiners} joiners; load average {os.getloadavg()[0]:.2f}; logs in {logs}")
    processes: list[subprocess.Popen] = []
    watcher = None
    try:
        for name, command in commands.items():
            processes.append(subprocess.Popen(command, stdout=open(logs / f"{name}.log", "wb"),
                                              stderr=subprocess.STDOUT))
        watcher = Watcher()
        deadline = time.monotonic() + 60.0
        while len(watcher.commands) < 100:
            if time.monotonic() > deadline:
                raise SystemExit("joiner_stall: no command within 60 s (see the logs)")
            watcher.spin_for(0.1)
        processes += [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(args.hogs)]
        quiet_start = time.time_ns()
        watcher.spin_for(3.0)
        joiners_start = time.time_ns()
        for k in range(args.joiners):
            joiner = subprocess.Popen([sys.executable, "-c", JOINER % k])
            while joiner.poll() is None:
                watcher.spin_for(0.1)
            print(f"joiner {k + 1}/{args.joiners} done (exit {joiner.returncode})", flush=True)
        watcher.spin_for(1.0)
        end = time.time_ns()
        for phase, (start, stop) in {"quiet": (quiet_start, joiners_start),
                                     "joiners": (joiners_start, end)}.items():
            state_gap, state_stalls = gaps(watcher.states, start, stop)
            command_gap, command_stalls = gaps(watcher.commands, start, stop)
            print(f"{phase:8s} largest gap: joint states {state_gap:7.1f} ms, answered "
                  f"{command_gap:7.1f} ms; gaps > 100 ms: {state_stalls} / {command_stalls}")
    finally:
        if watcher is not None:
            watcher.close()
        for process in processes:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
        lease.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
