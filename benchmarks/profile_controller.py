"""Where ``controller_node``'s joint-state callback spends its time, part by part.

    source scripts/env.sh
    python benchmarks/profile_controller.py [--steps 3000] [--config FILE] [--law LAW]
        [--no-listener] [--cprofile]

Builds the real ``ControllerNode`` in this process (the config's parameters; the wind-up
watch off, as in ``round_trip.py``) and feeds its control loop's ``_on_joint_state`` a
moving 1 kHz JointState, without the middleware on the way in: its CDR bytes when the
loop subscribes raw, else the message rclpy would deserialise from them (the
deserialisation is timed, as the part rclpy does before a typed callback). Each part is
the real object's method wrapped in a timer (the wrappers' clock reads count in their
parts), so the same script measures older code run from a copy of its sources
(``PYTHONPATH=/tmp/orig/ros2_ws/src/rbfntsm_controller:$PYTHONPATH``):

- ``rclpy deserialise`` (typed subscription only), ``read the state`` (the session's
  reader: names -> indices, arrays, finite check);
- ``session.on_joint_state`` without the read and ``law.step`` (checks, core, bookkeeping),
  ``law.step``;
- the command message and its publish; ``messages.fill`` (controller_state and law_state,
  serialised in place) and their publishes;
- the rest of the callback (the loop's own code, the wrappers' calls).

A listener process (``--listen``) subscribes to the three published topics with the
recorder's QoS, so the publishes pay for a matched reliable reader as they do in a run
(``--no-listener``: no reader). ``--cprofile`` also prints cProfile's top functions of
the real callback. Medians per part, in us.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = REPO / "config" / "paper_2dof_stable.yaml"


def listen() -> int:
    """Subscribe to the controller's per-step topics (the recorder's QoS) until SIGINT."""
    import rclpy
    from control_msgs.msg import JointTrajectoryControllerState
    from rbfntsm_msgs.msg import LawState
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64MultiArray

    from rbfntsm_controller.nodes.runner import StopRequest, spin_until

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("profile_listener")
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for kind, topic in ((Float64MultiArray, "/effort_controller/commands"),
                        (JointTrajectoryControllerState, "/rbfntsm_controller/controller_state"),
                        (LawState, "/rbfntsm_controller/law_state")):
        node.create_subscription(kind, topic, lambda msg: None, reliable)
    executor = EventsExecutor()
    executor.add_node(node)
    spin_until(executor, StopRequest().install(), lambda: False)  # the nodes' own loop
    rclpy.try_shutdown()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument("--law", default="rbfntsmstw")
    parser.add_argument("--no-listener", action="store_true")
    parser.add_argument("--cprofile", action="store_true")
    parser.add_argument("--cpu", action="store_true",
                        help="this thread's CPU time instead of wall time (a busy machine's "
                             "preemptions left out)")
    parser.add_argument("--listen", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.listen:
        return listen()

    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from rbfntsm_controller.nodes.controller_node import ControllerNode

    sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "arm_sim"))
    from arm_sim.ros_experiment import DomainLease

    lease = DomainLease(set())
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    listener = None
    if not args.no_listener:
        listener = subprocess.Popen([sys.executable, __file__, "--listen"],
                                    env=dict(os.environ), stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL, start_new_session=True)
    # a sine is not an arm answering its torque: the wind-up watch would trip (as in
    # round_trip.py); every other check runs
    rclpy.init(args=["--ros-args", "--params-file", str(args.config), "-p", f"law:={args.law}",
                     "-p", "watchdog.windup_effort:=1.0e9", "-p", "watchdog.stall_time:=1.0e9",
                     "-p", "state_timeout:=120.0"],
               signal_handler_options=SignalHandlerOptions.NO)
    node = ControllerNode()
    loop = node._loop
    try:
        if listener is not None:
            deadline = time.monotonic() + 60
            while loop._command_pub.get_subscription_count() < 1 or \
                    loop._law_state_pub.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    raise SystemExit("the listener did not show up")
                time.sleep(0.05)
        session = loop.session
        joints = list(session.params.joints)
        n = len(joints)
        msg = JointState(name=joints)
        clock = time.thread_time_ns if args.cpu else time.perf_counter_ns
        [subscription] = [s for s in loop.node.subscriptions
                          if s.topic_name.endswith("joint_states")]
        raw_input = bool(getattr(subscription, "raw", False))

        def state(k: int) -> bytes:
            t = k * 1e-3
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                1_000_000_000 + k * 1_000_000, 1_000_000_000)
            msg.position = [0.1 * math.sin(t + i) for i in range(n)]
            msg.velocity = [0.1 * math.cos(t + i) for i in range(n)]
            msg.effort = [0.0] * n
            return serialize_message(msg)

        # Each part is the real object's method, timed by a wrapper (its clock reads
        # count in the part); "rest" is the callback's time outside them.
        spent: dict[str, int] = {}

        def timed(name: str, function):
            def wrapper(*a, **kw):
                start = clock()
                try:
                    return function(*a, **kw)
                finally:
                    spent[name] = spent.get(name, 0) + clock() - start
            return wrapper

        law = session.core.law
        readers = [session.reader] + ([session.cdr_reader] if hasattr(session, "cdr_reader")
                                      else [])
        patched = [(reader, "read", "read the state") for reader in readers] + [
            (law, "step", "law.step"), (law, "step_checked", "law.step"),
            (loop._messages, "command_cdr", "command msg"),
            (loop._messages, "fill", "messages.fill"),
            (loop._state_pub, "publish", "state publish"),
            (loop._law_state_pub, "publish", "law_state publish"),
            (session, "on_joint_state", "session.on_joint_state")]
        for obj, attribute, name in patched:
            if hasattr(obj, attribute):
                setattr(obj, attribute, timed(name, getattr(obj, attribute)))
        command_pub = loop._command_pub
        command_pub.publish = timed("command publish", command_pub.publish)
        parts = ["rclpy deserialise", "read the state", "session.on_joint_state", "law.step",
                 "command msg", "command publish", "messages.fill", "state publish",
                 "law_state publish", "rest", "total"]
        table = np.zeros((args.steps, len(parts)))
        k = 0
        for row in range(-300, args.steps):  # 300 warm-up steps
            k += 1
            data = state(k)
            spent.clear()
            t0 = clock()
            if raw_input:
                loop._on_joint_state(data)
            else:  # what rclpy does before the callback of a typed subscription
                m = deserialize_message(data, JointState)
                spent["rclpy deserialise"] = clock() - t0
                loop._on_joint_state(m)
            total = clock() - t0
            if row >= 0:
                values = [spent.get(part, 0) for part in parts[:-2]]
                # the session's part holds the read and the law: shown without them
                values[2] -= values[1] + values[3]
                table[row] = (*values, total - sum(values), total)
        for obj, attribute, _ in patched:
            if attribute in vars(obj):
                delattr(obj, attribute)  # back to the class's method
        del command_pub.publish
        one, five, _ = os.getloadavg()
        print(f"controller_node joint-state callback, {n} joints ({args.config.name}, law "
              f"{args.law}), {args.steps} steps, input {'raw CDR' if raw_input else 'JointState'}"
              f", listener {'off' if listener is None else 'on'}, "
              f"{'thread CPU' if args.cpu else 'wall'} time; load average {one:.2f} / {five:.2f}, "
              f"{os.cpu_count()} cores")
        print(f"  {'part':<24} {'median':>8} {'mean':>8} {'p99':>8}  us")
        us = table * 1e-3
        for j, part in enumerate(parts):
            print(f"  {part:<24} {np.median(us[:, j]):>8.1f} {us[:, j].mean():>8.1f} "
                  f"{np.percentile(us[:, j], 99):>8.1f}")
        if args.cprofile:
            import cProfile
            import pstats
            profiler = cProfile.Profile()
            profiler.enable()
            for _ in range(args.steps):
                k += 1
                data = state(k)
                loop._on_joint_state(data if raw_input else deserialize_message(data, JointState))
            profiler.disable()
            pstats.Stats(profiler).sort_stats("tottime").print_stats(25)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if listener is not None:
            listener.send_signal(2)
            listener.wait(10)
        lease.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
