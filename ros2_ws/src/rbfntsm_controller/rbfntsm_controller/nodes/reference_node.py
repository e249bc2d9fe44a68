"""Publishes the reference trajectory to the controller once it listens.

``trajectory`` is ``paper`` (eq. 33 for every joint of ``joints``, over
``duration`` s in ``segments`` quintic segments) or the path of a YAML trajectory
file (:mod:`rbfntsm_controller.trajectory_file`). The controller's subscription is
reliable and volatile, as joint_trajectory_controller's, so a message sent before
it matched would be lost: the node waits until ``topic`` has a subscriber, then
publishes, and exits (``exit_after_publish``) once the message is acknowledged.
With ``exit_after_publish: false`` it stays, and setting any trajectory parameter
publishes the new trajectory.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from ..errors import RbfntsmError
from ..names import REFERENCE_NODE
from ..parameters import schema_names
from ..reference import (
    REFERENCE_SCHEMA,
    TRAJECTORY_PARAMETERS,
    reference_settings,
    reference_trajectory,
)
from ..trajectory import JointTrajectory
from .runner import run_node
from .schema_parameters import declared_values, fill_unset_parameters
from .trajectory_messages import trajectory_to_msg

POLL_PERIOD_S = 0.05
WAITING_LOG_PERIOD_S = 5.0
ACK_TIMEOUT_S = 2.0


class ReferenceNode(Node):
    """Raises ParameterError, TrajectoryError or ParameterException for bad settings."""

    def __init__(self) -> None:
        super().__init__(REFERENCE_NODE)
        self._settings = reference_settings(declared_values(self, REFERENCE_SCHEMA))
        fill_unset_parameters(self, REFERENCE_SCHEMA, self._settings)
        self._trajectory: JointTrajectory | None = reference_trajectory(self._settings)
        self._publisher = self.create_publisher(
            JointTrajectoryMsg, self._settings["topic"],
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.done = False
        self.failed = False
        self._waiting_since = time.monotonic()
        self._last_waiting_log = self._waiting_since
        # Steady clock: waiting for a subscriber must not depend on /clock running.
        self.create_timer(POLL_PERIOD_S, self._publish_when_matched,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

    def _publish_when_matched(self) -> None:
        if self._trajectory is None:
            return
        waited = time.monotonic() - self._waiting_since
        if not self._receiver_matched():
            timeout = self._settings["match_timeout"]
            receiver = self._settings["wait_for_node"] or "a subscriber"
            if self._settings["wait_for_subscribers"] > 1:
                receiver += (f" ({self._settings['wait_for_subscribers']} subscriptions in all"
                             f", {self._publisher.get_subscription_count()} matched)")
            if timeout > 0 and waited > timeout:
                self.get_logger().error(f"{receiver} did not subscribe to "
                                        f"{self._settings['topic']} within {timeout} s")
                self.done = self.failed = True
            elif time.monotonic() - self._last_waiting_log > WAITING_LOG_PERIOD_S:
                self._last_waiting_log = time.monotonic()
                self.get_logger().info(f"waiting for {receiver} on {self._settings['topic']}")
            return
        stamp_ns = 0
        if self._settings["start_delay"] > 0:
            now_ns = self.get_clock().now().nanoseconds
            if now_ns == 0:  # sim time before the first /clock
                return
            stamp_ns = now_ns + round(self._settings["start_delay"] * 1e9)
        trajectory, self._trajectory = self._trajectory, None
        self._publisher.publish(trajectory_to_msg(trajectory, stamp_ns))
        self.get_logger().info(
            f"published {len(trajectory.points)} points over {trajectory.points[-1].time} s "
            f"for {list(trajectory.joint_names)} to {self._settings['topic']}"
            + (f", starting {self._settings['start_delay']} s later" if stamp_ns else ""))
        if self._settings["exit_after_publish"]:
            if not self._publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.get_logger().warning("the trajectory was not acknowledged in time")
            self.done = True

    def _receiver_matched(self) -> bool:
        """The controller (``wait_for_node``) subscribes, our publisher matched it, and
        ``wait_for_subscribers`` subscriptions in all.

        Every subscription is volatile: published before it matched, the trajectory
        would be lost to the controller even though a recorder got it, or the reverse.
        """
        matched = self._publisher.get_subscription_count()
        if matched < self._settings["wait_for_subscribers"]:
            return False
        wanted = self._settings["wait_for_node"]
        if not wanted:
            return True
        # The graph lists subscriptions as discovered; they are matched when our
        # publisher counts them all.
        known = self.get_subscriptions_info_by_topic(self._settings["topic"])
        return matched >= len(known) and any(info.node_name == wanted for info in known)

    def _on_set_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in TRAJECTORY_PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            reference_trajectory(reference_settings({**self._settings, **changes}))
        except RbfntsmError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters: Sequence[Parameter]) -> None:
        changes = {p.name: p.value for p in parameters if p.name in schema_names(REFERENCE_SCHEMA)}
        self._settings = reference_settings({**self._settings, **changes})
        if changes.keys() & set(TRAJECTORY_PARAMETERS):
            self._trajectory = reference_trajectory(self._settings)  # checked before the set
            self._waiting_since = time.monotonic()


def main(args: list[str] | None = None) -> int:
    """The ``reference_node`` executable; 1 if the reference failed (see :func:`run_node`)."""
    return run_node(ReferenceNode, name=REFERENCE_NODE, cannot_start="cannot publish a reference",
                    args=args, done=lambda node: node.done,
                    exit_code=lambda node: 1 if node.failed else 0)


if __name__ == "__main__":
    raise SystemExit(main())
