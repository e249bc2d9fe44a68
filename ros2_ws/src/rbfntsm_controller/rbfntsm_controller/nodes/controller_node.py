"""The controller as a ROS 2 lifecycle node: joint states in, effort commands out.

It speaks joint_trajectory_controller's interfaces (``~`` is the node name,
``rbfntsm_controller``), so MoveIt and the ``ros2`` tools drive it as they drive JTC:

- ``joint_states_topic`` (/joint_states, sensor_msgs/JointState, BEST_EFFORT: matches
  either kind of publisher): feedback, read by joint name; extra joints are ignored.
- ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory) and ``~/follow_joint_trajectory``
  (control_msgs/action/FollowJointTrajectory): the reference, with JTC's rules
  (:mod:`rbfntsm_controller.trajectory`, :mod:`rbfntsm_controller.execution`), bounded
  in size; each verdict on ``~/trajectory_status`` (rbfntsm_msgs/TrajectoryStatus, latched).
- ``~/query_state`` (control_msgs/srv/QueryTrajectoryState): the reference at a time.
- ``command_topic`` (/effort_controller/commands, std_msgs/Float64MultiArray):
  efforts in ``joints`` order, one per valid joint state, while active.
- ``~/controller_state`` (control_msgs/msg/JointTrajectoryControllerState) and
  ``~/law_state`` (rbfntsm_msgs/LawState): each step's reference, feedback, error,
  effort and the law's internals.
- ``~/parameters`` (std_msgs/String, latched): the parameters in effect as a parameter
  YAML, at configuration and after each retune (the recorder stores them with a run).
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the controller's health.

Lifecycle (rclpy.lifecycle, as a ros2_control controller): *configure* builds the
session (limits resolved, effort limits required), *activate* claims the command
topic and holds the measured position, *deactivate* commands zero effort (as
JointGroupEffortController) and releases it. With ``autostart`` (default) the node
configures and activates itself, so ``ros2 run`` just works.

The control path runs in a thread of its own (:mod:`.control_loop`); this node's
callbacks (trajectories, goals, parameters, services) prepare their work here and
hand the constant-time rest to it. The trajectory topic, the action server and the
status topic are served by a second process, the intake (:mod:`.intake_node`,
``<name>_intake``): rclpy's deserialisation of a goal holds the interpreter, and in
this process that would delay the control loop. The intake sends each trajectory
and goal as arrays, checked and prepared with this node's parameters; here they are
started (or prepared again, if a retune came meanwhile). No control logic here: the
session (:class:`~rbfntsm_controller.session.ControllerSession`) decides, as in
replay.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence

import rclpy.logging
from control_msgs.srv import QueryTrajectoryState
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from ..conversions import stamp_to_ns
from ..errors import ParameterError, RbfntsmError
from ..execution import GoalEvent, Outcome
from ..names import (
    CONTROLLER_NODE,
    CONTROLLER_STATE,
    FOLLOW_JOINT_TRAJECTORY,
    LAW_STATE,
    PARAMETERS,
    QUERY_STATE,
    TRAJECTORY,
    TRAJECTORY_STATUS,
)
from ..params import ControllerParams, controller_schema, from_parameters
from ..session import ControllerSession, PreparedGoal
from ..trajectory_status import TrajectoryStatus
from . import gc_pauses, middleware, realtime
from .control_loop import ControlLoop, LoopTopics
from .controller_diagnostics import (
    DIAGNOSTICS_TOPIC,
    diagnostic_array,
    health_status,
    intake_status,
)
from .controller_messages import doubles
from .intake_link import (
    Feedback,
    GoalsEnded,
    Params,
    Request,
    StartRequest,
    TrajectoryRequest,
)
from .intake_process import IntakeProcess
from .message_types import keep_last_qos
from .runner import run_node
from .schema_parameters import declared_values, fill_unset_parameters

INTAKE_PERIOD_S = 0.005
"""How often the intake's requests are taken and the goals the control loop ended
are finished and logged, s."""
JOB_TIMEOUT_S = 5.0
PREPARED_GOALS = 8
"""Goals prepared and not yet started that are kept (a goal starts right after it
is accepted; more would be a client that never completes the handshake)."""

# Late joiners (`ros2 topic echo`, a recorder) get the parameters in effect.
LATCHED_QOS = keep_last_qos(1, reliable=True, transient_local=True)

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class ControllerNode(LifecycleNode):
    """Raises ParameterError (or rclpy's ParameterException) for invalid parameters, and,
    with ``autostart``, when it cannot configure (no effort limits, say).
    """

    def __init__(self) -> None:
        super().__init__(CONTROLLER_NODE)
        self._params: ControllerParams = from_parameters(
            declared_values(self, controller_schema()))
        schema = controller_schema(self._params.joints)
        self._schema_names = frozenset(spec.name for spec in schema)
        fill_unset_parameters(self, schema, self._params.values)
        self._session: ControllerSession | None = None
        self._loop: ControlLoop | None = None
        self._configure_error = ""
        self._events: queue.SimpleQueue[GoalEvent] = queue.SimpleQueue()
        self._prepared: OrderedDict[int, PreparedGoal] = OrderedDict()
        self._generation = 0  # of the parameters the intake has (intake_link.Params)

        self._parameters_pub = self.create_publisher(String, f"~/{PARAMETERS}", LATCHED_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_service(QueryTrajectoryState, f"~/{QUERY_STATE}", self._on_query_state)
        self._intake = IntakeProcess(self._intake_settings(), logger=self.get_logger())
        # steady: the intake's requests are taken while sim time stands still (a bag's
        # pre-roll holds /clock until the trajectory is taken)
        self.create_timer(INTAKE_PERIOD_S, self._take_intake,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0 / self._params["action_monitor_rate"], self._send_feedback)
        self.create_timer(self._params["diagnostics_period"], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self._params["autostart"]:
            if self.trigger_configure() is not SUCCESS:
                self._intake.stop()
                raise ParameterError(self._configure_error)
            self.trigger_activate()
        else:
            self.get_logger().info("unconfigured (autostart false): waiting for configure")

    # -- lifecycle ---------------------------------------------------------------------

    @property
    def lifecycle_state(self) -> str:
        """unconfigured, inactive, active or finalized."""
        return str(self._state_machine.current_state[1])

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the session and the control loop; FAILURE without effort limits."""
        try:
            session = ControllerSession(self._params)
            session.require_effort_limits()
        except RbfntsmError as exc:
            self._configure_error = str(exc)
            self.get_logger().error(f"cannot configure: {exc}")
            return FAILURE
        self._session = session
        self._params = params = session.params  # effort limits from the URDF filled in
        topics = LoopTopics(
            joint_states=self.resolve_topic_name(params["joint_states_topic"]),
            command=self.resolve_topic_name(params["command_topic"]),
            controller_state=self.resolve_topic_name(f"~/{CONTROLLER_STATE}"),
            law_state=self.resolve_topic_name(f"~/{LAW_STATE}"))
        self._loop = ControlLoop(
            self.context, f"{self.get_name()}_loop", self.get_namespace(), session, topics,
            use_sim_time=bool(self.get_parameter("use_sim_time").value), events=self._events)
        # The main thread and the intake link's reader take the interpreter the loop
        # needs: preempted by an ordinary process while they hold it, they would hold
        # the loop (realtime: priority inversion). Threads they start later (another
        # intake's reader) take their policy.
        threads = [threading.main_thread().native_id, self._intake.reader_thread_id]
        realtime.run_threads_at(realtime.interpreter_priority(params["thread_priority"]),
                                [thread for thread in threads if thread is not None],
                                logger=self.get_logger(), what="main and intake link threads")
        self._publish_parameters()
        self._send_params()
        gc_pauses.settle()
        limits = session.limits
        self.get_logger().info(
            f"configured: law {params.law} on joints {list(params.joints)}, effort limits "
            f"{limits.effort.tolist()} N m, {topics['joint_states']} -> {topics['command']}")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Claim the command topic and hold the measured position."""
        assert self._loop is not None, "activated after configure"
        self._loop.activate()
        self.get_logger().info(
            f"active: holding the first measured position until a trajectory arrives on "
            f"{self.resolve_topic_name(f'~/{TRAJECTORY}')} or "
            f"{self.resolve_topic_name('~/follow_joint_trajectory')}")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Zero effort and release the command topic."""
        self._deactivate("controller deactivated: zero effort", "deactivated")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the control loop and forget the session."""
        self._shutdown_loop()
        gc_pauses.thaw()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """As :meth:`stop`."""
        self.stop()
        return SUCCESS

    def _deactivate(self, reason: str, what: str) -> None:
        if self._loop is None or not self._loop.active:
            return
        acked = self._loop.deactivate(reason)
        self._finish_events()
        # A subscriber that exited first (the plant at the end of a run) never acknowledges.
        self.get_logger().info(
            f"{what} with zero effort, command topic released"
            + ("" if acked else " (zero not acknowledged by every subscriber within 1 s: one "
                                "may have exited)")
            + f"; {self._loop.steps.summary()}")

    def _shutdown_loop(self) -> None:
        if self._loop is not None:
            self._loop.shutdown()
        self._loop = None
        self._session = None

    def stop(self) -> None:
        """Zero effort, as JointGroupEffortController on deactivation; call before shutdown."""
        if not self.context.ok():  # shut down from outside: nothing can be published
            self._intake.stop()
            return
        self._deactivate("controller stopped: zero effort", "stopped")
        self._intake.stop()  # after the goals' ends went to it
        self._shutdown_loop()

    # -- what the control loop ended ---------------------------------------------------

    def _finish_events(self) -> None:
        events: list[GoalEvent] = []
        while True:
            try:
                events.append(self._events.get_nowait())
            except queue.Empty:
                break
        for event in events:
            what = f"goal {event.goal_id[:8]}" if event.goal_id else "trajectory"
            line = f"{what} {event.outcome.value} ({event.error_code}): {event.message}"
            if event.outcome is Outcome.SUCCEEDED:
                self.get_logger().info(line)
            else:
                self.get_logger().warning(line)
        ended = tuple(event for event in events if event.goal_id)
        if ended:
            self._intake.send(GoalsEnded(ended))

    def _publish_diagnostics(self) -> None:
        session = self._session
        health = None if session is None else session.health(time.monotonic_ns())
        status = health_status(self.get_name(), health, lifecycle_state=self.lifecycle_state)
        intake = intake_status(self.get_name(), up=self._intake.up,
                               restarts=self._intake.restarts, pid=self._intake.pid)
        self._diagnostics_pub.publish(diagnostic_array(self.get_clock().now().to_msg(),
                                                       [status, intake]))

    # -- trajectories ------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _not_ready(self, now_ns: int) -> TrajectoryStatus | None:
        if self._loop is not None and self._loop.active:
            return None
        return TrajectoryStatus(False, f"the controller is {self.lifecycle_state}, not active",
                                now_ns)

    def _intake_settings(self) -> dict[str, object]:
        return {
            "name": f"{self.get_name()}_intake", "namespace": self.get_namespace(),
            "trajectory_topic": self.resolve_topic_name(f"~/{TRAJECTORY}"),
            "action": self.resolve_topic_name(f"~/{FOLLOW_JOINT_TRAJECTORY}"),
            "status_topic": self.resolve_topic_name(f"~/{TRAJECTORY_STATUS}"),
            "use_sim_time": bool(self.get_parameter("use_sim_time").value),
            **{key: self._params[key] for key in ("max_trajectory_points",
                                                  "max_trajectory_joints",
                                                  "action_monitor_rate")}}

    def _take_intake(self) -> None:
        if self._intake.lost():
            self._intake_lost()
            self._send_params()
        for seq, request in self._intake.requests():
            self._intake.reply(seq, self._answer(seq, request))
        self._finish_events()

    def _intake_lost(self) -> None:
        """The goals the intake served have no client any more: the one executed is
        canceled (the arm holds its measured position).
        """
        session, loop = self._session, self._loop
        self._prepared.clear()
        if session is None or loop is None:
            return
        goal_id = session.active_goal
        if goal_id is not None and loop.run(lambda: session.cancel(goal_id), JOB_TIMEOUT_S):
            self.get_logger().warning(f"goal {goal_id[:8]} canceled, holding the measured "
                                      "position: its action server went with the intake")

    def _answer(self, seq: int, request: Request) -> TrajectoryStatus | None:
        if isinstance(request, TrajectoryRequest):
            return self._take_trajectory(seq, request)
        if isinstance(request, StartRequest):
            prepared = self._prepared.pop(request.token, None)
            status = (self.start_goal(prepared, request.goal_id) if prepared is not None else
                      TrajectoryStatus(False, "the goal's preparation was dropped: more than "
                                       f"{PREPARED_GOALS} goals were prepared since",
                                       self._now_ns(), code="INVALID_GOAL"))
            self._log_verdict(status, "goal", request.goal_id)
            return status
        cancel = self.cancel_goal(request.goal_id)
        if cancel is not None:
            self._log_verdict(cancel, "cancel", request.goal_id)
        return cancel

    def _take_trajectory(self, seq: int, request: TrajectoryRequest) -> TrajectoryStatus:
        """Check a trajectory and start it (topic), or prepare a goal under ``seq``, as of
        its receipt (the time replay gives it: the status's stamp).
        """
        now_ns = request.received_ns or self._now_ns()  # 0: sim time, stamped here
        topic = request.source == "topic"
        status = self._not_ready(now_ns)
        if status is None:
            assert self._session is not None and self._loop is not None
            session = self._session
            if request.error is not None:
                reason, code = request.error
                status = TrajectoryStatus(False, reason, now_ns, code=code,
                                          after_state_ns=session.last_state_ns)
            else:
                prepared = request.prepared
                if prepared is None or request.generation != self._generation:
                    # prepared with other parameters (a retune came meanwhile), or none
                    prepared = session.prepare_trajectory(request.trajectory, now_ns,
                                                          goal=request.goal)
                if not isinstance(prepared, PreparedGoal):
                    status = prepared._replace(after_state_ns=session.last_state_ns)
                elif topic:
                    status = self._loop.run(lambda: session.start_trajectory(prepared),
                                            JOB_TIMEOUT_S)
                else:
                    self._prepared[seq] = prepared
                    while len(self._prepared) > PREPARED_GOALS:
                        self._prepared.popitem(last=False)
                    status = prepared.status
        if topic or not status.accepted:  # an accepted goal is logged when it starts
            self._log_verdict(status, "trajectory" if topic else "goal", "")
        return status

    def start_goal(self, prepared: PreparedGoal, goal_id: str) -> TrajectoryStatus:
        """Run a prepared goal in the control loop; its final status."""
        session, loop = self._session, self._loop
        if session is None or loop is None or not loop.active:
            return TrajectoryStatus(False, f"the controller is {self.lifecycle_state}",
                                    self._now_ns())
        return loop.run(lambda: session.start_trajectory(prepared, goal_id=goal_id),
                        JOB_TIMEOUT_S)

    def cancel_goal(self, goal_id: str) -> TrajectoryStatus | None:
        """Cancel the goal if it is the one executed: its status, else None."""
        session, loop = self._session, self._loop
        if session is None or loop is None:
            return None
        if not loop.run(lambda: session.cancel(goal_id), JOB_TIMEOUT_S):
            return None
        return TrajectoryStatus(True, "canceled: holding the measured position", self._now_ns(),
                                after_state_ns=session.last_state_ns)

    def _send_feedback(self) -> None:
        session, loop = self._session, self._loop
        if session is None or loop is None or session.active_goal is None:
            return
        feedback = loop.feedback()
        if feedback is not None:
            self._intake.send(Feedback(serialize_message(feedback)))

    def _log_verdict(self, status: TrajectoryStatus, what: str, goal_id: str) -> None:
        if not status.accepted:
            self.get_logger().warning(f"{what} rejected ({status.code}): {status.reason}")
        elif what == "cancel":
            self.get_logger().info(f"goal {goal_id[:8]} {status.reason}")
        else:
            self.get_logger().info(
                f"{what} accepted: {status.points} points over {status.duration:.3f} s "
                f"for {list(status.joints)}, starting in "
                f"{((status.start_ns or status.stamp_ns) - status.stamp_ns) * 1e-9:.3f} s")

    def _on_query_state(self, request: QueryTrajectoryState.Request,
                        response: QueryTrajectoryState.Response) -> QueryTrajectoryState.Response:
        response.name = list(self._params.joints)
        session, loop = self._session, self._loop
        time_ns = stamp_to_ns(request.time)
        reference = None if session is None or loop is None else loop.run(
            lambda: session.reference_at(time_ns), JOB_TIMEOUT_S)
        response.success = reference is not None
        if reference is not None:
            response.position = doubles(reference.position)
            response.velocity = doubles(reference.velocity)
            response.acceleration = doubles(reference.acceleration)
        else:
            response.message = ("no trajectory is running, or the time is outside it "
                                "(before its start or after its end)")
        return response

    def _send_params(self) -> None:
        """The parameters in force to the intake, which prepares trajectories with them."""
        if self._session is None:
            return
        self._generation += 1
        self._intake.send(Params(self._generation, self._params))

    def _publish_parameters(self) -> None:
        self._parameters_pub.publish(String(data=self._params.to_yaml()))

    # -- live retuning -----------------------------------------------------------------

    def _on_set_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        # use_sim_time and other rclpy parameters pass; read-only ones never get here.
        changes = {p.name: p.value for p in parameters if p.name in self._schema_names}
        if not changes:
            return SetParametersResult(successful=True)
        session, loop = self._session, self._loop
        try:
            if session is None or loop is None:  # not configured: checked, used at configure
                params = self._params.with_values(changes)
            else:
                retune = session.prepare_retune(changes)  # here: the TDE check takes ms
                params = loop.run(lambda: session.apply_retune(retune), JOB_TIMEOUT_S)
        except RbfntsmError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._params = params
        self._publish_parameters()
        self._send_params()
        self.get_logger().info(
            "retuned: " + ", ".join(f"{name} = {params[name]}" for name in sorted(changes)))
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> int:
    """The ``controller_node`` executable (exit status: see :func:`run_node`)."""
    transport = middleware.prefer_udp_transport()  # before rclpy.init
    if transport:
        rclpy.logging.get_logger(CONTROLLER_NODE).info(transport)
    return run_node(ControllerNode, name=CONTROLLER_NODE, cannot_start="invalid parameters",
                    args=args, before_shutdown=ControllerNode.stop)


if __name__ == "__main__":
    raise SystemExit(main())
