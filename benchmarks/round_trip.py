"""The ROS 2 round trip: a bare rclpy PD node against ``controller_node``, same run.

    source scripts/env.sh
    python benchmarks/round_trip.py [--steps 3000] [--rounds 3] [--config FILE] [--law LAW]
        [--thread-priority 50]

A lockstep ping-pong: this process publishes one ``sensor_msgs/JointState`` on
``/joint_states``, waits for the ``std_msgs/Float64MultiArray`` on
``/effort_controller/commands`` that answers it, and repeats. The answerer is, in
turn, a bare rclpy node (``--serve-bare``: subscribe, a PD in Python floats, publish,
the controller's QoS, an EventsExecutor: the floor of what rclpy costs) and
``controller_node`` (the config's law) and, with ``--before``, ``controller_node`` as it
was before issue 11 (``--serve-before``: the law's unfused step, the per-step messages
published as objects). Each answerer is a process of its own in a
ROS_DOMAIN_ID of its own; the two are measured in alternating blocks of
``steps / rounds`` steps (A B A B ...) so that a neighbour's load falls on both.
Both answerers schedule their loop and middleware threads alike: ``SCHED_FIFO`` at
``--thread-priority`` (the controller's ``thread_priority``, 50 by default as
ros2_control's; 0: ordinary scheduling).

Prints the median, p90, p99 and max of each, in us, the CPU time the answerer's
process used per round trip (user + system, all its threads: a figure a busy machine
disturbs less than the latencies), the ratio of the medians (goal:
controller <= 1.3x the bare node, p99 <= 1 ms) and the controller's own
receipt-to-command time (its shutdown log line).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = REPO / "config" / "paper_2dof_stable.yaml"
JOINT_STATES = "/joint_states"
COMMANDS = "/effort_controller/commands"


def qos():
    """The controller's QoS: joint states depth 1 reliable, commands depth 1000 reliable."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return (QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))


def serve_before(arguments: list[str]) -> int:
    """``controller_node`` as it was before issue 11, for an A/B in one run: the law's
    unfused step, the per-step messages published as objects (rclpy serialises them).
    """
    from rbfntsm_controller.laws.rbfntsmstw import Rbfntsmstw
    from rbfntsm_controller.nodes import control_loop, controller_messages, controller_node

    prepare = Rbfntsmstw._prepare_fused_step

    def unfused(self) -> None:
        prepare(self)
        self._fused = False

    Rbfntsmstw._prepare_fused_step = unfused  # type: ignore[method-assign]
    messages = controller_messages.ControllerStateMessages

    class ObjectMessages(messages):  # type: ignore[misc, valid-type]
        def command_cdr(self, effort):
            from std_msgs.msg import Float64MultiArray
            return Float64MultiArray(data=controller_messages.doubles(effort))

        @property
        def state_cdr(self):
            self.fill_messages()
            return self.state

        @property
        def law_state_cdr(self):
            return self.law_state

    control_loop.ControllerStateMessages = ObjectMessages  # type: ignore[misc]
    return controller_node.main(["controller_node", *arguments])


def serve_bare(joints: int, thread_priority: int) -> int:
    """The bare node: JointState in, a PD in Python floats, Float64MultiArray out; its
    threads scheduled as the controller's control loop (``thread_priority``).
    """
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from rbfntsm_controller.nodes import realtime
    from rbfntsm_controller.nodes.runner import StopRequest, spin_until

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bare_pd")
    state_qos, command_qos = qos()
    publisher = node.create_publisher(Float64MultiArray, COMMANDS, command_qos)
    kp, kd = 100.0, 20.0

    def on_state(msg: JointState) -> None:
        position, velocity = msg.position, msg.velocity
        effort = [-kp * position[i] - kd * velocity[i] for i in range(joints)]
        publisher.publish(Float64MultiArray(data=effort))

    node.create_subscription(JointState, JOINT_STATES, on_state, state_qos)
    executor = EventsExecutor()
    executor.add_node(node)
    # this thread spins: it is the bare node's control loop
    realtime.run_first(thread_priority, logger=node.get_logger(), what="bare node")
    spin_until(executor, StopRequest().install(), lambda: False)  # the nodes' own loop
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class Pinger:
    """This process's side of one answerer: its own context, node and executor."""

    def __init__(self, domain_id: int, joint_names: list[str]) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(f"round_trip_pinger_{domain_id}", context=self.context)
        _, command_qos = qos()
        self.publisher = self.node.create_publisher(JointState, JOINT_STATES, command_qos)
        self.answers = 0
        self.subscription = self.node.create_subscription(
            Float64MultiArray, COMMANDS, self._on_command, command_qos)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.msg = JointState(name=joint_names)
        self.n = len(joint_names)
        self.step = 0

    def _on_command(self, msg) -> None:
        self.answers += 1

    def matched(self) -> bool:
        return (self.publisher.get_subscription_count() > 0
                and self.subscription.get_publisher_count() > 0)

    def wait_matched(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not self.matched():
            if time.monotonic() > deadline:
                raise SystemExit("round_trip: the answerer did not show up")
            self.executor.spin_once(timeout_sec=0.05)

    def ping(self, timeout: float = 1.0) -> float | None:
        """One round trip, ns; None if unanswered within ``timeout``."""
        executor = self.executor
        executor.spin_once(timeout_sec=0.0)  # drain a stray command (a state timeout's zero)
        k = self.step = self.step + 1
        t = k * 1e-3
        msg = self.msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(1_000_000_000 + k * 1_000_000,
                                                                1_000_000_000)
        msg.position = [0.1 * math.sin(t + i) for i in range(self.n)]
        msg.velocity = [0.1 * math.cos(t + i) for i in range(self.n)]
        msg.effort = [0.0] * self.n
        before = self.answers
        clock = time.perf_counter_ns
        start = clock()
        self.publisher.publish(msg)
        deadline = start + int(timeout * 1e9)
        while self.answers == before:
            executor.spin_once(timeout_sec=timeout)
            if clock() > deadline:
                return None
        return clock() - start

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (and its threads), s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def statistics(samples: list[float]) -> dict[str, float]:
    us = np.asarray(samples) * 1e-3
    return {"median": float(np.median(us)), "p90": float(np.percentile(us, 90)),
            "p99": float(np.percentile(us, 99)), "max": float(us.max()), "n": len(us)}


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} (1 / 5 min), {os.cpu_count()} cores"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="counted round trips of each")
    parser.add_argument("--rounds", type=int, default=3, help="alternating blocks of each")
    parser.add_argument("--warmup", type=int, default=300, help="uncounted round trips first")
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument("--law", default="rbfntsmstw")
    parser.add_argument("--before", action="store_true",
                        help="also controller_node as it was before issue 11 (unfused law, "
                             "message objects published), a third answerer")
    parser.add_argument("--thread-priority", type=int, default=50,
                        help="SCHED_FIFO priority of both answerers' loop and middleware "
                             "threads (the controller's thread_priority, 50 by default as "
                             "ros2_control's; 0: ordinary scheduling)")
    parser.add_argument("--serve-bare", type=int, metavar="JOINTS", help=argparse.SUPPRESS)
    parser.add_argument("--serve-before", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve_bare is not None:
        return serve_bare(args.serve_bare, args.thread_priority)
    if args.serve_before is not None:
        return serve_before(args.serve_before)

    sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "arm_sim"))
    from arm_sim.node_processes import resolve_executable
    from arm_sim.ros_experiment import DomainLease
    from rbfntsm_controller.params import load_controller_params

    joints = list(load_controller_params(args.config).joints)
    logs = Path(tempfile.mkdtemp(prefix="round_trip_"))
    names = ["bare", "controller"] + (["before"] if args.before else [])
    leases: list[DomainLease] = []
    for _ in names:
        leases.append(DomainLease({lease.domain_id for lease in leases}))
    env = [dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), PYTHONUNBUFFERED="1")
           for lease in leases]
    # The pinger's states are a sine, not an arm answering its torque: the wind-up watch
    # would trip (zero effort from then on, a cheaper answer); and each answerer waits
    # while the other's block runs: a state timeout's zero, or a restart after the gap,
    # is not what is measured. Every other check runs.
    node_arguments = ["--ros-args", "--params-file", str(args.config), "-p", f"law:={args.law}",
                      "-p", "watchdog.windup_effort:=1.0e9", "-p", "watchdog.stall_time:=1.0e9",
                      "-p", "state_timeout:=120.0",
                      "-p", f"thread_priority:={args.thread_priority}"]
    import subprocess
    processes = []
    for name, environment in zip(names, env, strict=True):
        log = open(logs / f"{name}.log", "wb")
        command = {"bare": [sys.executable, __file__, "--serve-bare", str(len(joints)),
                            "--thread-priority", str(args.thread_priority)],
                   "controller": [str(resolve_executable("rbfntsm_controller",
                                                         "controller_node"))],
                   "before": [sys.executable, __file__, "--serve-before"]}[name]
        if name != "bare":
            command += node_arguments
        processes.append((subprocess.Popen(command, env=environment, stdout=log,
                                           stderr=subprocess.STDOUT, start_new_session=True),
                          log))
    pingers = {}
    try:
        pingers = {name: Pinger(lease.domain_id, joints)
                   for name, lease in zip(names, leases, strict=True)}
        for pinger in pingers.values():
            pinger.wait_matched(60.0)
        times: dict[str, list[float]] = {name: [] for name in pingers}
        lost = dict.fromkeys(pingers, 0)
        for pinger in pingers.values():
            for _ in range(args.warmup):
                pinger.ping()
        block = max(1, args.steps // args.rounds)
        pids = {name: process.pid for name, (process, _) in zip(names, processes, strict=True)}
        cpu = dict.fromkeys(names, 0.0)
        for _ in range(args.rounds):
            for name, pinger in pingers.items():
                before = cpu_seconds(pids[name])
                for _ in range(block):
                    elapsed = pinger.ping()
                    if elapsed is None:
                        lost[name] += 1
                    else:
                        times[name].append(elapsed)
                cpu[name] += cpu_seconds(pids[name]) - before
    finally:
        for pinger in pingers.values():
            pinger.close()
        import signal
        codes = []
        for process, log in processes:
            process.send_signal(signal.SIGINT)
            try:
                codes.append(process.wait(15))
            except subprocess.TimeoutExpired:
                process.kill()
                codes.append(process.wait())
            log.close()
        for lease in leases:
            lease.release()
    summaries = {name: re.findall(r"\d+ control steps, joint state -> command mean \d+ us, "
                                  r"max \d+ us", (logs / f"{name}.log").read_text(errors="replace"))
                 for name in names if name != "bare"}
    stats = {name: statistics(values) for name, values in times.items()}
    print(f"round trip, {len(joints)} joints ({args.config.name}, law {args.law}), "
          f"{block * args.rounds} steps each in {args.rounds} alternating blocks; {load()}")
    print(f"{'answerer':<12} {'median':>8} {'p90':>8} {'p99':>8} {'max':>8}  us   lost"
          "   answerer's CPU us/step")
    for name, figures in stats.items():
        print(f"{name:<12} {figures['median']:>8.0f} {figures['p90']:>8.0f} "
              f"{figures['p99']:>8.0f} {figures['max']:>8.0f}     {lost[name]:>4}"
              f"   {cpu[name] / (block * args.rounds) * 1e6:>8.0f}")
    for name in names[1:]:
        ratio = stats[name]["median"] / stats["bare"]["median"]
        print(f"ratio {name} / bare (median): {ratio:.2f}x (goal <= 1.3x); {name} p99 "
              f"{stats[name]['p99']:.0f} us (goal <= 1000 us)")
    for name, summary in summaries.items():
        print(f"{name}'s log: {summary[-1] if summary else 'no summary'}")
    print(f"exit codes {dict(zip(names, codes, strict=True))}; logs in {logs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
