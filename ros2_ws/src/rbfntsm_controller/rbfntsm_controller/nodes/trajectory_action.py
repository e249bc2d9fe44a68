"""``~/follow_joint_trajectory``: the FollowJointTrajectory action server MoveIt drives.

It runs in the controller's intake process (:mod:`.intake_node`): glue between
rclpy's ActionServer there and the controller's session, which decides everything
(joint_trajectory_controller's semantics) in the controller's process:

- goal callback: a goal is rejected for whatever would reject a topic trajectory, and
  the verdict published; an accepted goal is prepared by the controller, off its
  control path, and known here by a token;
- accepted: the prepared trajectory starts in the control loop (constant time) and
  replaces the running one (a goal being executed ends, preempted); its tolerances
  override the defaults;
- execute: waits, without blocking the executor, for the session's event that ends
  the goal (succeeded, path or goal tolerance violated, watchdog, preempted,
  canceled, state timeout, fault, deactivation) and returns the result with its code;
- cancel: accepted for the goal being executed, which then holds the measured
  position;
- feedback (desired, actual, error) at ``action_monitor_rate``.

rclpy deserialises a goal in C before the goal callback, with the interpreter held
(9 ms per 1000 points): why this server is not in the controller's process.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future

from ..execution import GoalEvent, Outcome
from ..trajectory_status import TrajectoryStatus
from . import gc_pauses

RESULT_TIMEOUT_S = 60
"""How long a finished goal's result is kept for a late get_result request, s (rclpy's
default, 900 s, kept every goal with its trajectory for 15 minutes)."""

StatusSink = Callable[..., None]
"""``(status, trajectory_msg, *, source, goal_id, goal)``: publish and log a verdict."""


class GoalController(Protocol):
    """What the server needs of the controller node."""

    def prepare_goal(self, goal: FollowJointTrajectory.Goal) -> int | TrajectoryStatus:
        """Check and prepare a goal at the current time: a token for
        :meth:`start_goal`, or the rejection.
        """

    def start_goal(self, token: int, goal_id: str) -> TrajectoryStatus:
        """Run the goal prepared under ``token`` in the control loop; its final status."""

    def cancel_goal(self, goal_id: str) -> TrajectoryStatus | None:
        """Cancel the goal if it is the one executed (its status), else None."""

    def goal_feedback(self) -> FollowJointTrajectory.Feedback | None:
        """The latest step's feedback, None before the first step."""


def goal_key(goal_handle: ServerGoalHandle) -> str:
    """A goal's UUID as 32 lowercase hex digits (the id the session and status use)."""
    return bytes(goal_handle.goal_id.uuid).hex()


class TrajectoryActionServer:
    """The action server of one controller node.

    Args:
        node: the controller node.
        controller: its goal interface (:class:`GoalController`).
        report: publishes and logs each verdict (:data:`StatusSink`).
        monitor_rate: feedback rate, Hz.
        name: the action's name (absolute: the controller's, not this node's).
    """

    def __init__(self, node: Node, controller: GoalController, *, report: StatusSink,
                 monitor_rate: float, name: str) -> None:
        self._controller = controller
        self._report = report
        self._running: dict[str, tuple[ServerGoalHandle, Future]] = {}
        self._prepared: dict[int, int] = {}  # id(goal) -> the controller's token
        self._server = ActionServer(
            node, FollowJointTrajectory, name,
            execute_callback=self._never_called, goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel,
            result_timeout=RESULT_TIMEOUT_S)
        node.create_timer(1.0 / monitor_rate, self._publish_feedback)

    # -- the session's side ------------------------------------------------------------

    def finish(self, events: list[GoalEvent]) -> None:
        """End the goals these events end (the session's events, oldest first)."""
        for event in events:
            running = self._running.pop(event.goal_id, None) if event.goal_id else None
            if running is not None and not running[1].done():
                running[1].set_result(event)

    # -- rclpy's callbacks -------------------------------------------------------------

    def _on_goal(self, goal: FollowJointTrajectory.Goal) -> GoalResponse:
        gc_pauses.freeze_new()  # rclpy's objects of this goal: never scanned (gc_pauses)
        prepared = self._controller.prepare_goal(goal)
        if not isinstance(prepared, TrajectoryStatus):
            self._prepared[id(goal)] = prepared
            return GoalResponse.ACCEPT
        self._report(prepared, goal.trajectory, source="action", goal_id="", goal=goal)
        return GoalResponse.REJECT

    def _on_accepted(self, goal_handle: ServerGoalHandle) -> None:
        key, goal = goal_key(goal_handle), goal_handle.request
        prepared: Any = self._prepared.pop(id(goal), None)
        if prepared is None:  # not the object the goal callback saw: prepare it again
            prepared = self._controller.prepare_goal(goal)
        done = Future()
        if not isinstance(prepared, TrajectoryStatus):
            status = self._controller.start_goal(prepared, key)
        else:  # the goal was fine a moment ago (the clock moved on: it now ends in the past)
            status = prepared
        self._report(status, goal.trajectory, source="action", goal_id=key, goal=goal)
        if status.accepted:
            self._running[key] = (goal_handle, done)
        else:
            done.set_result(GoalEvent(key, Outcome.ABORTED, status.code, status.reason))
        goal_handle.execute(functools.partial(self._execute, done=done))

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        key = goal_key(goal_handle)
        if key not in self._running:
            return CancelResponse.REJECT
        status = self._controller.cancel_goal(key)
        if status is None:
            return CancelResponse.REJECT
        self._report(status, None, source="cancel", goal_id=key, goal=None)
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle: ServerGoalHandle, *,
                       done: Future) -> FollowJointTrajectory.Result:
        event: GoalEvent = await done
        result = FollowJointTrajectory.Result(error_code=event.code, error_string=event.message)
        if event.outcome is Outcome.SUCCEEDED:
            goal_handle.succeed()
        elif event.outcome is Outcome.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    @staticmethod
    def _never_called(goal_handle: ServerGoalHandle) -> FollowJointTrajectory.Result:
        # each accepted goal executes with its own ending (see _on_accepted)
        raise AssertionError("goals execute through _on_accepted")

    def _publish_feedback(self) -> None:
        if not self._running:
            return
        feedback = self._controller.goal_feedback()
        if feedback is None:
            return
        for goal_handle, _ in self._running.values():
            goal_handle.publish_feedback(feedback)

    def destroy(self) -> None:
        """Destroy the action server."""
        self._server.destroy()
