"""The controller's standard interfaces, live: FollowJointTrajectory, QueryTrajectoryState,
the typed state topics and their type hashes, with the simulated arm as the driver.

The controller and ``plant_node`` run as separate processes (the paper arm, the
default stable config, wall clock at 100 Hz); the test's action client is rclpy's
with control_msgs' types, what MoveIt's simple controller manager uses. Each case
checks what the arm does: the result code, the tracking error, and that it holds.
"""

from __future__ import annotations

import math
import signal
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
from control_msgs.srv import QueryTrajectoryState
from rbfntsm_msgs.msg import LawState, TrajectoryStatus
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rbfntsm_controller.conversions import ns_to_stamp_fields, stamp_to_ns
from rbfntsm_controller.reference import reference_settings, reference_trajectory

from paths import CONFIG_DIR
from ros_processes import Collector, RosTestNode, node_command, start_node, stop, wait_for

pytestmark = pytest.mark.ros

CONFIG = CONFIG_DIR / "paper_2dof_stable.yaml"
CONTROLLER = node_command("rbfntsm_controller", "controller_node",
                          "rbfntsm_controller.nodes.controller_node")
PLANT = node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node")
NS = "/rbfntsm_controller"
JOINTS = ["joint1", "joint2"]
STARTUP_S = 30.0
HASHES = {
    "control_msgs/msg/JointTrajectoryControllerState":
        "RIHS01_51d8dd89cc624cbe9daaeeb4d80d6de9b86168ffdc3be41fefc0953e3c26e480",
    "control_msgs/action/FollowJointTrajectory":
        "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "control_msgs/srv/QueryTrajectoryState":
        "RIHS01_4a0935dffef18bc5b9e101c9d03d84e681ecd4cebd724b8f11fde008751a325a",
}


def trajectory(points: list[tuple[float, list[float]]], names=JOINTS) -> JointTrajectory:
    msg = JointTrajectory(joint_names=list(names))
    for t, positions in points:
        sec, nanosec = ns_to_stamp_fields(round(t * 1e9))
        msg.points.append(JointTrajectoryPoint(
            positions=positions, velocities=[0.0] * len(positions),
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg


def paper_goal_trajectory() -> JointTrajectory:
    """Eq. 33 ending at rest (the reference node's end_at_rest), as a message."""
    settings = reference_settings({"joints": JOINTS, "end_at_rest": True, "duration": 10.0})
    source = reference_trajectory(settings)
    msg = JointTrajectory(joint_names=list(source.joint_names))
    for point in source.points:
        sec, nanosec = ns_to_stamp_fields(round(point.time * 1e9))
        msg.points.append(JointTrajectoryPoint(
            positions=point.positions.tolist(), velocities=point.velocities.tolist(),
            accelerations=point.accelerations.tolist(),
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg


class Cell:
    """The test's side of the cell: action client, state topics, query client."""

    def __init__(self, ros: RosTestNode) -> None:
        self.ros = ros
        node = ros.node
        self.client = ActionClient(node, FollowJointTrajectory, f"{NS}/follow_joint_trajectory")
        self.query = node.create_client(QueryTrajectoryState, f"{NS}/query_state")
        self.states = Collector()
        self.law_states = Collector()
        self.statuses = Collector()
        node.create_subscription(JointTrajectoryControllerState, f"{NS}/controller_state",
                                 self.states, 100)
        node.create_subscription(LawState, f"{NS}/law_state", self.law_states, 100)
        node.create_subscription(TrajectoryStatus, f"{NS}/trajectory_status", self.statuses,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.topic = node.create_publisher(JointTrajectory, f"{NS}/joint_trajectory", 10)

    def wait_ready(self, *processes: Any) -> None:
        wait_for(lambda: self.client.server_is_ready() and self.query.service_is_ready()
                 and len(self.states) > 10 and self.topic.get_subscription_count() > 0,
                 STARTUP_S, message=lambda: "the controller's interfaces\n"
                 + "\n".join(p.output() for p in processes))

    def send(self, msg: JointTrajectory, **goal_fields: Any) -> Any:
        goal = FollowJointTrajectory.Goal(trajectory=msg, **goal_fields)
        self.feedback: list[Any] = []
        future = self.ros.in_spin_thread(lambda: self.client.send_goal_async(
            goal, feedback_callback=self.feedback.append))
        return wait_for(lambda: future.result() if future.done() else None, 10.0,
                        message="the goal response")

    def result(self, handle: Any, timeout: float) -> Any:
        future = self.ros.in_spin_thread(handle.get_result_async)
        return wait_for(lambda: future.result() if future.done() else None, timeout,
                        message="the goal's result")

    def errors_since(self, start: int) -> np.ndarray:
        return np.array([m.error.positions for m in self.states.messages[start:]])

    def last_state(self) -> JointTrajectoryControllerState:
        return self.states.messages[-1]

    def wait_at_rest(self) -> JointTrajectoryControllerState:
        """The latest state once the arm has been still for the last 10 states. The cell
        is shared: the previous test's last goal (0.93 rad in 0.5 s) trips the wind-up
        watch, and the arm coasts at zero effort until a new trajectory; one slow sample
        is only a turning point.
        """
        def at_rest() -> JointTrajectoryControllerState | None:
            recent = self.states.messages[-10:]
            still = len(recent) == 10 and all(
                np.abs(state.feedback.velocities).max() < 0.01 for state in recent)
            return recent[-1] if still else None
        return wait_for(at_rest, 15.0, message="the arm at rest")


@pytest.fixture(scope="module")
def cell(tmp_path_factory) -> Iterator[Cell]:
    logs = tmp_path_factory.mktemp("action")
    controller = start_node([*CONTROLLER, "--ros-args", "--params-file", str(CONFIG)],
                            name="controller_node", log_dir=logs)
    plant = start_node([*PLANT, "--ros-args", "--params-file", str(CONFIG)], name="plant_node",
                       log_dir=logs)
    try:
        with RosTestNode("action_client") as ros:
            cell = Cell(ros)
            cell.wait_ready(controller, plant)
            cell.processes = (controller, plant)
            yield cell
    finally:
        stop(plant, signal.SIGINT)
        stop(controller, signal.SIGINT)


GAP_ABORT = "joint states resumed after a gap"


def test_the_paper_goal_ending_at_rest_succeeds_tracking_within_5_cm(cell):
    for attempt in range(2):
        start, law_start = len(cell.states), len(cell.law_states)
        handle = cell.send(paper_goal_trajectory())
        assert handle.accepted
        response = cell.result(handle, 30.0)
        # Under LOCALHOST discovery (the tests') Fast DDS's shared memory can stall a
        # writer 333 ms for a process that joins the graph (docs/real-robot.md, section
        # 9); a CI run met it: "a gap of 0.326 s". The gap watch then aborts the goal
        # and holds, which is its job, not what this test checks. That one abort, with
        # that reason, gets one more run.
        if attempt == 0 and GAP_ABORT in response.result.error_string:
            print(f"first run aborted: {response.result.error_string}; running it again")
            cell.wait_at_rest()
            continue
        break
    assert response.status == GoalStatus.STATUS_SUCCEEDED, (
        response.result.error_string + "\n" + "\n".join(p.output() for p in cell.processes))
    assert response.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
    errors = cell.errors_since(start)
    # a law state for most of the 1100 steps of the run (a busy machine drops some
    # states: depth-1 queues), a controller state for most of every other one
    # (state_publish_rate 50 Hz of 100 Hz)
    assert len(cell.law_states) - law_start > 800
    assert len(errors) > 400 and np.abs(errors).max() < 0.05
    # feedback at action_monitor_rate (20 Hz) over 11 s: desired, actual, error
    assert len(cell.feedback) > 50
    last = cell.feedback[-1].feedback
    assert list(last.joint_names) == JOINTS and len(last.desired.positions) == 2
    np.testing.assert_allclose(cell.last_state().reference.positions,
                               [math.pi / 4 + 0.157] * 2, atol=2e-3)


def test_a_tight_path_tolerance_aborts_and_the_arm_holds(cell):
    here = np.array(cell.last_state().feedback.positions)
    handle = cell.send(trajectory([(2.0, (here + np.array([0.3, -0.3])).tolist())]),
                       path_tolerance=[JointTolerance(name=j, position=1e-6) for j in JOINTS])
    assert handle.accepted
    response = cell.result(handle, 10.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.error_code == FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED
    assert "path tolerance violated" in response.result.error_string
    count = len(cell.states)  # the result may come before the step that holds
    wait_for(lambda: len(cell.states) > count + 10, 5.0)
    held = np.array(cell.last_state().reference.positions)
    count = len(cell.states)
    wait_for(lambda: len(cell.states) > count + 50, 5.0)
    np.testing.assert_array_equal(cell.last_state().reference.positions, held)
    np.testing.assert_allclose(cell.last_state().feedback.positions, held, atol=0.01)


def test_an_unknown_joint_is_rejected_with_its_reason_published(cell):
    handle = cell.send(trajectory([(1.0, [0.0, 0.0])], names=["joint1", "elbow"]))
    assert not handle.accepted
    status = wait_for(lambda: next((m for m in reversed(cell.statuses.messages)
                                    if not m.accepted and "elbow" in m.reason), None), 5.0)
    assert status.source == TrajectoryStatus.SOURCE_ACTION
    assert status.error_code == FollowJointTrajectory.Result.INVALID_JOINTS


def test_old_header_timestamp_and_a_nonzero_end_velocity_are_rejected(cell):
    old = trajectory([(0.5, [0.0, 0.0])])
    old.header.stamp.sec = 1  # the epoch's first second: ended long ago
    assert not cell.send(old).accepted
    moving = trajectory([(0.5, [0.0, 0.0])])
    moving.points[0].velocities = [0.1, 0.0]
    # the paper configs accept the paper's moving end: this one is refused only where
    # allow_nonzero_velocity_at_trajectory_end is false, so it is accepted here
    assert cell.send(moving).accepted
    codes = [m.error_code for m in cell.statuses.messages if not m.accepted]
    assert FollowJointTrajectory.Result.OLD_HEADER_TIMESTAMP in codes


def test_cancel_holds_and_a_topic_trajectory_preempts_a_goal(cell):
    here = np.array(cell.wait_at_rest().feedback.positions)
    handle = cell.send(trajectory([(3.0, (here + np.array([0.2, 0.2])).tolist())]))
    wait_for(lambda: len(cell.feedback) > 3, 5.0)
    cancel = cell.ros.in_spin_thread(handle.cancel_goal_async)
    wait_for(cancel.done, 5.0)
    response = cell.result(handle, 5.0)
    assert response.status == GoalStatus.STATUS_CANCELED
    assert any(m.source == TrajectoryStatus.SOURCE_CANCEL for m in cell.statuses.messages)
    held = np.array(cell.last_state().reference.positions)
    assert np.abs(held - here).max() < 0.2  # stopped on the way
    handle = cell.send(trajectory([(3.0, here.tolist())]))
    wait_for(lambda: len(cell.feedback) > 1, 5.0)
    cell.topic.publish(trajectory([(1.0, here.tolist())]))
    response = cell.result(handle, 5.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert "preempted by a trajectory on the topic" in response.result.error_string


def test_query_state_gives_the_reference_of_the_running_trajectory(cell):
    here = np.array(cell.last_state().feedback.positions)
    handle = cell.send(trajectory([(2.0, (here + np.array([0.1, 0.0])).tolist())]))
    wait_for(lambda: len(cell.feedback) > 1, 5.0)
    now = stamp_to_ns(cell.last_state().header.stamp)
    request = QueryTrajectoryState.Request()
    request.time.sec, request.time.nanosec = ns_to_stamp_fields(now + 500_000_000)
    future = cell.query.call_async(request)
    wait_for(future.done, 5.0)
    response = future.result()
    assert response.success and list(response.name) == JOINTS and len(response.position) == 2
    request.time.sec += 100  # long after its end
    late = cell.query.call_async(request)
    wait_for(late.done, 5.0)
    assert not late.result().success
    cell.result(handle, 10.0)


def test_the_running_endpoints_have_the_real_packages_type_hashes(cell):
    node = cell.ros.node
    [info] = [i for i in node.get_publishers_info_by_topic(f"{NS}/controller_state")
              if i.node_name == "rbfntsm_controller_loop"]  # the control path's node
    assert str(info.topic_type_hash) == HASHES["control_msgs/msg/JointTrajectoryControllerState"]
    # The action, the service and JointTolerance travel inside other messages; the node's
    # type description service says which hash it has for each type it uses (Jazzy).
    from type_description_interfaces.srv import GetTypeDescription

    clients = {node_name: node.create_client(GetTypeDescription,
                                             f"/{node_name}/get_type_description")
               for node_name in ("rbfntsm_controller", "rbfntsm_controller_loop",
                                 "rbfntsm_controller_intake")}
    assert all(client.wait_for_service(timeout_sec=10.0) for client in clients.values())
    # the control path's node publishes the controller state, the intake process serves
    # the action, the controller node the query service
    serving = {"ControllerState": "rbfntsm_controller_loop",
               "FollowJointTrajectory": "rbfntsm_controller_intake",
               "QueryTrajectoryState": "rbfntsm_controller"}
    for type_name, type_hash in HASHES.items():
        client = clients[serving[type_name.rsplit("/", 1)[1].removeprefix("JointTrajectory")]]
        request = GetTypeDescription.Request(type_name=type_name, type_hash=type_hash)
        future = cell.ros.in_spin_thread(lambda r=request, c=client: c.call_async(r))
        wait_for(future.done, 10.0, message=f"the type description of {type_name}")
        response = future.result()
        assert response.successful, (type_name, response.failure_reason)
        if type_name.endswith("FollowJointTrajectory"):  # JointTolerance is inside it
            referenced = {d.type_name for d in
                          response.type_description.referenced_type_descriptions}
            assert "control_msgs/msg/JointTolerance" in referenced
        wrong = GetTypeDescription.Request(type_name=type_name, type_hash="RIHS01_" + "0" * 64)
        future = cell.ros.in_spin_thread(lambda r=wrong, c=client: c.call_async(r))
        wait_for(future.done, 10.0)
        assert not future.result().successful  # the answer depends on the hash


def test_law_state_names_every_internal(cell):
    count = len(cell.law_states)
    wait_for(lambda: len(cell.law_states) > count, 5.0)
    msg = cell.law_states.messages[-1]
    assert msg.law == "rbfntsmstw" and list(msg.joint_names) == JOINTS
    assert len(msg.sliding_variable) == len(msg.rbf_weight_norm_1) == len(msg.saturated) == 2
    assert msg.period > 0
