"""How much do other messages delay the controller's answer to a joint state?

    source scripts/env.sh
    python benchmarks/callback_delay.py [--steps 1500] [--thread-priority 50]

Runs ``controller_node`` (config/paper_2dof_stable.yaml) as a process and plays its
driver from this one: publish a joint state, wait for the command that answers it,
repeat (a ping-pong; the round trip is DDS both ways plus the control step). The same
ping-pong runs quiet, then while a second process floods the controller with:

- ``trajectories``: valid 10000-point trajectories on ``~/joint_trajectory`` (the size
  bound: each is decoded, checked and prepared, then replaces the last), 5 per s;
- ``oversized``: 100k-point trajectories (rejected from their size), 5 per s;
- ``goals``: 1000-point FollowJointTrajectory goals, 5 per s (taken by the controller's
  intake process, which rclpy's C deserialisation of each goal holds for 9 ms).

It prints the round trip's median, p99 and max for each phase, and the delay the
flood adds (p99 above the quiet run's), for the controller and, under the same floods,
for round_trip.py's bare rclpy node (what any rclpy node on this machine suffers).
This process's driver thread and its middleware's run at ``--thread-priority`` too, as
the plant's do by default: a driver at ordinary scheduling waits for a core behind the
flooder and the intake between taking a state's stamp and publishing it, and that
wait is the driver's, not the controller's. The round trip includes this process's own
wait for a core all the same; so, from a controller
started for each phase, it also prints what the controller logs at its stop: how old
each joint state was when its callback began (its stamp, the wall clock just before it
was published, to the callback's start), the delay the issue bounds at 1 ms.
Figures: docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.executors import ExternalShutdownException as ExternalShutdownError

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "paper_2dof_stable.yaml"
FLOODS = ("trajectories", "oversized", "goals")
FLOOD_RATE_HZ = 5.0


def flood(kind: str) -> None:
    """The flooding process: publish ``kind`` until killed."""
    import rclpy
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = Node("flooder")
    points = {"trajectories": 10_000, "oversized": 100_000, "goals": 1000}[kind]
    msg = JointTrajectory(joint_names=["joint1", "joint2"])
    for k in range(points):
        point = JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0])
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            (k + 1) * 1_000_000, 10**9)
        msg.points.append(point)
    publisher = node.create_publisher(JointTrajectory, "/rbfntsm_controller/joint_trajectory",
                                      10)
    client = ActionClient(node, FollowJointTrajectory,
                          "/rbfntsm_controller/follow_joint_trajectory")
    print("flooding", flush=True)
    while rclpy.ok():
        try:
            if kind == "goals":
                client.send_goal_async(FollowJointTrajectory.Goal(trajectory=msg))
            else:
                publisher.publish(msg)
            rclpy.spin_once(node, timeout_sec=1.0 / FLOOD_RATE_HZ)
        except Exception:
            if rclpy.ok():
                raise
            return  # terminated (rclpy's SIGTERM handler shut the context down)


def answered_once(executor, publisher, state, answered) -> bool:
    """Publish a state and wait briefly for any answer (the answerer is up)."""
    state.header.stamp.sec, state.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
    count = len(answered)
    publisher.publish(state)
    executor.spin_once(timeout_sec=0.2)
    return len(answered) > count


def ping_pong(steps: int, thread_priority: int) -> np.ndarray:
    """Round trips, s, of ``steps`` joint states answered by the controller; this thread
    and the middleware's ``SCHED_FIFO`` at ``thread_priority`` meanwhile (0: ordinary),
    as a driver's control thread (the plant's, by default), then ordinary again.
    """
    from rclpy.node import Node

    from rbfntsm_controller.nodes import realtime

    node = Node("callback_delay_driver")
    realtime.run_first(thread_priority, logger=node.get_logger(), what="driver")
    try:
        return _ping_pong(node, steps)
    finally:
        # what this thread starts next (the flooder, a controller) inherits its policy
        realtime.set_fifo(0)
        realtime.set_middleware_threads(0)
        node.destroy_node()


def _ping_pong(node, steps: int) -> np.ndarray:
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    answered = []
    node.create_subscription(Float64MultiArray, "/effort_controller/commands",
                             lambda msg: answered.append(time.perf_counter()),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    publisher = node.create_publisher(JointState, "/joint_states", 10)
    executor = EventsExecutor()
    executor.add_node(node)
    state = JointState(name=["joint1", "joint2"], position=[0.0, 0.0], velocity=[0.0, 0.0])
    deadline = time.monotonic() + 60
    while publisher.get_subscription_count() == 0 or not node.count_publishers(
            "/effort_controller/commands") or not answered_once(executor, publisher, state,
                                                                 answered):
        executor.spin_once(timeout_sec=0.1)
        assert time.monotonic() < deadline, "no controller"
    stamp_ns = 0
    trips = []
    while len(trips) < steps:
        stamp_ns = max(stamp_ns + 1, time.time_ns())  # the controller's clock: no future
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        count = len(answered)
        sent = time.perf_counter()
        publisher.publish(state)
        give_up = sent + 0.5
        while len(answered) == count and time.perf_counter() < give_up:
            executor.spin_once(timeout_sec=0.001)
        if len(answered) > count:
            trips.append(answered[-1] - sent)
    executor.shutdown()
    return np.array(trips)


def serve_listening_bare(thread_priority: int) -> None:
    """The floor under a flood: a bare PD node in one thread that also takes what the
    controller is flooded with (the trajectory topic raw, goals it rejects); that thread
    and the middleware's at ``thread_priority`` (``SCHED_FIFO``; 0: ordinary).
    """
    import rclpy
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionServer, GoalResponse
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory

    from rbfntsm_controller.nodes import realtime
    from rbfntsm_controller.nodes.runner import StopRequest, spin_until

    rclpy.init()
    node = Node("bare_listening")
    publisher = node.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                      QoSProfile(depth=1000,
                                                 reliability=ReliabilityPolicy.RELIABLE))

    def on_state(msg: JointState) -> None:
        publisher.publish(Float64MultiArray(data=[-100.0 * q for q in msg.position]))

    node.create_subscription(JointState, "/joint_states", on_state,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(JointTrajectory, "/rbfntsm_controller/joint_trajectory",
                             lambda raw: None, 10, raw=True)
    ActionServer(node, FollowJointTrajectory, "/rbfntsm_controller/follow_joint_trajectory",
                 execute_callback=lambda handle: FollowJointTrajectory.Result(),
                 goal_callback=lambda goal: GoalResponse.REJECT)
    executor = EventsExecutor()
    executor.add_node(node)
    realtime.run_first(thread_priority, logger=node.get_logger(), what="bare node")
    spin_until(executor, StopRequest().install(), lambda: False)  # the nodes' own loop


def answerer_command(name: str, thread_priority: int) -> list[str]:
    """The controller, or a bare rclpy node flooded the same way (the floor: a delay it
    suffers too is this machine's and rclpy's, not the controller's design).
    """
    if name == "bare":
        return [sys.executable, __file__, "--serve-bare", "--thread-priority",
                str(thread_priority)]
    # a steady driver with fixed positions: no watchdog trips, no timeouts between phases
    return ["ros2", "run", "rbfntsm_controller", "controller_node", "--ros-args",
            "--params-file", str(CONFIG), "-p", "state_timeout:=120.0",
            "-p", f"thread_priority:={thread_priority}"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1500, help="round trips per phase")
    parser.add_argument("--thread-priority", type=int, default=50,
                        help="the controller's thread_priority (SCHED_FIFO for its control "
                             "loop and Fast DDS's threads; 50, its default), and the bare "
                             "node's; 0: ordinary scheduling")
    parser.add_argument("--floods", nargs="+", choices=FLOODS, default=list(FLOODS),
                        help="the floods to run (after the quiet phase)")
    parser.add_argument("--answerers", nargs="+", choices=("controller", "bare"),
                        default=["controller", "bare"], help="who answers, in turn")
    parser.add_argument("--discovery", choices=("LOCALHOST", "SUBNET"), default="LOCALHOST",
                        help="ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST (the tests'; Fast DDS "
                             "then keeps shared memory, and a process joining can stall a "
                             "writer 333 ms) or SUBNET (ROS 2's default: controller and "
                             "driver over UDP only, docs/real-robot.md section 9)")
    parser.add_argument("--flood", choices=FLOODS, help=argparse.SUPPRESS)
    parser.add_argument("--serve-bare", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.flood:
        flood(args.flood)
        return 0
    if args.serve_bare:
        with contextlib.suppress(KeyboardInterrupt, ExternalShutdownError):
            serve_listening_bare(args.thread_priority)
        return 0
    import rclpy

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE=args.discovery)
    env.setdefault("ROS_DOMAIN_ID", "97")
    os.environ.update(env)
    from rbfntsm_controller.nodes import middleware

    middleware.prefer_udp_transport(os.environ)  # as the plant, a driver, does (SUBNET)
    rclpy.init()
    rows = []
    ages: dict[str, tuple[float, float, float, int, int] | None] = {}
    try:
        for name in args.answerers:
            if name == "controller":  # a controller per phase: its log has the state ages
                for phase in ("quiet", *args.floods):
                    answerer = subprocess.Popen(answerer_command(name, args.thread_priority),
                                                env=env, stdout=subprocess.DEVNULL,
                                                stderr=subprocess.PIPE, text=True)
                    try:
                        wait_for_intake()
                        figures = measure(phase, args.steps, env, args.thread_priority)
                    finally:
                        answerer.terminate()
                        log = answerer.communicate(timeout=20)[1]
                    ages[phase] = state_ages(log)
                    rows.append((name, phase, *figures))
                continue
            answerer = subprocess.Popen(answerer_command(name, args.thread_priority), env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                for phase in ("quiet", *args.floods):
                    rows.append((name, phase, *measure(phase, args.steps, env,
                                                         args.thread_priority)))
            finally:
                answerer.terminate()
                answerer.wait(timeout=20)
    finally:
        rclpy.try_shutdown()
    quiet = {name: p99 for name, phase, _, p99, _ in rows if phase == "quiet"}
    print(f"{'answerer':<12}{'phase':<14}{'median us':>10}{'p99 us':>10}{'max us':>10}"
          f"{'p99 added':>11}")
    for name, phase, median, p99, peak in rows:
        print(f"{name:<12}{phase:<14}{median:>10.0f}{p99:>10.0f}{peak:>10.0f}"
              f"{p99 - quiet[name]:>11.0f}")
    if ages:
        # inside the controller's process: the state's stamp (the driver's wall clock just
        # before it published) to the start of its callback, i.e. transport plus any wait
        # for the control loop's turn; 50 us bins
        print(f"\n{'controller: state age at the callback':<40}{'median us':>10}{'p99 us':>10}"
              f"{'max us':>10}{'p99 added':>11}{'over 1 ms':>16}")
        base = ages.get("quiet")
        for phase, figures in ages.items():
            if figures is None:
                print(f"{phase:<40}{'(not in the log)':>30}")
                continue
            added = figures[1] - base[1] if base else float("nan")
            late = f"{figures[3]} of {figures[4]}"
            print(f"{phase:<40}{figures[0]:>10.0f}{figures[1]:>10.0f}{figures[2]:>10.0f}"
                  f"{added:>11.0f}{late:>16}")
    return 0


def wait_for_intake(timeout: float = 60.0) -> None:
    """Until the controller's intake process serves the trajectory topic and the action
    (a flood before would reach nobody).
    """
    import rclpy
    from rclpy.node import Node

    node = Node("callback_delay_watch")
    try:
        deadline = time.monotonic() + timeout
        while not (node.count_subscribers("/rbfntsm_controller/joint_trajectory")
                   and node.count_publishers(
                       "/rbfntsm_controller/follow_joint_trajectory/_action/feedback")):
            assert time.monotonic() < deadline, "the controller's intake did not come up"
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()


def state_ages(log: str) -> tuple[float, float, float, int, int] | None:
    """(median, p99, max) us of the controller's "state age at the callback" log line,
    and how many of how many states were over 1 ms old.
    """
    found = re.search(r"state age at the callback median (\d+) us, p99 (\d+) us, max (\d+) us, "
                      r"over 1 ms (\d+) of (\d+)", log)
    return None if found is None else (float(found[1]), float(found[2]), float(found[3]),
                                       int(found[4]), int(found[5]))


def measure(phase: str, steps: int, env: dict[str, str],
            thread_priority: int) -> tuple[float, float, float]:
    """Median, p99 and max round trip, us, of one phase (a flooding process running)."""
    flooder = None
    if phase != "quiet":
        flooder = subprocess.Popen([sys.executable, __file__, "--flood", phase], env=env,
                                   stdout=subprocess.PIPE, text=True)
        assert flooder.stdout is not None
        flooder.stdout.readline()  # built its message: flooding
        time.sleep(1.0)
    print(f"[callback_delay] {phase}: {steps} round trips ...", file=sys.stderr, flush=True)
    try:
        trips = ping_pong(steps, thread_priority) * 1e6
    finally:
        if flooder is not None:
            flooder.terminate()
            flooder.wait(timeout=10)
    return float(np.median(trips)), float(np.percentile(trips, 99)), float(trips.max())


if __name__ == "__main__":
    sys.exit(main())
