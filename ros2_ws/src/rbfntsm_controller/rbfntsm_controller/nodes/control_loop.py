"""The controller's control path: joint states in, efforts out, in a thread of its own.

Nothing else runs here, so no other message delays a joint state: trajectories and
goals are taken (deserialised, checked, prepared) by the controller's intake process,
parameter sets and services by the controller node in the main thread, and only their
constant-time last step runs here, as a *job* (:meth:`ControlLoop.submit`). The loop
is a second node, ``<controller>_loop``, spun by its own EventsExecutor (an executor
serves one node set, and the EventsExecutor is the one fast enough at 1 kHz); its
topics carry the controller's names (``/rbfntsm_controller/controller_state``),
resolved by the controller node. The joint-state subscription is BEST_EFFORT, depth 1: it matches
RELIABLE and BEST_EFFORT drivers alike, and a state queued behind a slow step is
worth nothing.

The command publisher exists only while the controller is active: an inactive
controller does not claim the command topic (a strict driver refuses commands while
two publishers are matched).
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

import numpy as np
from control_msgs.msg import JointTrajectoryControllerState
from rbfntsm_msgs.msg import LawState
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core import CoreOutput
from ..execution import GoalEvent
from ..session import ControllerSession, StepKind, reason_kind
from . import realtime
from .controller_messages import ControllerStateMessages, StatePublishRate

STATE_CHECK_PERIOD_S = 0.02
"""How often the state timeout and the job queue are checked (steady clock), s."""
SPIN_SLICE_S = 0.05
SWITCH_INTERVAL_S = 0.0002
"""The interpreter's thread switch interval: the main thread's Python work (a retune's
TDE check, starting a big trajectory) hands the GIL to a joint state within this."""
WARN_THROTTLE_S = 1.0
ZERO_ACK_TIMEOUT_S = 1.0

JOINT_STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
# A reliable keep-last writer retransmits only what its history still holds: with 10,
# a recorder lagging 10 steps behind (a busy machine, 500 Hz) silently loses commands
# and controller states, and a bag that misses commands cannot be replayed. 1 s at 1 kHz.
OUTPUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

T = TypeVar("T")


class ReasonThrottle:
    """At most one log line per kind of fault and interval, counting the ones left out.

    rclpy's throttling is per call site: one bad stream (a missing joint) would hide
    another (a stale stamp). The kind is the reason with its numbers taken out.
    """

    def __init__(self, interval_s: float) -> None:
        self._interval_ns = round(interval_s * 1e9)
        self._last: dict[str, tuple[int, int]] = {}  # kind -> (logged at, left out since)

    def admit(self, reason: str) -> str | None:
        """The line to log now, or None to stay quiet."""
        kind = reason_kind(reason)
        now = time.monotonic_ns()
        logged_at, left_out = self._last.get(kind, (None, 0))
        if logged_at is not None and now - logged_at < self._interval_ns:
            self._last[kind] = (logged_at, left_out + 1)
            return None
        self._last[kind] = (now, 0)
        return reason + (f" ({left_out} more like it since)" if left_out else "")


class StepTimer:
    """For the shutdown log: the joint-state callback's receipt-to-command time, and how
    old each state was when its callback began (its stamp to the wall clock: the
    transport and any wait for this process's turn; only when both are wall-clock time
    and the age is plausible, so not under sim time).
    """

    AGE_BIN_NS = 50_000
    AGE_BINS = 2000  # up to 100 ms; older states count in the last bin
    LATE_NS = 1_000_000
    """A state this old at its callback's start is counted late (issue 9's bound)."""

    def __init__(self) -> None:
        self.count = 0
        self.total_ns = 0
        self.max_ns = 0
        self._ages = np.zeros(self.AGE_BINS, dtype=np.int64)
        self._max_age_ns = 0

    def add(self, elapsed_ns: int, age_ns: int | None = None) -> None:
        """Count one step that took ``elapsed_ns``, of a state ``age_ns`` old at its
        callback's start, ns.
        """
        self.count += 1
        self.total_ns += elapsed_ns
        self.max_ns = max(self.max_ns, elapsed_ns)
        if age_ns is not None and 0 <= age_ns < 10_000_000_000:
            self._ages[min(age_ns // self.AGE_BIN_NS, self.AGE_BINS - 1)] += 1
            self._max_age_ns = max(self._max_age_ns, age_ns)

    def age_percentile_us(self, percent: float) -> float | None:
        """The state age at the callback that ``percent`` % of the steps stayed within,
        us (to the bin's upper edge, 50 us), None without wall-clock stamps.
        """
        total = int(self._ages.sum())
        if not total:
            return None
        index = int(np.searchsorted(np.cumsum(self._ages), total * percent / 100.0))
        return (index + 1) * self.AGE_BIN_NS / 1e3

    def summary(self) -> str:
        """Count, mean and max of the steps (and the state ages), for the log."""
        if not self.count:
            return "no control steps"
        line = (f"{self.count} control steps, joint state -> command "
                f"mean {self.total_ns / self.count / 1e3:.0f} us, max {self.max_ns / 1e3:.0f} us")
        median, p99 = self.age_percentile_us(50), self.age_percentile_us(99)
        if median is not None and p99 is not None:
            late = int(self._ages[self.LATE_NS // self.AGE_BIN_NS:].sum())
            line += (f"; state age at the callback median {median:.0f} us, p99 {p99:.0f} us, "
                     f"max {self._max_age_ns / 1e3:.0f} us, over 1 ms {late} of "
                     f"{int(self._ages.sum())}")
        return line


class LoopTopics(dict[str, str]):
    """Absolute topic names of the loop: ``joint_states``, ``command``,
    ``controller_state``, ``law_state`` (resolved by the controller node).
    """


class ControlLoop:
    """The control path of one configured controller (see the module docstring).

    Args:
        context: the controller node's context.
        name: the loop node's name.
        namespace: the controller node's namespace.
        session: the controller's session (the loop is its only writer).
        topics: :class:`LoopTopics`.
        use_sim_time: as the controller node.
        events: where the session's goal events go (the controller node finishes goals).
    """

    def __init__(self, context: Context, name: str, namespace: str,
                 session: ControllerSession, topics: LoopTopics, *, use_sim_time: bool,
                 events: queue.SimpleQueue[GoalEvent]) -> None:
        self.session = session
        self._events = events
        self._sim_time = use_sim_time
        # Global arguments (a `-r __node:=` remap) are the controller node's: the loop
        # takes its resolved names instead.
        self.node = Node(name, namespace=namespace, context=context,
                         use_global_arguments=False, start_parameter_services=False,
                         parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        self._logger = self.node.get_logger()
        # rclpy's Clock.now() reads this handle and wraps the ns in a Time (3.5 us of
        # its 4.6); the loop reads the handle as now() does and keeps the ns
        self._clock_handle = self.node.get_clock().handle
        self._topics = topics
        self._zero = Float64MultiArray(data=[0.0] * session.params.n_joints)
        self._messages = ControllerStateMessages(session.params.joints, session.params.law)
        # ~/controller_state at JTC's state_publish_rate: its publish and fill were a
        # sixth of a step (docs/benchmarks.md); ~/law_state stays one per step
        self._state_rate = StatePublishRate(session.params["state_publish_rate"],
                                            session.params["period"])
        self.last_output: CoreOutput | None = None
        self.steps = StepTimer()
        self._skip_log = ReasonThrottle(WARN_THROTTLE_S)
        self._jobs: queue.SimpleQueue[tuple[Callable[[], Any], Future[Any]]] = queue.SimpleQueue()
        self._command_pub: Any = None
        self._state_pub = self.node.create_publisher(
            JointTrajectoryControllerState, topics["controller_state"], OUTPUT_QOS)
        self._law_state_pub = self.node.create_publisher(LawState, topics["law_state"],
                                                         OUTPUT_QOS)
        # Raw: the session reads the CDR bytes (joint_state_cdr); rclpy's deserialisation
        # into a JointState object cost more than the rest of reading it
        self.node.create_subscription(JointState, topics["joint_states"], self._on_joint_state,
                                      JOINT_STATE_QOS, raw=True)
        # Steady clock: feedback loss must be noticed even when sim time stops with it.
        self.node.create_timer(STATE_CHECK_PERIOD_S, self._on_timer,
                               clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._executor = EventsExecutor(context=context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=name, daemon=True)
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._thread.start()
        assert self._thread.native_id is not None, "set once start() returns"
        realtime.run_first(session.params["thread_priority"], logger=self._logger,
                           what="control loop and middleware threads",
                           thread_id=self._thread.native_id)

    # -- the main thread's side ----------------------------------------------------------

    def submit(self, job: Callable[[], T]) -> Future[T]:
        """Run ``job`` in the loop's thread between two joint states (within
        :data:`STATE_CHECK_PERIOD_S`); its result or exception in the future.
        """
        future: Future[T] = Future()
        if not self._thread.is_alive():
            future.set_exception(RuntimeError("the control loop is not running"))
            return future
        self._jobs.put((job, future))
        return future

    def run(self, job: Callable[[], T], timeout: float = 5.0) -> T:
        """:meth:`submit` and wait for the result."""
        return self.submit(job).result(timeout=timeout)

    @property
    def active(self) -> bool:
        """Whether the loop commands (the controller is active)."""
        return self._command_pub is not None

    def activate(self) -> None:
        """Claim the command topic and hold the next measured position."""
        def activate() -> None:
            self.session.hold()
            self._command_pub = self.node.create_publisher(
                Float64MultiArray, self._topics["command"], OUTPUT_QOS)
        self.run(activate)

    def deactivate(self, reason: str) -> bool:
        """Zero effort (as JointGroupEffortController on deactivation), the trajectory
        aborted with ``reason``, the command topic released; whether every subscriber
        acknowledged the zero.
        """
        def deactivate() -> Any:
            publisher, self._command_pub = self._command_pub, None
            self.session.abort(reason)
            self._forward_events()
            if publisher is not None:
                publisher.publish(self._zero)
            return publisher
        publisher = self.run(deactivate)
        if publisher is None:
            return True
        acked = all([p.wait_for_all_acked(Duration(seconds=ZERO_ACK_TIMEOUT_S))
                     for p in (publisher, self._state_pub, self._law_state_pub)])
        self.node.destroy_publisher(publisher)
        return acked

    def shutdown(self) -> None:
        """Stop the thread and destroy the loop's node (after :meth:`deactivate`)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._executor.shutdown()
        self.node.destroy_node()

    # -- the loop's thread ---------------------------------------------------------------

    def _spin(self) -> None:
        while not self._stop.is_set() and self.node.context.ok():
            try:
                self._executor.spin_once(timeout_sec=SPIN_SLICE_S)
            except Exception as exc:
                if not self.node.context.ok():
                    return
                self._logger.error(f"control loop: {type(exc).__name__}: {exc}")

    def _run_jobs(self) -> None:
        while True:
            try:
                job, future = self._jobs.get_nowait()
            except queue.Empty:
                return
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(job())
            except Exception as exc:
                future.set_exception(exc)
            self._forward_events()

    def _forward_events(self) -> None:
        for event in self.session.drain_events():
            self._events.put(event)

    def _on_timer(self) -> None:
        self._run_jobs()
        if not self.active:
            return
        age = self.session.check_state_timeout(time.monotonic_ns())
        if age is None:
            return
        self._command_pub.publish(self._zero)
        self._logger.warning(
            f"no valid joint state for {age:.3f} s (state_timeout "
            f"{self.session.params['state_timeout']} s): published zero effort, dropped the "
            f"trajectory; waiting for joint states")
        self._forward_events()

    def _on_joint_state(self, msg: bytes | JointState) -> None:
        received_ns = time.perf_counter_ns()
        wall_ns = time.time_ns()
        if not self._jobs.empty():
            self._run_jobs()
        if not self.active:
            return
        with self._clock_handle:  # the node's clock (ROS time: sim time too), as now()
            now_ns = self._clock_handle.get_now().nanoseconds
        result = self.session.on_joint_state(msg, time.monotonic_ns(), now_ns=now_ns)
        kind = result.kind
        if kind is StepKind.COMMAND:
            assert result.effort is not None and result.output is not None, "a COMMAND"
            self._command_pub.publish(self._messages.command_cdr(result.effort))  # serialised
            self.steps.add(time.perf_counter_ns() - received_ns,
                           None if self._sim_time else wall_ns - result.output.stamp_ns)
            state_due = self._state_rate.due(result.output.stamp_ns)
            self._messages.fill(result.output, state=state_due)
            self.last_output = result.output
            # serialised in place (ControllerStateMessages): rclpy's conversion of the
            # objects was the dearest part of the step (docs/benchmarks.md's profile)
            if state_due:
                self._state_pub.publish(self._messages.state_cdr)
            self._law_state_pub.publish(self._messages.law_state_cdr)
        elif kind is StepKind.SKIPPED:
            line = self._skip_log.admit(f"joint state skipped: {result.reason}")
            if line:
                self._logger.warning(line)
            return
        else:  # FAULT, TRIP, SAFE: zero effort
            self._command_pub.publish(self._zero)
            if kind is StepKind.FAULT:
                self._logger.error(f"{result.reason}: published zero effort and dropped the "
                                   "trajectory; holding the next measured position",
                                   throttle_duration_sec=WARN_THROTTLE_S)
            elif kind is StepKind.TRIP:
                self._logger.error(f"{result.reason}: trajectory aborted, zero effort until "
                                   "a new trajectory is accepted")
        if result.restarted:
            self._logger.warning("joint states restarted (a new driver?): TDE memory reset, "
                                 "holding the measured position")
        elif result.resumed:
            self._logger.info("joint states are back: holding the measured position")
        if self.session.has_events:
            self._forward_events()

    def feedback(self) -> Any:
        """The FollowJointTrajectory feedback of the latest step, None before one."""
        return self._messages.fill_feedback() if self.last_output is not None else None
