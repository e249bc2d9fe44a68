"""``plant_node``: the simulated arm behind the ros2_control topics a real driver exposes.

Publishes ``/joint_states`` (sensor_msgs/JointState, effort = the applied torque) and
applies ``/effort_controller/commands`` (std_msgs/Float64MultiArray, ``data[i]`` for
the i-th name of ``joints``), holding the last command between steps.

Two ways to advance time:

- wall clock (default): a timer at ``rate`` on the node clock; each tick steps the
  physics by the time since the last stamp (the timer's jitter included, as a real
  arm moves between samples) and publishes the state stamped with the node clock,
  so the period the controller takes from the stamps is the true one. No command for
  ``command_timeout`` -> zero effort, as a driver's watchdog would; ``command_timeout:
  0`` holds the last command forever, as a JointGroupEffortController does (a warning
  at start: a dead controller's last effort stays applied).
- lockstep (``lockstep: true``): the plant is the time source. It publishes state k
  stamped ``start_time`` + k * period (integer ns, as ``run_offline``'s k * period),
  waits for the one command the controller sends in answer, steps by the period and
  publishes state k + 1. A run is deterministic and as fast as the middleware allows.

``~/parameters`` (std_msgs/String, transient local) carries the plant's settings
(every PLANT_SCHEMA value, defaults filled in) as a parameter YAML, once at start-up;
the recorder stores them with a run, for open-loop replay (``rbfntsm-replay-plant``).

A strict driver (``exclusive_command: true``, the default): while more than one
publisher is matched on the command topic, every command is refused (the plant does
what it does with no command) and the publishing nodes are logged; with one publisher
again, commands are accepted again. ros2_control lets one controller claim a command
interface; the topic of a JointGroupEffortController has no such claim, so the plant
enforces it on its topic. The matched count is read on each command (one cheap rmw
query, no graph walk: a new publisher is refused from its first command); the graph
(``get_publishers_info_by_topic``) is queried for the names only when the count changes.

``publish_clock: true`` publishes ``/clock`` with the simulation time (and stamps
states with it). ``stop_after`` ends the node (exit 0) once the command for the last
state before that much simulated time has been applied; a diverged (non-finite)
arm ends it with exit status 3.

The decisions (which command applies when, timeouts, the lockstep handshake, the
end) are :class:`~arm_sim.plant.session.PlantSession`'s; this node converts messages
and clocks, publishes the states the session returns and logs what it reports.
"""

from __future__ import annotations

import array

import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from rbfntsm_controller.conversions import ns_to_stamp_fields
from rbfntsm_controller.names import (
    CLOCK_TOPIC,
    COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    PARAMETERS,
    PLANT_NODE,
)
from rbfntsm_controller.nodes import middleware, realtime
from rbfntsm_controller.nodes.message_types import keep_last_qos
from rbfntsm_controller.nodes.runner import run_node
from rbfntsm_controller.nodes.schema_parameters import declared_values
from rbfntsm_controller.parameters import parameters_yaml

from ..plant.config import PLANT_SCHEMA, plant_settings
from ..plant.session import (
    DIVERGED_EXIT_CODE,
    MAX_STEP_PERIODS,
    CommandClaim,
    CommandKind,
    EndKind,
    PlantEnd,
    PlantSession,
    PlantState,
)

__all__ = ["DIVERGED_EXIT_CODE", "PlantNode", "main"]

THROTTLE_S = 1.0
"""At most one error line per second for a stream of bad commands."""
FLUSH_TIMEOUT_S = 5.0
"""How long the plant waits at its end for reliable readers to take the last states, s.
A lockstep run publishes 200 states in 0.2 s; a recorder starved of CPU on a busy
2-core machine took more than 1 s to acknowledge the last of them (CI lost 56 to the
plant's exit). Waiting costs nothing when every reader keeps up."""
START_POLL_S = 0.01
"""How often lockstep checks for its subscribers before the first state (wall clock)."""


class PlantNode(Node):
    """The simulated arm as a ROS 2 node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(PLANT_NODE)
        # Dynamically typed, so a YAML that works offline (``rate: 100`` for a double)
        # works here too; read once, at start (the specs are read-only).
        settings = plant_settings(declared_values(self, PLANT_SCHEMA, dynamic_typing=True))
        self._session = session = PlantSession(settings)
        arm = session.simulator.arm
        # A driver reports every joint of the robot: the locked ones too, at rest, with
        # no effort interface (NaN, as joint_state_broadcaster fills a missing one).
        self._published_names = list(arm.joint_names) + list(arm.locked_joints)
        self._locked_position = list(arm.locked_joints.values())
        self._locked_velocity = [0.0] * len(arm.locked_joints)
        self._locked_effort = [float("nan")] * len(arm.locked_joints)
        # One message, refilled each step: the names are set once, the float64[] fields
        # as array.array (the message's own type for them: no per-element checks).
        self._state_msg = JointState(name=self._published_names)
        self._clock_msg = ClockMsg()
        self.exit_code: int | None = None
        """main()'s exit code once the run ended (PlantEnd.exit_code); None while it runs."""

        # Reliable, as forward_command_controller's subscription (SystemDefaultsQoS): a
        # best-effort command publisher does not match (rclpy logs the incompatible QoS).
        self._command_qos = reliable = QoSProfile(depth=10,
                                                  reliability=ReliabilityPolicy.RELIABLE)
        # A deep history: a reliable reader that lags (a recorder at 1 kHz) still gets
        # every state; readers that want only the newest (the controller) say so.
        self._state_pub = self.create_publisher(
            JointState, JOINT_STATES_TOPIC,
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self._clock_pub = (self.create_publisher(ClockMsg, CLOCK_TOPIC, QoSProfile(depth=1))
                           if settings["publish_clock"] else None)
        self._command_sub = self.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                                     self._on_command, reliable)
        self._parameters_pub = self.create_publisher(
            String, f"~/{PARAMETERS}", keep_last_qos(1, reliable=True, transient_local=True))
        self._parameters_pub.publish(String(data=parameters_yaml(PLANT_NODE, settings)))
        # The plant as time source must not wait for sim time: its timers run on
        # steady time; on the node clock, the timer's clock also stamps the states.
        self._steady = steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._names_ns = 0  # steady time of the last look at the command publishers' names
        self._timer_clock = steady if session.sim_time_source else self.get_clock()
        if session.sim_time_source and self.get_parameter("use_sim_time").value:
            # The source of sim time does not follow it: rclpy's time source would
            # subscribe to our own /clock, and each subscriber costs the publish of
            # every step (about 75 us each in a lockstep run here).
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
            self.get_logger().info("the plant is the time source (/clock): use_sim_time "
                                   "ignored, its own clock is the steady clock")
        if session.lockstep:
            # Polls for subscribers before the start, then is the watchdog that
            # republishes a state nobody answered.
            self._timer = self.create_timer(START_POLL_S, self._on_lockstep_timer, clock=steady)
        else:
            self._timer = self.create_timer(session.period_ns * 1e-9, self._on_tick,
                                            clock=self._timer_clock)
        mode = "lockstep" if session.lockstep else "wall clock"
        self.get_logger().info(
            f"{arm.name}: {arm.n_joints} joints {list(arm.joint_names)}, commands for "
            f"{list(session.command_joints)}, {settings['rate']:g} Hz, {mode}"
            + (f", stops at {settings['stop_after']:g} s" if session.last_state is not None
               else ""))
        if session.holds_last_command:
            self.get_logger().warning(
                "command_timeout 0: the last command is held until a new one comes, as a "
                "JointGroupEffortController holds it: if the controller dies, its last effort "
                "stays applied (a positive command_timeout zeroes it)")
        if not session.exclusive_command:
            self.get_logger().info("exclusive_command false: commands from any number of "
                                   f"publishers on {COMMAND_TOPIC} are applied")
        if not session.lockstep:
            # its timer runs in the main thread: as a real driver's control thread
            realtime.run_first(settings["thread_priority"], logger=self.get_logger(),
                               what="main and middleware threads")

    def _now_ns(self) -> int:
        return self._timer_clock.now().nanoseconds

    # -- commands ------------------------------------------------------------------------

    def _check_command_publishers(self) -> None:
        """Report the command topic's matched publishers to the session, log a change.

        The names come from the graph, queried when the count changes and, while
        refusing, once per THROTTLE_S (a new node's name may reach the graph later
        than its publisher matches).
        """
        count = self._command_sub.get_publisher_count()
        claim = self._session.claim
        if count == claim.publishers and not claim.refusing:
            return  # the common case, without a clock read
        now_ns = self._steady.now().nanoseconds
        stale = claim.refusing and now_ns - self._names_ns > THROTTLE_S * 1e9
        if count == claim.publishers and not stale:
            return
        self._names_ns = now_ns
        names = [f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                 for info in self.get_publishers_info_by_topic(COMMAND_TOPIC)
                 if qos_check_compatible(info.qos_profile, self._command_qos)[0]
                 is not QoSCompatibility.ERROR]  # as the count: a best-effort one is not
        change = self._session.on_command_publishers(count, names)
        if change is not None and change.refusing:
            self.get_logger().error(f"refusing commands: {self._describe_claim(change)}")
        elif change is not None:
            self.get_logger().info(
                f"accepting commands again: {change.publishers} publisher(s) on {COMMAND_TOPIC} "
                f"({', '.join(change.names) or 'none'})")

    @staticmethod
    def _describe_claim(claim: CommandClaim) -> str:
        return (f"{claim.publishers} publishers on {COMMAND_TOPIC} "
                f"(nodes: {', '.join(claim.names) or 'not on the graph yet'}), only one "
                "controller may command the arm (exclusive_command)")

    def _on_command(self, msg: Float64MultiArray) -> None:
        self._check_command_publishers()
        result = self._session.on_command(msg.data, self._now_ns())
        if result.kind is CommandKind.REFUSED:
            claim = self._describe_claim(self._session.claim)
            self.get_logger().warning(f"command refused: {claim}",
                                      throttle_duration_sec=THROTTLE_S)
            return
        if result.kind is CommandKind.WRONG_LENGTH:
            self.get_logger().error(
                f"command dropped: {len(msg.data)} values for "
                f"{len(self._session.command_joints)} joints (data[i] is for joints[i]); "
                "keeping the previous command", throttle_duration_sec=THROTTLE_S)
            return
        if result.kind is CommandKind.NON_FINITE:
            self.get_logger().error(
                f"command dropped: non-finite values {list(msg.data)}; keeping the previous "
                "command", throttle_duration_sec=THROTTLE_S)
            return
        if result.clamping:
            assert result.requested is not None, "a clamped command was not dropped"
            self.get_logger().warning(
                f"clamping the command {result.requested.tolist()} to the effort limits "
                f"{self._session.simulator.arm.effort_limits.tolist()} N m")
        if result.kind is CommandKind.IGNORED:
            self.get_logger().debug("lockstep: command ignored, not an answer to the last state")
        if result.resumed:
            self.get_logger().info("commands are back: applying them again")
        self._publish_or_end(result.state, result.end)

    # -- time ----------------------------------------------------------------------------

    def _on_tick(self) -> None:
        tick = self._session.tick(self._now_ns(), self._state_pub.get_subscription_count())
        if tick.timed_out_ns is not None:
            refusing = (f" (refusing the commands of {self._session.claim.publishers} "
                        "publishers)" if self._session.claim.refusing else "")
            self.get_logger().warning(f"no command for {tick.timed_out_ns * 1e-9:.3g} s"
                                      f"{refusing}: applying zero effort, as a driver would")
        if tick.late_step_ns is not None:
            self.get_logger().warning(
                f"tick {tick.late_step_ns * 1e-6:.1f} ms after the last: simulating "
                f"{MAX_STEP_PERIODS} periods", throttle_duration_sec=THROTTLE_S)
        self._publish_or_end(tick.state, tick.end)

    def _on_lockstep_timer(self) -> None:
        self._check_command_publishers()
        subscribers = self._state_pub.get_subscription_count()
        commanders = self._command_sub.get_publisher_count()
        poll = self._session.poll_lockstep(self._now_ns(), subscribers, commanders)
        if poll.started:
            self.get_logger().info(f"lockstep start: {subscribers} joint state "
                                   f"subscriber(s), {commanders} command publisher(s)")
        elif poll.state is not None:
            self.get_logger().warning(
                f"lockstep: no command for state {poll.state.index} "
                f"(t = {poll.state.stamp_ns * 1e-9:.3f} s) within "
                f"{self._session.watchdog_ns * 1e-9:g} s: publishing it again",
                throttle_duration_sec=THROTTLE_S)
        self._publish_or_end(poll.state, None)

    # -- output --------------------------------------------------------------------------

    def _publish_or_end(self, state: PlantState | None, end: PlantEnd | None) -> None:
        if end is not None:
            self._end(end)
        elif state is not None:
            self._publish(state)

    def _end(self, end: PlantEnd) -> None:
        if end.kind is EndKind.DIVERGED:
            self.get_logger().fatal(f"the arm diverged (non-finite state) at "
                                    f"t = {end.time_ns * 1e-9:.3f} s: stopping")
        else:
            self.get_logger().info(
                f"stop_after reached: {end.states} states in "
                f"{end.states * self._session.period_ns * 1e-9:.3f} s of simulated time")
        self._timer.cancel()
        self.exit_code = end.exit_code

    def _publish(self, state: PlantState) -> None:
        msg = self._state_msg
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = ns_to_stamp_fields(state.stamp_ns)
        if self._clock_pub is not None:
            clock = self._clock_msg.clock
            clock.sec, clock.nanosec = stamp.sec, stamp.nanosec
            self._clock_pub.publish(self._clock_msg)
        measured = state.measurement
        msg.position = array.array("d", measured.position.tolist() + self._locked_position)
        msg.velocity = array.array("d", measured.velocity.tolist() + self._locked_velocity)
        msg.effort = array.array("d", measured.effort.tolist() + self._locked_effort)
        self._state_pub.publish(msg)

    def flush(self) -> None:
        """Let reliable readers (a recorder) take the last states before the node goes."""
        if self.context.ok() and not self._state_pub.wait_for_all_acked(
                Duration(seconds=FLUSH_TIMEOUT_S)):
            self.get_logger().warning(
                f"a reliable reader of the joint states (a recorder?) did not acknowledge "
                f"the last ones within {FLUSH_TIMEOUT_S:g} s: it may miss them")


def main(args: list[str] | None = None) -> int:
    """The ``plant_node`` executable; exit status :func:`run_node`'s, or DIVERGED_EXIT_CODE."""
    transport = middleware.prefer_udp_transport()  # before rclpy.init
    if transport:
        rclpy.logging.get_logger(PLANT_NODE).info(transport)
    return run_node(PlantNode, name=PLANT_NODE, cannot_start="cannot start", args=args,
                    done=lambda node: node.exit_code is not None,
                    before_shutdown=PlantNode.flush,
                    exit_code=lambda node: node.exit_code or 0)


if __name__ == "__main__":
    raise SystemExit(main())
