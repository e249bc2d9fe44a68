"""recorder_node as a process: record what an in-process node publishes, stop it, read the bag.

Only messages published after the recorder's subscription matched the test's
publisher are counted (``wait_for_subscribers``); those published before are lost
to DDS discovery, as with ``ros2 bag record``. Publishers are reliable and the test
waits for every sample to be acknowledged before signalling, and the recorder takes
what its subscriptions still hold before closing, so the counts must be exact.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rbfntsm_controller.bags import bag_custom_data, bag_info, read_bag

from ros_processes import RosTestNode, node_command, start_node, stop, wait_for

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
from control_msgs.msg import JointTrajectoryControllerState  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

PARAMS_YAML = """\
rbfntsm_controller:
  ros__parameters:
    law: rbfntsmstw
    joints: [joint1, joint2]
    lambda: [1.1, 2.0]
"""
RATE_HZ = 100.0


def recorder(tmp_path: Path, *params: str, name: str = "recorder"):
    params_file = tmp_path / "controller.yaml"
    params_file.write_text(PARAMS_YAML)
    cmd = node_command("rbfntsm_controller", "recorder_node",
                       "rbfntsm_controller.nodes.recorder_node")
    args = ["--ros-args", "-p", f"output:={tmp_path / 'bag'}",
            "-p", f"custom_data_file:={params_file}",
            "-p", 'custom_data:=["run=test", "note=a=b"]',
            *(arg for p in params for arg in ("-p", p))]
    return start_node(cmd + args, name=name, log_dir=tmp_path)


def joint_state(i: int) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = i // 100, (i % 100) * 10_000_000
    msg.name = ["joint1", "joint2"]
    msg.position = [0.01 * i, -0.01 * i]
    msg.velocity = [1.0, float(i)]
    return msg


def array(values: list[float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.data = values
    return msg


def paced(count: int, rate: float = RATE_HZ):
    """Yield 0..count-1 at ``rate`` Hz (pacing a publisher, not synchronising)."""
    start = time.monotonic()
    for i in range(count):
        delay = start + i / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield i


def all_acked(*publishers) -> None:
    for pub in publishers:
        assert pub.wait_for_all_acked(Duration(seconds=5.0)), f"{pub.topic_name} not acked"


def warm_up(*sends) -> None:
    """Publish one message on each ``(publisher, message)`` and wait for its ack.

    The publisher matching the recorder's subscription (``wait_for_subscribers``) does
    not mean the subscription matched the publisher: discovery is not symmetric, and a
    volatile reader that matches a moment later misses what came before (seen on a
    loaded machine: the first message). Once a message is acknowledged the reader knows
    the writer, so what follows is all recorded. Warm-ups are told apart by their content
    (:func:`is_warm_up`), not by when they were received: acknowledged is not yet
    written, and the recorder's receipt stamp of a warm-up can come after the test's
    clock reading that follows it (seen: 51 of 50 joint states).
    """
    for publisher, message in sends:
        publisher.publish(message)
    all_acked(*(publisher for publisher, _ in sends))


WARM_UP_COMMAND = [-1.0, -1.0]


def is_warm_up(msg: Any) -> bool:
    """Whether ``msg`` (read from a bag) is one of :func:`warm_up`'s messages."""
    if hasattr(msg, "velocity"):
        return list(msg.velocity) == [1.0, -1.0]  # joint_state(-1)
    if hasattr(msg, "data"):
        return list(msg.data) == WARM_UP_COMMAND
    return list(getattr(msg, "joint_names", [])) == ["warm-up"]


def counts_after_warm_up(bag: Path) -> dict[str, int]:
    """Messages per topic (every topic of the bag) that are not warm-ups."""
    counts = dict.fromkeys(bag_info(bag).topics, 0)
    for topic, _, msg in read_bag(bag):
        counts[topic] += not is_warm_up(msg)
    return counts


def test_sigint_closes_a_complete_mcap_bag(tmp_path: Path) -> None:
    node = recorder(tmp_path)
    try:
        with RosTestNode("recorder_probe") as ros:
            states = ros.publisher(JointState, "/joint_states")
            commands = ros.publisher(Float64MultiArray, "/effort_controller/commands")
            internals = ros.publisher(JointTrajectoryControllerState,
                                      "/rbfntsm_controller/controller_state")
            # standard topics are subscribed at start-up
            for pub in (states, commands, internals):
                ros.wait_for_subscribers(pub, timeout=20.0)
            warm_up((states, joint_state(-1)), (commands, array(WARM_UP_COMMAND)),
                    (internals, JointTrajectoryControllerState(joint_names=["warm-up"])))
            for i in paced(100):
                states.publish(joint_state(i))
                internals.publish(JointTrajectoryControllerState(joint_names=[str(i)]))
                if i % 10 == 0:
                    commands.publish(array([0.5 * i, -0.5 * i]))
            all_acked(states, commands, internals)
            t1 = time.time_ns()
    finally:
        result = stop(node, signal.SIGINT)
    assert (result.returncode, result.killed) == (0, False), result.output
    assert "closed bag" in result.output

    bag = tmp_path / "bag"
    info = bag_info(bag)
    assert (info.storage, info.version) == ("mcap", 9)
    assert counts_after_warm_up(bag) == {"/joint_states": 100, "/effort_controller/commands": 10,
                                     "/rbfntsm_controller/joint_trajectory": 0,
                                     "/rbfntsm_controller/controller_state": 100,
                                     "/rbfntsm_controller/law_state": 0, "/clock": 0}
    assert info.topics["/rbfntsm_controller/controller_state"] == \
        "control_msgs/msg/JointTrajectoryControllerState"

    recorded = [m for m in read_bag(bag, topics=["/joint_states"]) if not is_warm_up(m.message)]
    stamps = [m.timestamp_ns for m in recorded]
    # receive time on the node's clock = system time without use_sim_time
    assert stamps == sorted(stamps) and stamps[-1] <= t1
    for i, (_, _, msg) in enumerate(recorded):
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (i // 100,
                                                                   (i % 100) * 10_000_000)
        np.testing.assert_allclose(msg.position, [0.01 * i, -0.01 * i])
    commands_back = [m.message.data for m in read_bag(bag, topics=["/effort_controller/commands"])
                     if not is_warm_up(m.message)]
    np.testing.assert_allclose(commands_back[3], [15.0, -15.0])

    custom = bag_custom_data(bag)
    assert custom["controller_params"] == PARAMS_YAML
    assert custom["law"] == "rbfntsmstw"
    assert custom["controller_params_file"] == str((tmp_path / "controller.yaml").resolve())
    assert custom["package_version"] and custom["timestamp_source"] == "node"
    assert (custom["run"], custom["note"], custom["use_sim_time"]) == ("test", "a=b", "false")


def test_sigterm_closes_a_complete_sqlite3_bag(tmp_path: Path) -> None:
    node = recorder(tmp_path, "storage:=sqlite3", "timestamp_source:=system",
                    'topics:=["/joint_states", "/effort_controller/commands"]')
    try:
        with RosTestNode("recorder_probe") as ros:
            states = ros.publisher(JointState, "/joint_states")
            ros.wait_for_subscribers(states, timeout=20.0)
            warm_up((states, joint_state(-1)))
            for i in paced(50):
                states.publish(joint_state(i))
            all_acked(states)
    finally:
        result = stop(node, signal.SIGTERM)
    assert (result.returncode, result.killed) == (0, False), result.output
    assert "SIGTERM" in result.output

    bag = tmp_path / "bag"
    info = bag_info(bag)
    assert (info.storage, info.version) == ("sqlite3", 9)
    assert counts_after_warm_up(bag) == {"/joint_states": 50, "/effort_controller/commands": 0}
    assert [m.message.velocity[1] for m in read_bag(bag) if not is_warm_up(m.message)] == \
        [float(i) for i in range(50)]
    assert bag_custom_data(bag)["timestamp_source"] == "system"


def test_sim_time_stamps_and_a_best_effort_clock(tmp_path: Path) -> None:
    """use_sim_time: bag stamps are sim time; before the first /clock messages are dropped.

    /clock is published best effort (as simulators often do): the recorder's start-up
    reliable subscription cannot match it, so it re-subscribes best effort; the
    publisher then counts two subscriptions (that one and rclpy's time source).
    """
    node = recorder(tmp_path, "use_sim_time:=true",
                    'topics:=["/joint_states", "/clock"]')
    sim_start = 100
    try:
        with RosTestNode("recorder_probe") as ros:
            states = ros.publisher(JointState, "/joint_states")
            clock = ros.publisher(Clock, "/clock", QoSProfile(
                depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
            ros.wait_for_subscribers(states, timeout=20.0)
            for i in range(3):  # sim time not started: dropped
                states.publish(joint_state(i))
            all_acked(states)
            ros.wait_for_subscribers(clock, count=2, timeout=20.0)

            def tick(k: int) -> None:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = sim_start, k * 10_000_000
                clock.publish(msg)

            for k in paced(5):
                tick(k)
            for i in paced(20):
                tick(5 + i)
                states.publish(joint_state(i))
            all_acked(states)
    finally:
        result = stop(node, signal.SIGINT)
    assert (result.returncode, result.killed) == (0, False), result.output
    assert "re-subscribing best effort" in result.output
    assert "3 dropped" in result.output

    bag = tmp_path / "bag"
    states_back = list(read_bag(bag, topics=["/joint_states"]))
    clocks_back = list(read_bag(bag, topics=["/clock"]))
    # best effort over loopback loses nothing in practice; allow a little
    assert 18 <= len(states_back) <= 20 and 20 <= len(clocks_back) <= 25
    sim_ns = [m.timestamp_ns for m in states_back + clocks_back]
    assert all(sim_start * 10**9 <= s <= (sim_start + 1) * 10**9 for s in sim_ns), sim_ns
    assert clocks_back[-1].message.clock.sec == sim_start
    assert bag_custom_data(bag)["use_sim_time"] == "true"


def test_latched_parameters_of_the_controller_and_plant_go_into_custom_data(
        tmp_path: Path) -> None:
    """Published (transient local) before the recorder starts, as controller_node and
    plant_node do at start-up: the recorder still gets them, records them and stores
    them as custom data, the controller's over the custom_data_file text."""
    from std_msgs.msg import String

    effective = PARAMS_YAML.replace("rbfntsmstw", "ntsmc")  # as with -p law:=ntsmc
    plant = "plant_node:\n  ros__parameters:\n    robot: paper_2dof\n"
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with RosTestNode("parameters_probe") as ros:
        controller = ros.publisher(String, "/rbfntsm_controller/parameters", latched)
        plant_pub = ros.publisher(String, "/plant_node/parameters", latched)
        controller.publish(String(data=effective))
        plant_pub.publish(String(data=plant))
        node = recorder(tmp_path)
        try:
            ros.wait_for_subscribers(controller, timeout=20.0)
            ros.wait_for_subscribers(plant_pub, timeout=20.0)
            wait_for(lambda: node.output().count("stored the parameters") == 2, 20.0,
                     message=lambda: f"the parameters stored\n{node.output()}")
        finally:
            result = stop(node, signal.SIGINT)
    assert (result.returncode, result.killed) == (0, False), result.output
    custom = bag_custom_data(tmp_path / "bag")
    assert custom["controller_params"] == effective and custom["law"] == "ntsmc"
    assert custom["controller_params_source"] == "topic /rbfntsm_controller/parameters"
    assert custom["plant_params"] == plant
    info = bag_info(tmp_path / "bag")
    assert info.counts["/rbfntsm_controller/parameters"] == 1
    assert info.counts["/plant_node/parameters"] == 1


def test_existing_output_fails_fast(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    node = recorder(tmp_path)
    wait_for(lambda: not node.running(), timeout=20.0, message="the recorder to exit")
    result = stop(node)
    assert result.returncode == 1
    assert "exists already" in result.output
