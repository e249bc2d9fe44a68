"""The controller's intake: its trajectory topic and action server, in a process of their own.

``controller_node`` starts this process (``<controller>_intake``) and gives it one
end of a socket pair (:mod:`.intake_link`). It serves, under the controller's names:

- ``~/joint_trajectory``, raw: sized from the CDR bytes (an oversized message is
  refused in microseconds), decoded into arrays (:mod:`.trajectory_intake`);
- ``~/follow_joint_trajectory`` (:mod:`.trajectory_action`): rclpy deserialises each
  goal here, which is why this is a process of its own;
- ``~/trajectory_status`` (latched): each verdict, with the trajectory as received.

Each trajectory or goal goes to the controller as arrays; the controller's session
decides (the same code as before the split, and as replay), and the verdict comes
back to be published. The controller logs the verdicts; this process logs only its
own start and end. It ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process
group, and the controller still has goals to end) and exits when the link closes:
when the controller stops, or dies.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import queue
import signal
import socket
import sys
import time
from typing import Any

import rclpy
from control_msgs.action import FollowJointTrajectory
from rbfntsm_msgs.msg import TrajectoryStatus as TrajectoryStatusMsg
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from ..conversions import trajectory_from_msg
from ..errors import InputError, RbfntsmError, TrajectoryError
from ..session import check_trajectory_sizes, prepare_trajectory
from ..trajectory_status import TrajectoryStatus
from . import gc_pauses
from .controller_messages import status_message
from .intake_link import (
    CancelRequest,
    DurationFields,
    Feedback,
    GoalFields,
    GoalsEnded,
    Link,
    Params,
    StartRequest,
    ToleranceEntry,
    TrajectoryRequest,
)
from .message_types import keep_last_qos
from .runner import SPIN_SLICE_S, destroy_node_fully
from .trajectory_action import TrajectoryActionServer
from .trajectory_intake import TrajectoryCodec, trajectory_sizes

POLL_PERIOD_S = 0.005
"""How often what the controller sent (goal ends, feedback) is taken, s."""
PR_SET_PDEATHSIG = 1
TRAJECTORY_QOS = keep_last_qos(10, reliable=True, transient_local=False)
STATUS_QOS = keep_last_qos(1, reliable=True, transient_local=True)
"""Latched: late joiners (``ros2 topic echo``, send_trajectory, a recorder) get the last
verdict."""


def goal_fields(goal: FollowJointTrajectory.Goal) -> GoalFields:
    """What of a goal besides its trajectory the session reads, as plain values."""
    def entries(tolerances: Any) -> tuple[ToleranceEntry, ...]:
        return tuple(ToleranceEntry(t.name, t.position, t.velocity, t.acceleration)
                     for t in tolerances)
    return GoalFields(entries(goal.path_tolerance), entries(goal.goal_tolerance),
                      DurationFields(goal.goal_time_tolerance.sec,
                                     goal.goal_time_tolerance.nanosec))


class IntakeNode(Node):
    """The intake of one controller (the module docstring).

    Args:
        link: its end of the socket pair.
        settings: from the controller (:meth:`IntakeSettings`): ``name``,
            ``namespace``, ``trajectory_topic``, ``action``, ``status_topic``,
            ``max_trajectory_points``, ``max_trajectory_joints``,
            ``action_monitor_rate``, ``use_sim_time``.
    """

    def __init__(self, link: Link, settings: dict[str, Any]) -> None:
        # Never sim time: /clock would wake this process at every step of a lockstep run
        # (it ran 2.7x slower). Under sim time the controller stamps what comes instead.
        super().__init__(settings["name"], namespace=settings["namespace"],
                         start_parameter_services=False)
        self._stamps = not settings["use_sim_time"]
        self._link = link
        self._bounds = {key: settings[key]
                        for key in ("max_trajectory_points", "max_trajectory_joints")}
        self._codec = TrajectoryCodec()
        self._feedback: FollowJointTrajectory.Feedback | None = None
        self._params: Params | None = None  # the controller's, once configured
        self._status_pub = self.create_publisher(TrajectoryStatusMsg, settings["status_topic"],
                                                 STATUS_QOS)
        self.create_subscription(JointTrajectoryMsg, settings["trajectory_topic"],
                                 self._on_trajectory, TRAJECTORY_QOS, raw=True)
        self._action = TrajectoryActionServer(self, self, report=self._report,
                                              monitor_rate=settings["action_monitor_rate"],
                                              name=settings["action"])
        self.create_timer(POLL_PERIOD_S, self._take_incoming,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))  # sim time may stand

    @property
    def link_closed(self) -> bool:
        """Whether the controller closed the link (or died)."""
        return self._link.closed.is_set()

    # -- the controller's verdicts -----------------------------------------------------

    def _ask(self, request: Any) -> TrajectoryStatus | None:
        try:
            return self._link.request(request).status
        except TimeoutError as exc:
            return self._not_taken(exc)

    def _not_taken(self, exc: TimeoutError) -> TrajectoryStatus:
        return TrajectoryStatus(False, f"{exc}: not taken", self._now_ns(), code="INVALID_GOAL")

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _receipt_ns(self) -> int:
        """The receipt time (wall clock), 0 under sim time (the controller's then)."""
        return self._now_ns() if self._stamps else 0

    def _on_trajectory(self, raw: bytes) -> None:
        received_ns = self._receipt_ns()
        decoded: Any = None
        points, error = 0, None
        try:
            sizes = trajectory_sizes(raw, max_names=self._bounds["max_trajectory_joints"])
            points = sizes.points
            check_trajectory_sizes(sizes.points, sizes.names, sizes.longest_name, self._bounds)
            decoded = self._codec.decode(raw)
            trajectory = trajectory_from_msg(decoded)
        except (TrajectoryError, InputError) as exc:
            error, trajectory = (str(exc), getattr(exc, "code", "INVALID_GOAL")), None
        status = self._ask(TrajectoryRequest("topic", received_ns, trajectory, points, error,
                                             **self._prepare(trajectory, received_ns)))
        assert status is not None, "a trajectory always has a verdict"
        if decoded is None:
            decoded = self._codec.empty_trajectory()
        self._status_pub.publish(self._codec.encode_status(status, decoded, source="topic",
                                                           points=points))

    # the action server's GoalController

    def prepare_goal(self, goal: FollowJointTrajectory.Goal) -> int | TrajectoryStatus:
        """The controller's token for the prepared goal, or its rejection."""
        received_ns = self._receipt_ns()
        msg, trajectory, error = goal.trajectory, None, None
        try:
            if len(goal.multi_dof_trajectory.points) or len(goal.multi_dof_trajectory.joint_names):
                raise TrajectoryError("multi-DOF trajectories are not supported")
            names = msg.joint_names
            few = len(names) <= self._bounds["max_trajectory_joints"]
            check_trajectory_sizes(len(msg.points), len(names),
                                   max(map(len, names), default=0) if few else 0, self._bounds)
            trajectory = trajectory_from_msg(msg)
            fields = goal_fields(goal)
        except RbfntsmError as exc:
            error, fields = (str(exc), getattr(exc, "code", "INVALID_GOAL")), None
        request = TrajectoryRequest("action", received_ns, trajectory, len(msg.points), error,
                                    fields, **self._prepare(trajectory, received_ns, fields))
        try:
            reply = self._link.request(request)
        except TimeoutError as exc:
            return self._not_taken(exc)
        assert reply.status is not None, "a goal always has a verdict"
        return reply.seq if reply.status.accepted else reply.status

    def _prepare(self, trajectory: Any, received_ns: int,
                 goal: GoalFields | None = None) -> dict[str, Any]:
        """The verdict with the controller's parameters, if they came (the fields of a
        TrajectoryRequest): the controller's process then only starts the trajectory.
        """
        if self._params is None or trajectory is None or not received_ns:
            return {}
        return {"prepared": prepare_trajectory(self._params.params, trajectory, received_ns,
                                               goal=goal),
                "generation": self._params.generation}

    def start_goal(self, token: int, goal_id: str) -> TrajectoryStatus:
        """Start the goal prepared under ``token``; its final status."""
        status = self._ask(StartRequest(token, goal_id))
        assert status is not None, "a start always has a verdict"
        return status

    def cancel_goal(self, goal_id: str) -> TrajectoryStatus | None:
        """Cancel the goal if it is the one executed: its status, else None."""
        return self._ask(CancelRequest(goal_id))

    def goal_feedback(self) -> FollowJointTrajectory.Feedback | None:
        """The controller's latest feedback, None before one."""
        return self._feedback

    def _report(self, status: TrajectoryStatus, trajectory: JointTrajectoryMsg | None, *,
                source: str, goal_id: str = "", goal: Any = None) -> None:
        self._status_pub.publish(status_message(status, trajectory, source=source,
                                                goal_id=goal_id, goal=goal))

    # -- what the controller sent ------------------------------------------------------

    def _take_incoming(self) -> None:
        while True:
            try:
                value = self._link.incoming.get_nowait()
            except queue.Empty:
                return
            if isinstance(value, GoalsEnded):
                self._action.finish(list(value.events))
            elif isinstance(value, Params):
                self._params = value
            elif isinstance(value, Feedback):
                self._feedback = deserialize_message(value.cdr, FollowJointTrajectory.Feedback)

    def finish(self) -> None:
        """End what the controller sent last (its goals' results), then the server."""
        self._take_incoming()
        self._action.destroy()


def die_with_parent() -> None:
    """Ask Linux to end this process when its parent ends (besides the link's EOF)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (AttributeError, OSError):
        pass


def main(argv: list[str] | None = None) -> int:
    """``python -m rbfntsm_controller.nodes.intake_node --link-fd N --settings JSON``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--link-fd", type=int, required=True)
    parser.add_argument("--settings", required=True, help="JSON, from controller_node")
    options = parser.parse_args(argv)
    die_with_parent()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)
    settings = json.loads(options.settings)
    link = Link(socket.socket(fileno=options.link_fd), name="intake_link")
    # Collected before the node joins the graph: a process that joins and then stalls
    # (a full collection) makes Fast DDS's shared-memory writers of the others wait
    # 333 ms for it (docs/real-robot.md), the plant's joint states among them.
    gc_pauses.settle()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = IntakeNode(link, settings)
        executor = EventsExecutor()
        for number in (signal.SIGINT, signal.SIGTERM):  # the executor installed its own
            signal.signal(number, signal.SIG_IGN)
        executor.add_node(node)
        try:
            while rclpy.ok() and not node.link_closed:
                executor.spin_once(timeout_sec=SPIN_SLICE_S)
            node.finish()
            linger = time.monotonic() + 0.2  # the results' responses go out
            while rclpy.ok() and time.monotonic() < linger:
                executor.spin_once(timeout_sec=0.02)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown()
            destroy_node_fully(node)  # its action server too (runner.destroy_node_fully)
    finally:
        link.close()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
