"""The test's side of a controller_node process: its parameter file, a probe node that
publishes joint states and trajectories and collects commands, controller states,
statuses and parameters (tests/test_controller_node.py, tests/test_fault_injection_nodes.py).
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from control_msgs.msg import JointTrajectoryControllerState
from rbfntsm_msgs.msg import TrajectoryStatus
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from rbfntsm_controller.conversions import stamp_to_ns

from ros_processes import (
    Collector,
    NodeProcess,
    RosTestNode,
    node_command,
    start_node,
    stop,
    wait_for,
)

PACKAGE = "rbfntsm_controller"
CONTROLLER = node_command(PACKAGE, "controller_node", "rbfntsm_controller.nodes.controller_node")
REFERENCE = node_command(PACKAGE, "reference_node", "rbfntsm_controller.nodes.reference_node")
SEND = node_command(PACKAGE, "send_trajectory", "rbfntsm_controller.nodes.send_trajectory")
STARTUP_S = 30.0  # a node's start-up on a busy machine
WAIT_S = 10.0

JOINTS = ("joint_a", "joint_b")
# law pid: effort = kp (q_d - q) with kp = (10, 1000), ki = kd = k_ff = 0. make_law
# reads mbar for every law, so it is given though the PID does not use it.
PID = """
    law: pid
    mbar: [1.0, 1.0]
    pid: {kp: [10.0, 1000.0], ki: [0.0, 0.0], kd: [0.0, 0.0], k_ff: [0.0, 0.0]}
"""


def params_yaml(body: str = PID, state_timeout: float = 30.0,
                state_publish_rate: float = 0.0) -> str:
    """The controller's parameter file; the long default timeout never fires in a test
    (a reset between two steps would move the held position); a controller state every
    step (``state_publish_rate`` 0): last_state() reads the one of each joint state."""
    return ("rbfntsm_controller:\n  ros__parameters:\n    joints: [joint_a, joint_b]\n"
            f"    state_timeout: {state_timeout}\n"
            # the probe's joint states jump (10 rad in one step): no plausibility bound
            "    effort_limits: [1.0e6, 1.0e6]\n"
            "    plausibility: {max_speed: 1.0e6, max_position: 1.0e6}\n"
            f"    state_publish_rate: {state_publish_rate}\n"
            + body.strip("\n") + "\n")


NS = "/rbfntsm_controller"
COMMANDS = "/effort_controller/commands"


def write_params(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "controller.yaml"
    path.write_text(text)
    return path


@contextlib.contextmanager
def controller(tmp_path: Path, text: str | None = None) -> Iterator[NodeProcess]:
    process = start_node([*CONTROLLER, "--ros-args", "--params-file",
                          str(write_params(tmp_path, text or params_yaml()))],
                         name="controller_node", log_dir=tmp_path)
    try:
        yield process
    finally:
        stop(process, signal.SIGINT)


def joint_state(stamp_ns: int, positions: dict[str, float],
                velocities: dict[str, float] | None = None) -> JointState:
    """A JointState with two extra joints, in an order unlike the controller's."""
    names = ["extra_1", *reversed(list(positions)), "extra_2"]
    every = {"extra_1": 5.0, "extra_2": -5.0, **positions}
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.name = names
    msg.position = [every[name] for name in names]
    msg.velocity = [(velocities or {}).get(name, 0.0) for name in names]
    msg.effort = [float("nan")] * len(names)  # not an interface the controller reads
    return msg


def status_fields(msg: TrajectoryStatus) -> dict[str, Any]:
    """A typed status as the fields the tests read."""
    return {"accepted": msg.accepted, "reason": msg.reason, "joints": list(msg.joint_names),
            "points": msg.points, "duration": stamp_to_ns(msg.duration) * 1e-9,
            "start_ns": stamp_to_ns(msg.start_time), "stamp_ns": stamp_to_ns(msg.stamp),
            "code": msg.error_code, "source": msg.source}


class Probe:
    """The test's side: joint states out; commands, controller state and status in."""

    def __init__(self, ros: RosTestNode) -> None:
        self.ros = ros
        self.states = ros.publisher(JointState, "/joint_states")
        self.trajectories = ros.publisher(JointTrajectoryMsg, f"{NS}/joint_trajectory")
        self._subscriptions: list[Any] = []
        self.commands = self._subscribe(Float64MultiArray, COMMANDS)
        self.controller_state = self._subscribe(JointTrajectoryControllerState,
                                                f"{NS}/controller_state")
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.status = self._subscribe(TrajectoryStatus, f"{NS}/trajectory_status", latched)
        self.parameters = self._subscribe(String, f"{NS}/parameters", latched)
        self.stamp_ns = 1_000_000_000

    def _subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> Collector:
        collector = Collector()
        self._subscriptions.append(
            self.ros.node.create_subscription(msg_type, topic, collector, qos))
        return collector

    def wait_for_controller(self, process: NodeProcess) -> None:
        """Until every topic is matched with the controller, as seen from this side."""
        wait_for(lambda: self.states.get_subscription_count() > 0
                 and self.trajectories.get_subscription_count() > 0
                 and all(s.get_publisher_count() > 0 for s in self._subscriptions), STARTUP_S,
                 message=lambda: f"the controller's topics\n{process.output()}")

    def publish_state(self, positions: dict[str, float], **kwargs: Any) -> None:
        self.stamp_ns += 10_000_000
        self.states.publish(joint_state(self.stamp_ns, positions, **kwargs))

    def step(self, positions: dict[str, float]) -> np.ndarray:
        """Publish one state (again, while discovery completes) and return its command."""
        count = len(self.commands)
        deadline = time.monotonic() + WAIT_S
        while len(self.commands) == count:
            assert time.monotonic() < deadline, "no command for the joint state"
            self.publish_state(positions)
            with contextlib.suppress(TimeoutError):
                wait_for(lambda: len(self.commands) > count, 0.5)
        return np.array(self.commands.messages[-1].data)

    def stream_until_effort(self) -> None:
        """Publish moving states every 20 ms until a non-zero command arrives."""
        deadline = time.monotonic() + WAIT_S
        k = 0
        while not (self.commands.messages and any(self.commands.messages[-1].data)):
            assert time.monotonic() < deadline, "no non-zero command"
            k += 1
            self.publish_state({"joint_a": 0.01 * k, "joint_b": -0.01 * k})
            with contextlib.suppress(TimeoutError):
                wait_for(lambda: False, 0.02)

    def last_state(self) -> dict[str, np.ndarray]:
        """The controller state of the last joint state published."""
        def latest() -> dict[str, np.ndarray] | None:
            if not self.controller_state.messages:
                return None
            state = self.controller_state.messages[-1]
            if stamp_to_ns(state.header.stamp) != self.stamp_ns:
                return None
            return {"reference_position": np.array(state.reference.positions),
                    "error": np.array(state.error.positions),
                    "effort": np.array(state.output.effort), "joints": list(state.joint_names),
                    "speed_scaling_factor": state.speed_scaling_factor}
        return wait_for(latest, WAIT_S, message="the controller state of the last step")

    def send(self, msg: JointTrajectoryMsg) -> dict[str, Any]:
        """Publish a trajectory (again, while discovery completes) and return the status."""
        count = len(self.status)
        deadline = time.monotonic() + WAIT_S
        while len(self.status) == count:
            assert time.monotonic() < deadline, "no trajectory status"
            self.trajectories.publish(msg)
            with contextlib.suppress(TimeoutError):
                wait_for(lambda: len(self.status) > count, 1.0)
        return status_fields(self.status.messages[count])

    def set_parameters(self, **values: Any) -> list[tuple[bool, str]]:
        client = self.ros.node.create_client(SetParameters, f"{NS}/set_parameters")
        try:
            assert client.wait_for_service(timeout_sec=WAIT_S)
            request = SetParameters.Request(parameters=[
                Parameter(name.replace("__", "."), value=value).to_parameter_msg()
                for name, value in values.items()])
            future = client.call_async(request)
            wait_for(future.done, WAIT_S, message="the set_parameters response")
            return [(r.successful, r.reason) for r in future.result().results]
        finally:
            self.ros.node.destroy_client(client)


def trajectory_msg(joints: Sequence[str], points: Sequence[tuple[float, Sequence[float]]],
                   stamp_ns: int = 0) -> JointTrajectoryMsg:
    msg = JointTrajectoryMsg(joint_names=list(joints))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    for time_from_start, positions in points:
        point = JointTrajectoryPoint(positions=list(positions))
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            round(time_from_start * 1e9), 10**9)
        msg.points.append(point)
    return msg
