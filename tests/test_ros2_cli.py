"""scripts/ros2 against running project nodes: every command as a user would type it.

One controller_node (config/paper_2dof_stable.yaml) and one wall-clock plant_node run
for the whole module, with an in-process test node that serves a
``test_msgs/action/Fibonacci`` action on ``/fibonacci`` (the controller has no
action yet) and listens where the commands publish. Each command is a subprocess on
this session's ROS domain. A fresh command discovers the graph afresh (no daemon),
and a participant can take up to ~3 s to show to it, so the listing checks poll
with a deadline; the commands that name a node, topic, service or action wait for
it themselves. The formats' details without middleware: test_ros2_cli_units.py.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml
from control_msgs.msg import JointTrajectoryControllerState
from rclpy.action import ActionServer
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_msgs.action import Fibonacci

from ros_processes import (
    NodeProcess,
    RosTestNode,
    node_command,
    ros_env,
    start_node,
    stop,
    wait_for,
)

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
ROS2 = REPO / "scripts" / "ros2"
CONFIG = REPO / "config" / "paper_2dof_stable.yaml"
CONTROLLER = node_command("rbfntsm_controller", "controller_node",
                          "rbfntsm_controller.nodes.controller_node")
PLANT = node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node")
NODE = "/rbfntsm_controller"
STATE_TOPIC = "/rbfntsm_controller/controller_state"
STARTUP_S = 60.0
COMMAND_S = 60.0
"""Longest any one command may take (discovery waits are a few seconds)."""
LISTING_S = 30.0
"""How long a listing may take to show the whole graph (re-run until it does)."""
PROBE = "ros2_cli_probe"
PLAY_S = 6.0
"""How long the recorded bag is played for."""


@dataclass
class Stack:
    """The running nodes and the test's own node."""

    ros: RosTestNode
    controller: NodeProcess
    plant: NodeProcess
    logs: Path


FEEDBACK_PERIOD_S = 0.2
"""Between two feedbacks: a new client's feedback subscription matches the server a
moment after its goal is accepted (what it misses, ``send_goal`` never prints)."""


def fibonacci(goal_handle: Any) -> Any:
    """The action the test serves: the sequence up to ``order``, one feedback per term."""
    sequence = [0, 1]
    for _ in range(1, goal_handle.request.order):
        time.sleep(FEEDBACK_PERIOD_S)  # the probe's executor thread: nothing else waits on it
        sequence.append(sequence[-1] + sequence[-2])
        goal_handle.publish_feedback(Fibonacci.Feedback(sequence=sequence))
    goal_handle.succeed()
    return Fibonacci.Result(sequence=sequence)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    logs = tmp_path_factory.mktemp("ros2_cli")
    arguments = ["--ros-args", "--params-file", str(CONFIG)]
    processes: list[NodeProcess] = []
    try:
        controller = start_node(CONTROLLER + arguments, name="controller_node", log_dir=logs)
        processes.append(controller)
        plant = start_node(PLANT + arguments, name="plant_node", log_dir=logs)
        processes.append(plant)
        with RosTestNode(PROBE) as ros:
            server = ActionServer(ros.node, Fibonacci, "/fibonacci", fibonacci)
            try:
                # the controller steps the plant: both are up and matched
                ros.subscribe(JointTrajectoryControllerState, STATE_TOPIC).wait_for_count(
                    1, STARTUP_S)
                # and the intake process has made its action server (its last endpoint)
                wait_for(lambda: ros.node.count_publishers(
                    f"{NODE}/follow_joint_trajectory/_action/feedback") > 0, STARTUP_S,
                    message="the controller's intake process")
                yield Stack(ros, controller, plant, logs)
            finally:
                server.destroy()
    finally:
        for process in reversed(processes):
            stop(process)


Command = tuple[str, ...]


def ros2(*args: str, timeout: float = COMMAND_S) -> subprocess.CompletedProcess[str]:
    """Run ``scripts/ros2 args...`` on the session's domain; its exit code and output."""
    return subprocess.run([str(ROS2), *args], env=ros_env(), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def ros2_all(*commands: Command) -> list[subprocess.CompletedProcess[str]]:
    """Run several commands at once (each mostly waits on discovery); results in order."""
    started = [subprocess.Popen([str(ROS2), *command], env=ros_env(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
               for command in commands]
    results = []
    try:
        for process in started:
            out, err = process.communicate(timeout=COMMAND_S)
            results.append(subprocess.CompletedProcess(process.args, process.returncode,
                                                       out, err))
    finally:
        for process in started:
            if process.poll() is None:
                process.kill()
                process.wait()
    return results


def shows(result: subprocess.CompletedProcess[str], lines: list[str]) -> bool:
    assert result.returncode == 0, result.stderr
    return all(line in result.stdout.splitlines() for line in lines)


def ros2_until(*args: str, lines: list[str],
               first: subprocess.CompletedProcess[str] | None = None
               ) -> subprocess.CompletedProcess[str]:
    """``first`` (or a new run of ``args``) if it shows every line of ``lines``, else
    re-runs until one does: a listing sees the graph afresh each time."""
    last = [first or ros2(*args)]

    def complete() -> bool:
        if not shows(last[0], lines):
            last[0] = ros2(*args)
        return shows(last[0], lines)

    wait_for(complete, LISTING_S, interval=0.0,
             message=lambda: f"`ros2 {' '.join(args)}` showing {lines}: {last[0].stdout!r}")
    return last[0]


LISTINGS: dict[str, Command] = {
    "node": ("node", "list"),
    "topic": ("topic", "list", "-t"),
    "service": ("service", "list", "-t"),
    "action": ("action", "list", "-t"),
    "topic_info": ("topic", "info", "/joint_states", "-v"),
    "action_info": ("action", "info", "/fibonacci", "-t"),
    "topic_info_missing": ("topic", "info", "/no_such_topic"),
}
"""The whole-graph commands (3.5 s of discovery each), run together once."""


@pytest.fixture(scope="module")
def listings(stack: Stack) -> dict[str, subprocess.CompletedProcess[str]]:
    return dict(zip(LISTINGS, ros2_all(*LISTINGS.values()), strict=True))


def listed(listings: dict[str, subprocess.CompletedProcess[str]], name: str,
           lines: list[str]) -> subprocess.CompletedProcess[str]:
    """The prefetched listing, re-run if a late participant is missing from it."""
    return ros2_until(*LISTINGS[name], lines=lines, first=listings[name])


def yaml_documents(text: str) -> list[Any]:
    """``topic echo``'s YAML messages (each ends with a ``---`` line)."""
    assert text.endswith("---\n"), text
    return [yaml.safe_load(part) for part in text.split("---\n")[:-1]]


# -- node ----------------------------------------------------------------------------------

def test_node_list_and_info(stack: Stack, listings: dict[str, Any]) -> None:
    listing = listed(listings, "node", [NODE, f"{NODE}_intake", f"{NODE}_loop", "/plant_node",
                                        f"/{PROBE}"])
    names = listing.stdout.splitlines()
    assert names == sorted(names) and not any("_ros2cli" in name for name in names)
    info, intake, loop, probe, missing = ros2_all(
        ("node", "info", NODE), ("node", "info", f"{NODE}_intake"),
        ("node", "info", f"{NODE}_loop"), ("node", "info", f"/{PROBE}"),
        ("node", "info", "/no_such_node"))
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[0] == NODE and lines[1] == "  Subscribers:"
    for line in ("  Publishers:",
                 "    /diagnostics: diagnostic_msgs/msg/DiagnosticArray",
                 "  Service Servers:",
                 f"    {NODE}/set_parameters: rcl_interfaces/srv/SetParameters",
                 f"    {NODE}/change_state: lifecycle_msgs/srv/ChangeState"):
        assert line in lines, info.stdout
    # the intake process: the trajectory topic, the action server and the verdicts
    for line in (f"    {NODE}/joint_trajectory: trajectory_msgs/msg/JointTrajectory",
                 f"    {NODE}/trajectory_status: rbfntsm_msgs/msg/TrajectoryStatus",
                 "  Action Servers:",
                 f"    {NODE}/follow_joint_trajectory: control_msgs/action/FollowJointTrajectory"):
        assert line in intake.stdout.splitlines(), intake.stdout
    # the control path: joint states in, efforts and controller states out
    for line in ("    /joint_states: sensor_msgs/msg/JointState",
                 f"    {STATE_TOPIC}: control_msgs/msg/JointTrajectoryControllerState",
                 "    /effort_controller/commands: std_msgs/msg/Float64MultiArray"):
        assert line in loop.stdout.splitlines(), loop.stdout
    assert "    /fibonacci: test_msgs/action/Fibonacci" in probe.stdout.splitlines()
    assert missing.returncode == 1
    assert missing.stderr.strip() == "Unable to find node '/no_such_node'"


# -- topic ---------------------------------------------------------------------------------

def test_topic_list_and_info(stack: Stack, listings: dict[str, Any]) -> None:
    listed(listings, "topic", [f"{STATE_TOPIC} [control_msgs/msg/JointTrajectoryControllerState]",
                               "/joint_states [sensor_msgs/msg/JointState]"])
    # the plant publishes, the controller subscribes
    info = listed(listings, "topic_info", ["Publisher count: 1", "Subscription count: 1"])
    text = info.stdout
    assert text.startswith("Type: sensor_msgs/msg/JointState\n\nPublisher count: 1\n\n")
    publisher = text[text.index("Node name: plant_node"):]
    for line in ("Node namespace: /", "Endpoint type: PUBLISHER", "QoS profile:",
                 "  Reliability: RELIABLE", "  Durability: VOLATILE"):
        assert line in publisher.splitlines(), text
    assert re.search(r"^Topic type hash: RIHS01_[0-9a-f]{64}$", text, re.M), text
    assert "Node name: rbfntsm_controller" in text.split("Subscription count: 1")[1]
    missing = listings["topic_info_missing"]
    assert missing.returncode == 1 and missing.stderr.strip() == "Unknown topic '/no_such_topic'"


def test_topic_echo_controller_state_once(stack: Stack) -> None:
    r = ros2("topic", "echo", STATE_TOPIC, "--once")
    assert r.returncode == 0, r.stderr
    (state,) = yaml_documents(r.stdout)
    assert state["joint_names"] == ["joint1", "joint2"] and state["speed_scaling_factor"] == 1.0
    for point in ("reference", "feedback", "error"):
        assert len(state[point]["positions"]) == 2, state
    assert len(state["output"]["effort"]) == 2


def test_topic_echo_field_csv_and_errors(stack: Stack) -> None:
    field, csv, reliable, bad_type, bad_field = ros2_all(
        ("topic", "echo", "/joint_states", "--once", "--field", "name"),
        ("topic", "echo", "/joint_states", "sensor_msgs/msg/JointState", "--once", "--csv"),
        ("topic", "echo", "/joint_states", "--once", "--qos-reliability", "reliable",
         "--field", "position"),
        ("topic", "echo", "/joint_states", "std_msgs/msg/Nope", "--once"),
        ("topic", "echo", "/joint_states", "--once", "--field", "nosuch"))
    assert field.returncode == 0 and field.stdout == "['joint1', 'joint2']\n---\n", field.stderr
    assert csv.returncode == 0, csv.stderr
    sec, _nanosec, _frame, *rest = csv.stdout.strip().split(",")
    assert int(sec) > 0 and rest[:2] == ["joint1", "joint2"]
    assert reliable.returncode == 0 and reliable.stdout.startswith("array('d', ["), reliable.stderr
    assert bad_type.returncode == 1
    assert bad_type.stderr.strip() == "The passed message type is invalid"
    assert bad_field.returncode == 1 and "Invalid field 'nosuch'" in bad_field.stderr


def test_topic_pub_reaches_a_subscriber(stack: Stack) -> None:
    heard = stack.ros.subscribe(String, "/ros2_cli/chatter")
    states = stack.ros.subscribe(JointState, "/ros2_cli/states")
    once, twice, refused = ros2_all(
        ("topic", "pub", "--once", "/ros2_cli/chatter", "std_msgs/msg/String", "data: hello"),
        ("topic", "pub", "-t", "2", "-r", "20", "/ros2_cli/states",
         "sensor_msgs/msg/JointState", "{header: auto, name: [a], position: [1.5]}"),
        ("topic", "pub", "--once", "-w", "0", "/ros2_cli/chatter", "std_msgs/msg/String",
         "{nosuch: 1}"))
    assert once.returncode == 0, once.stderr
    assert "publisher: beginning loop" in once.stdout
    assert "publishing #1: std_msgs.msg.String(data='hello')" in once.stdout
    assert heard.wait_for_count(1)[0].data == "hello"
    assert twice.returncode == 0, twice.stderr
    received = states.wait_for_count(2)
    assert received[0].name == ["a"] and list(received[0].position) == [1.5]
    assert received[0].header.stamp.sec > 0  # `auto`: stamped when published
    assert refused.returncode == 1
    assert refused.stderr.strip() == \
        "Failed to populate field: 'String' object has no attribute 'nosuch'"


def test_topic_hz_prints_a_positive_rate(stack: Stack, tmp_path: Path) -> None:
    hz = start_node([str(ROS2), "topic", "hz", "/joint_states", "--window", "20"],
                    name="topic_hz", log_dir=tmp_path)
    try:
        wait_for(lambda: hz.stdout().count("average rate:") >= 2, COMMAND_S,
                 message=lambda: f"two rate lines from topic hz: {hz.output()!r}")
    finally:
        result = stop(hz, signal.SIGINT)
    assert not result.killed, result.output
    rates = [float(rate) for rate in re.findall(r"^average rate: ([0-9.]+)$", result.stdout, re.M)]
    assert rates and all(rate > 0 for rate in rates), result.stdout
    assert re.search(r"^\tmin: [0-9.]+s max: [0-9.]+s std dev: [0-9.]+s window: \d+$",
                     result.stdout, re.M), result.stdout


# -- param ---------------------------------------------------------------------------------

def test_param_get_set_a_gain_and_a_refused_value(stack: Stack) -> None:
    accepted, hidden_type, read_only, unset, no_node = ros2_all(
        ("param", "set", NODE, "tdc.kp", "[120.0, 120.0]"),
        ("param", "get", NODE, "law", "--hide-type"),
        ("param", "set", NODE, "joints", "[a, b]"),
        ("param", "get", NODE, "no_such_parameter"),
        ("param", "get", "/no_such_node", "law", "--timeout", "0"))
    assert accepted.returncode == 0 and accepted.stdout == "Set parameter successful\n", \
        accepted.stderr
    assert hidden_type.stdout == "rbfntsmstw\n"
    assert read_only.returncode == 0 and read_only.stderr.strip() == \
        "Setting parameter failed: Trying to set a read-only parameter: joints."
    assert unset.returncode == 1 and unset.stderr.strip() == "Parameter not set"
    assert no_node.returncode == 1 and no_node.stderr.strip() == "Node not found"
    # a refused value changes nothing, so the get reads the accepted one either way
    refused, after = ros2_all(("param", "set", NODE, "tdc.kp", "[-1.0, 120.0]"),
                              ("param", "get", NODE, "tdc.kp"))
    assert refused.returncode == 0 and refused.stdout == ""  # ros2cli: exit 0, reason on stderr
    assert refused.stderr.startswith("Setting parameter failed: 'tdc.kp' values must be > 0")
    assert after.returncode == 0 and after.stdout == "Double values are: [120.0, 120.0]\n"


def test_param_list_describe_dump_and_load(stack: Stack, tmp_path: Path) -> None:
    listing, described, dumped = ros2_all(("param", "list", NODE, "--param-type"),
                                          ("param", "describe", NODE, "tdc.kd", "joints"),
                                          ("param", "dump", NODE))
    assert listing.returncode == 0, listing.stderr
    lines = listing.stdout.splitlines()
    assert "  tdc.kd (type: double array)" in lines and "  law (type: string)" in lines
    assert lines == sorted(lines)
    assert described.returncode == 0, described.stderr
    assert described.stdout.startswith("Parameter name: tdc.kd\n  Type: double array\n")
    assert "Parameter name: joints\n  Type: string array\n" in described.stdout
    assert "    Read only: true" in described.stdout
    assert dumped.returncode == 0, dumped.stderr
    parameters = yaml.safe_load(dumped.stdout)[NODE]["ros__parameters"]
    assert parameters["joints"] == ["joint1", "joint2"] and parameters["law"] == "rbfntsmstw"
    assert parameters["tdc"]["kd"] == [20.0, 20.0]
    gains = tmp_path / "gains.yaml"
    gains.write_text(f"{NODE}:\n  ros__parameters:\n    tdc:\n      kd: [21.0, 22.0]\n")
    loaded = ros2("param", "load", NODE, str(gains))
    assert loaded.returncode == 0 and loaded.stdout == "Set parameter tdc.kd successful\n", \
        loaded.stderr
    assert ros2("param", "get", NODE, "tdc.kd").stdout == "Double values are: [21.0, 22.0]\n"


# -- service -------------------------------------------------------------------------------

def test_service_list_and_call(stack: Stack, listings: dict[str, Any]) -> None:
    listed(listings, "service", [f"{NODE}/list_parameters [rcl_interfaces/srv/ListParameters]",
                                 "/plant_node/get_parameters [rcl_interfaces/srv/GetParameters]"])
    r = ros2("service", "call", f"{NODE}/list_parameters", "rcl_interfaces/srv/ListParameters",
             "{prefixes: [tdc]}")
    assert r.returncode == 0, r.stderr
    assert "requester: making request: rcl_interfaces.srv.ListParameters_Request(" \
           "prefixes=['tdc'], depth=0)\n" in r.stdout
    response = r.stdout[r.stdout.index("response:\n"):]
    assert "rcl_interfaces.srv.ListParameters_Response(result=" in response
    assert "'tdc.kp'" in response and "'tdc.kd'" in response and "'law'" not in response


# -- action --------------------------------------------------------------------------------

def test_action_list_info_and_send_goal_with_feedback(stack: Stack,
                                                     listings: dict[str, Any]) -> None:
    listed(listings, "action", ["/fibonacci [test_msgs/action/Fibonacci]"])
    info = listed(listings, "action_info", ["Action servers: 1"])
    assert info.stdout.splitlines() == [
        "Action: /fibonacci", "Action clients: 0", "Action servers: 1",
        f"    /{PROBE} [test_msgs/action/Fibonacci]"]
    r, bad = ros2_all(("action", "send_goal", "/fibonacci", "test_msgs/action/Fibonacci",
                       "{order: 5}", "--feedback"),
                      ("action", "send_goal", "/fibonacci", "test_msgs/action/Fibonacci",
                       "{nosuch: 1}"))
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert out.startswith("Waiting for an action server to become available...\n"
                          "Sending goal:\n     order: 5\n")
    assert re.search(r"^Goal accepted with ID: [0-9a-f]{32}$", out, re.M), out
    feedback = out.count("Feedback:\n    sequence:\n")
    assert 1 <= feedback <= 4, out
    result = out[out.index("Result:\n    ") + len("Result:\n    "):out.index("Goal finished")]
    assert yaml.safe_load(result) == {"sequence": [0, 1, 1, 2, 3, 5]}
    assert out.endswith("Goal finished with status: SUCCEEDED\n")
    assert bad.returncode == 1 and bad.stderr.startswith("Failed to populate message fields:")


def test_send_goal_drives_the_controller_by_hand(stack: Stack) -> None:
    """How a user sends a FollowJointTrajectory goal by hand: the controller's action."""
    action = f"{NODE}/follow_joint_trajectory"
    goal = ("{trajectory: {joint_names: [joint1, joint2], points: ["
            "{positions: [0.05, -0.05], velocities: [0.0, 0.0], time_from_start: {sec: 1}}]}}")
    r = ros2("action", "send_goal", action, "control_msgs/action/FollowJointTrajectory", goal,
             "--feedback")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert re.search(r"^Goal accepted with ID: [0-9a-f]{32}$", out, re.M), out
    assert "Feedback:\n    header:" in out and "error_code: 0" in out, out
    assert out.endswith("Goal finished with status: SUCCEEDED\n"), out
    rejected = ros2("action", "send_goal", action, "control_msgs/action/FollowJointTrajectory",
                    "{trajectory: {joint_names: [elbow], points: [{positions: [0.0], "
                    "time_from_start: {sec: 1}}]}}")
    assert rejected.returncode == 0 and "Goal was rejected." in rejected.stdout, rejected


# -- bag -----------------------------------------------------------------------------------

def _recorded_counts(info: str) -> dict[str, int]:
    return {name: int(count) for name, count in
            re.findall(r"Topic: (\S+) \| Type: \S+ \| Count: (\d+) \|", info)}


def test_bag_record_play_info_round_trip(stack: Stack, tmp_path: Path) -> None:
    chosen, everything = tmp_path / "chosen", tmp_path / "everything"
    recorders = []
    try:
        recorders.append(start_node(
            [str(ROS2), "bag", "record", "-o", str(chosen), "/joint_states", STATE_TOPIC],
            name="record_chosen", log_dir=tmp_path))
        recorders.append(start_node(
            [str(ROS2), "bag", "record", "-a", "-s", "sqlite3", "-o", str(everything)],
            name="record_all", log_dir=tmp_path))
        def recording() -> bool:  # both subscribed to the controller state
            return sum(info.node_name == "recorder" for info in
                       stack.ros.node.get_subscriptions_info_by_topic(STATE_TOPIC)) >= 2
        wait_for(recording, COMMAND_S, message=lambda: "both recorders on the controller state: "
                 + " | ".join(recorder.output() for recorder in recorders))
        # 3 s of controller states (100 Hz) recorded: a bag long enough to outlast the
        # player's discovery (see play below)
        stack.ros.subscribe(JointTrajectoryControllerState, STATE_TOPIC).wait_for_count(
            300, COMMAND_S)
    finally:
        results = [stop(recorder, signal.SIGINT) for recorder in recorders]
    for result in results:
        assert result.returncode == 0 and not result.killed, result.output

    info, topic_names, every, again = ros2_all(
        ("bag", "info", str(chosen)), ("bag", "info", str(chosen), "-t"),
        ("bag", "info", str(everything)), ("bag", "record", "-o", str(chosen), "/joint_states"))
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[0] == "" and lines[1] == "Files:             chosen.mcap"
    assert "Storage id:        mcap" in lines and lines[-1] == "Service information: "
    counts = _recorded_counts(info.stdout)
    assert set(counts) == {"/joint_states", STATE_TOPIC} and min(counts.values()) > 0
    assert f"Messages:          {sum(counts.values())}" in lines
    assert sorted(topic_names.stdout.splitlines()) == sorted(counts)
    assert "Storage id:        sqlite3" in every.stdout.splitlines(), every.stdout
    recorded_all = _recorded_counts(every.stdout)
    assert {"/joint_states", STATE_TOPIC, "/effort_controller/commands"} <= set(recorded_all)

    # As ros2 bag play, the player publishes from its start: what goes out before it has
    # matched a subscriber (up to the DDS announcement period, ~3 s) is not received. The
    # bag (3 s and more) is played at the rate that makes it last PLAY_S.
    duration_s = float(re.search(r"^Duration: +([0-9.]+)s$", info.stdout, re.M).group(1))
    replayed = stack.ros.subscribe(JointState, "/ros2_cli/replayed")
    play = ros2("bag", "play", str(chosen), "--topics", "/joint_states",
                "-r", f"{duration_s / PLAY_S:.3f}", "--remap", "/joint_states:=/ros2_cli/replayed")
    assert play.returncode == 0, play.stderr
    assert 0 < len(wait_for(lambda: replayed.messages, COMMAND_S)) <= counts["/joint_states"]
    assert replayed.messages[0].name == ["joint1", "joint2"]
    assert again.returncode == 1
    assert again.stderr.strip() == f"[ERROR] [ros2bag]: Output folder '{chosen}' already exists."
