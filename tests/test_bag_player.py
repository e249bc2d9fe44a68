"""bag_player: a bag's messages on their topics, with their timing, into live nodes.

- A small bag: selected topics only, remapped, in order, as the recorded bytes, paced
  by the rate, ``/clock`` from the bag time, latched topics for late subscribers.
- A golden bag into a live ``controller_node`` (sim time from the recorded ``/clock``,
  states paced by the controller's answers): the node computes exactly the efforts
  ``rbfntsm-replay`` computes from the bag.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from rbfntsm_controller.bags import BagRecorder, bag_info, jazzy_typestore, read_bag
from rbfntsm_controller.replay import replay_bag

from golden import GOLDEN_DIR
from ros_processes import RosTestNode, node_command, start_node, stop, wait_for

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

PLAYER = node_command("rbfntsm_controller", "bag_player", "rbfntsm_controller.nodes.bag_player")
CONTROLLER = node_command("rbfntsm_controller", "controller_node",
                          "rbfntsm_controller.nodes.controller_node")
STARTUP_S = 30.0
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
S = 1_000_000_000
OFFERED_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                      QosDurability.TRANSIENT_LOCAL, QosTime(0, 0), QosTime(0, 0),
                      QosLiveliness.AUTOMATIC, QosTime(0, 0), False)


def player(tmp_path: Path, bag: Path, *args: str):
    return start_node([*PLAYER, "--ros-args", "-p", f"bag:={bag}", *args], name="bag_player",
                      log_dir=tmp_path)


def small_bag(path: Path) -> Path:
    string = jazzy_typestore().types["std_msgs/msg/String"]
    with BagRecorder(path) as bag:
        bag.add_topic("/chatter", "std_msgs/msg/String")
        bag.add_topic("/latched", "std_msgs/msg/String", qos=[OFFERED_LATCHED])
        bag.add_topic("/ignored", "std_msgs/msg/String")
        bag.write("/latched", 10 * S, string(data="latched"))
        for k, t in enumerate((10.0, 10.2, 10.6)):
            bag.write("/chatter", round(t * S) + 1, string(data=f"message {k}"))
            bag.write("/ignored", round(t * S) + 2, string(data="no"))
    return path


def test_selected_topics_remapped_in_order_at_the_rate_with_clock(tmp_path):
    bag = small_bag(tmp_path / "bag")
    arrivals: list[tuple[str, float, object]] = []
    with RosTestNode("player_probe") as ros:
        def collect(topic):
            return lambda msg: arrivals.append((topic, time.monotonic(), msg))
        ros.node.create_subscription(String, "/remapped", collect("/remapped"), RELIABLE)
        ros.node.create_subscription(String, "/ignored", collect("/ignored"), RELIABLE)
        ros.node.create_subscription(Clock, "/clock", collect("/clock"), RELIABLE)
        process = player(tmp_path, bag, "-p", "rate:=2.0", "-p", "clock:=true",
                         "-p", "topics:=[/chatter, /latched]", "-p", "exit_when_done:=false",
                         "-p", "wait_for_topics:=[/chatter]", "-r", "/chatter:=/remapped")
        try:
            wait_for(lambda: "played 4 messages" in process.output(), STARTUP_S,
                     message=lambda: f"the player to finish\n{process.output()}")
            # staying (exit_when_done false), it serves a late subscriber the latched one
            late = ros.subscribe(String, "/latched", LATCHED)
            assert late.wait_for_count(1)[0].data == "latched"
        finally:
            result = stop(process)
    assert (result.returncode, result.killed) == (0, False), result.output
    chatter = [(t, msg.data) for topic, t, msg in arrivals if topic == "/remapped"]
    assert [data for _, data in chatter] == ["message 0", "message 1", "message 2"]
    assert not [a for a in arrivals if a[0] == "/ignored"]
    # /clock from the bag time, each just before its message
    clocks = [msg.clock.sec * S + msg.clock.nanosec for topic, _, msg in arrivals
              if topic == "/clock"]
    assert clocks[-3:] == [10 * S + 1, round(10.2 * S) + 1, round(10.6 * S) + 1]
    # recorded gaps 0.2 s and 0.4 s at rate 2: 0.1 s and 0.2 s (as received here, with
    # this process's own receive latency; the player itself is ~0.1 ms late, never early)
    gaps = np.diff([t for t, _ in chatter])
    np.testing.assert_allclose(gaps, [0.1, 0.2], atol=0.02)


def test_a_topic_the_bag_lacks_is_an_error(tmp_path):
    process = player(tmp_path, small_bag(tmp_path / "bag"), "-p", "topics:=[/nope]")
    wait_for(lambda: not process.running(), STARTUP_S, message="the player to exit")
    result = stop(process)
    assert result.returncode == 2 and "the bag has no topic(s) ['/nope']" in result.output


def test_no_subscriber_within_wait_timeout_is_an_error_while_playing(tmp_path):
    process = player(tmp_path, small_bag(tmp_path / "bag"), "-p", "wait_for_topics:=[/chatter]",
                     "-p", "wait_timeout:=0.5")
    wait_for(lambda: not process.running(), STARTUP_S, message="the player to exit")
    result = stop(process)
    assert result.returncode == 1, result.output
    assert "no subscriber on ['/chatter'] within 0.5 s" in result.output


def test_a_controller_fed_by_the_player_computes_what_replay_computes(tmp_path):
    golden = GOLDEN_DIR / "paper_2dof_ntsmc"
    replay = replay_bag(golden)
    params = tmp_path / "controller.yaml"
    params.write_text(replay.run.params.to_yaml())
    trajectory_at = next(m.timestamp_ns for m in read_bag(
        golden, ["/rbfntsm_controller/joint_trajectory"]))
    # skip the seconds of /clock pre-roll before the trajectory, keep a few of them
    offset = (trajectory_at - bag_info(golden).start_ns) * 1e-9 - 0.2
    topics = "[/clock, /joint_states, /rbfntsm_controller/joint_trajectory]"
    controller = start_node([*CONTROLLER, "--ros-args", "--params-file", str(params),
                             "-p", "use_sim_time:=true"],
                            name="controller_node", log_dir=tmp_path)
    try:
        with RosTestNode("player_controller_probe") as ros:
            live = ros.subscribe(Float64MultiArray, "/effort_controller/commands", RELIABLE)
            process = player(tmp_path, golden, "-p", f"start_offset:={offset!r}",
                             "-p", f"topics:={topics}", "-p", f"wait_for_topics:={topics}",
                             "-p", "lockstep_topic:=/joint_states",
                             "-p", "lockstep_verdicts:=[/rbfntsm_controller/joint_trajectory="
                             "/rbfntsm_controller/trajectory_status]")
            try:
                wait_for(lambda: not process.running(), STARTUP_S + 10,
                         message=lambda: f"the player to finish\n{process.output()}")
            finally:
                played = stop(process)
            assert played.returncode == 0, played.output
            assert "0 unanswered on /joint_states" in played.output
            computed_live = np.array([m.data for m in live.wait_for_count(replay.paired)])
    finally:
        stop(controller, signal.SIGINT)
    # Exactly: sim time from the recorded /clock gives the trajectory the receipt time it
    # had (1.0 s), the states carry their stamps, and, paced by the answers, no state
    # was replaced unread in the controller's depth-1 queue. (A state timeout's zero
    # may follow the last answer while the player shuts down.)
    np.testing.assert_array_equal(computed_live[:replay.paired], replay.efforts)
    assert not computed_live[replay.paired:].any()
