"""The controller node's decisions, without rclpy: one code path for the node and replay.

:class:`ControllerSession` is what ``controller_node``'s callbacks call, and what
``rbfntsm-replay`` calls with the messages of a bag; the node only converts its
inputs (rclpy messages, its clocks) and publishes what the session returns. So a
recorded run replays through exactly the logic that produced it:

- :meth:`~ControllerSession.on_joint_state`: read the state by joint name, check it
  is plausible (:mod:`rbfntsm_controller.safety`), one control step. A state that
  cannot be used (a joint missing, a duplicate name, a non-finite value, a stamp that
  does not advance or is far in the future, a position or a jump the arm cannot
  have) is *skipped* with the reason: no command, and the controller's memory is
  untouched. A new stream of consistent states (a restarted driver) *restarts* the
  controller from the measured state. A non-finite torque is a *fault*; an arm that
  does not respond to its torque is a watchdog *trip*: both command zero effort and
  reset the controller (trajectory aborted), and after a trip the controller stays at
  zero effort (the *safe* state) until a new trajectory is accepted.
- :meth:`~ControllerSession.on_trajectory`: accept or reject a trajectory message
  at ``now_ns`` (the controller's clock on receipt) and say so as a
  :class:`~rbfntsm_controller.trajectory_status.TrajectoryStatus`; in two halves,
  :meth:`~ControllerSession.prepare_trajectory` (pure, off the control path) and
  :meth:`~ControllerSession.start_trajectory` (constant time).
- :meth:`~ControllerSession.check_state_timeout`: with no valid state for longer
  than ``state_timeout``, command zero effort once and reset.
- :meth:`~ControllerSession.retune`: new gains from the next step on; limits,
  timeouts and watchdog bounds are read-only, the law switches only while no
  trajectory runs, and with a URDF a new Mbar must keep TDE stable.

Messages are read by field name, so rclpy and rosbags messages both work; a joint state
may also come as its CDR bytes (the node's raw subscription), read to the same values.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from .conversions import JointStateReader, trajectory_from_msg
from .core import ControllerCore, CoreOutput, PreparedTrajectory, prepare_with
from .errors import InputError, NonFiniteOutputError, ParameterError, RbfntsmError, TrajectoryError
from .execution import Execution, GoalEvent, Outcome
from .joint_state_cdr import JointStateCdrReader
from .laws import DynamicsModel, Requirement, law_class
from .limits import JointLimits, resolve_limits
from .params import ControllerParams, controller_specs, from_parameters
from .safety import Plausibility, PlausibilitySettings, Verdict, WindupSettings, WindupWatch
from .tde_guard import TdeGuard
from .tolerances import Tolerances
from .trajectory import Reference
from .trajectory_status import TrajectoryStatus

MAX_NAME_LENGTH = 256
"""Characters of a joint name in a trajectory, at most."""


class StepKind(enum.StrEnum):
    """What the controller did with one joint state."""

    COMMAND = "command"
    """A valid state: the law's effort is commanded."""
    FAULT = "fault"
    """The law computed a non-finite torque: zero effort is commanded, the controller reset."""
    TRIP = "trip"
    """A watchdog tripped (the arm does not follow, or a tolerance with the zero-effort
    safe state): zero effort, the trajectory aborted, the controller reset."""
    SAFE = "safe"
    """At zero effort after a trip, until a new trajectory is accepted."""
    SKIPPED = "skipped"
    """The state cannot be used: no command."""


class StepResult(NamedTuple):
    """The answer to one joint state."""

    kind: StepKind
    effort: np.ndarray | None
    """The command, N m in ``joints`` order (zeros for a fault, a trip, the safe state);
    None when skipped."""
    output: CoreOutput | None = None
    """The control step (COMMAND only)."""
    reason: str = ""
    """Why the state was skipped, or what the fault or trip was."""
    resumed: bool = False
    """The first valid state after a state timeout."""
    restarted: bool = False
    """The state started a new stream (a restarted driver): the controller restarted."""

    @property
    def commanded(self) -> bool:
        """Did the controller publish a command in answer?"""
        return self.effort is not None


class Health(NamedTuple):
    """What an operator wants to know about a running controller (``/diagnostics``)."""

    state_age: float | None
    """s since the last valid joint state (None: none yet)."""
    steps: int
    skipped: Mapping[str, int]
    """Skipped states by kind of reason (numbers taken out)."""
    last_skip: str
    faults: int
    trips: int
    last_trip: str
    saturated_steps: int
    """Steps where a torque was clamped to its effort or rate limit."""
    restarts: int
    timeouts: int
    safe_state: str
    """'' while controlling, 'zero_effort' after a trip, 'timed out' without states."""
    unstamped: bool
    """The driver sends unstamped states (stamped on receipt)."""
    executing: bool


class PreparedGoal(NamedTuple):
    """A trajectory (or goal) checked and prepared off the control path."""

    status: TrajectoryStatus
    """The verdict (accepted; start_trajectory gives the final one)."""
    prepared: PreparedTrajectory
    tolerances: Tolerances


class PreparedRetune(NamedTuple):
    """New parameters checked off the control path."""

    params: ControllerParams
    changes: Mapping[str, Any]


def reason_kind(reason: str) -> str:
    """A reason with its numbers taken out: one kind per way a state can be bad."""
    return re.sub(r"[-+.\deE]*\d[-+.\deE]*", "#", reason)


class ControllerSession:
    """One controller run: the core, the joint-state reader, the watchdogs.

    Args:
        params: the controller's parameters (:func:`~rbfntsm_controller.params.from_parameters`).
        model: the exact model, for ``ctc`` only.

    Effort limits the parameters leave empty are taken from ``robot_description``'s
    URDF when it has them for every joint (the parameters then hold them, so a bag's
    stored parameters replay the same run).
    """

    def __init__(self, params: ControllerParams, *, model: DynamicsModel | None = None) -> None:
        self.limits: JointLimits = resolve_limits(params, params.joints)
        if not params["effort_limits"] and self.limits.effort_limited:
            params = params.with_values({"effort_limits": tuple(self.limits.effort.tolist())})
        self._guard: TdeGuard | None = None
        if params["robot_description"] and Requirement.TDE in law_class(params.law).requires:
            self._guard = TdeGuard(params["robot_description"], params.joints, self.limits)
            self._guard.check(params.mbar)
        self.core = ControllerCore(params, model=model)
        self.reader = JointStateReader(params.joints)
        self.cdr_reader = JointStateCdrReader(params.joints)
        self.zero_effort = np.zeros(params.n_joints)
        self.plausibility = Plausibility(self.limits, PlausibilitySettings(
            params["plausibility.position_margin"], params["plausibility.velocity_margin"],
            params["plausibility.max_position"], params["plausibility.max_speed"]))
        self.windup = WindupWatch(self.limits.effort, WindupSettings(
            params["watchdog.still_position"], params["watchdog.windup_effort"],
            params["watchdog.stall_time"]))
        self._future_ns = round(params["plausibility.future_stamp_tolerance"] * 1e9)
        self._gap_s = params["state_timeout"] / 2
        self._last_valid_ns: int | None = None
        self._timed_out = False
        self._zero_reason = ""
        self._execution: Execution | None = None
        self._events: list[GoalEvent] = []
        self._last_answered_ns = 0
        self._steps = self._faults = self._trips = self._saturated = 0
        self._restarts = self._timeouts = 0
        self._skipped: dict[str, int] = {}
        self._last_skip = self._last_trip = ""
        self._unstamped = False

    @property
    def params(self) -> ControllerParams:
        """The parameters in force."""
        return self.core.params

    def require_effort_limits(self) -> None:
        """ParameterError unless every joint has an effort limit or the parameters say
        ``allow_unlimited_effort`` (the node calls it before it commands anything).
        """
        if self.limits.effort_limited or self.params["allow_unlimited_effort"]:
            return
        unlimited = [joint for joint, limit in zip(self.params.joints, self.limits.effort,
                                                   strict=True) if not np.isfinite(limit)]
        raise ParameterError(
            f"no effort limit for joint(s) {unlimited}: set effort_limits (N m, one per joint) "
            "or give robot_description a URDF with <limit effort=...>; to run without, set "
            "allow_unlimited_effort: true (never on a real arm)")

    # -- joint states ------------------------------------------------------------------

    def on_joint_state(self, msg: Any, received_ns: int, *, now_ns: int | None = None
                       ) -> StepResult:
        """Answer a ``sensor_msgs/JointState``.

        Args:
            msg: the message (fields by name: rclpy's, a bag's), or its CDR bytes (a raw
                subscription's; :class:`~rbfntsm_controller.joint_state_cdr.JointStateCdrReader`
                reads the same values, and bytes that are not a JointState are skipped).
            received_ns: when it arrived, ns, on the clock :meth:`check_state_timeout` is
                given (the node: steady time).
            now_ns: the controller's clock (ROS time) at receipt, ns; None or 0 when it
                does not run (replay, sim time before /clock). With it, a state stamped
                more than ``plausibility.future_stamp_tolerance`` ahead is skipped, and
                an unstamped state (stamp 0) is stamped with it.
        """
        try:
            stamp_ns, position, velocity = (self.cdr_reader.read(msg) if isinstance(msg, bytes)
                                            else self.reader.read(msg))
        except InputError as exc:
            return self._skip(str(exc))
        if now_ns:
            if stamp_ns == 0:
                # A driver that does not stamp: its states are stamped on receipt (one
                # rule, always; without a running clock a 0 stamp is a real one).
                stamp_ns, self._unstamped = now_ns, True
            elif stamp_ns - now_ns > self._future_ns:
                return self._skip(f"joint state stamped {(stamp_ns - now_ns) * 1e-9:.6g} s "
                                  "ahead of the controller's clock")
        verdict, reason = self.plausibility.check(stamp_ns, position, velocity)
        if verdict is Verdict.SKIP:
            return self._skip(reason)
        restarted = verdict is Verdict.RESTART
        last = self.core.last_state
        gap = 0.0 if last is None else (stamp_ns - last[0]) * 1e-9
        if restarted or gap > self._gap_s:
            # A new driver, or the old one back after a gap: what the arm got meanwhile
            # is not what the TDE memory says; start again from the measured state.
            self._restarts += 1
            restarted = True
            self._reset("joint states restarted (a new driver?): holding the measured position"
                        if gap <= self._gap_s else
                        f"joint states resumed after a gap of {gap:.3f} s: holding the "
                        "measured position")
        self._last_valid_ns = received_ns
        resumed, self._timed_out = self._timed_out, False
        if self._zero_reason:
            self._last_answered_ns = stamp_ns
            return StepResult(StepKind.SAFE, self.zero_effort.copy(), reason=self._zero_reason,
                              resumed=resumed, restarted=restarted)
        ended: list[GoalEvent] = []

        def tolerance_violated(reference: Reference) -> bool:
            if self._execution is None:
                return False
            event = self._execution.check(stamp_ns, reference.position - position,
                                          reference.velocity - velocity)
            if event is None:
                return False
            self._execution = None
            self._events.append(event)
            ended.append(event)
            return event.outcome is not Outcome.SUCCEEDED  # JTC: hold the measured position

        try:
            # checked: the reader gave finite float64 (n,) arrays
            output = self.core.update(stamp_ns, position, velocity, hold_if=tolerance_violated,
                                      checked=True)
        except InputError as exc:
            return self._skip(str(exc))
        except NonFiniteOutputError as exc:
            self._last_answered_ns = stamp_ns
            self._faults += 1
            self._reset(f"controller fault: {exc}", code="INVALID_GOAL")
            return StepResult(StepKind.FAULT, self.zero_effort.copy(), reason=str(exc),
                              resumed=resumed, restarted=restarted)
        self._last_answered_ns = stamp_ns
        self._steps += 1
        if output.record.saturated.any():
            self._saturated += 1
        stalled = self.windup.check(stamp_ns, position, output.effort)
        if stalled:
            return self._trip(f"watchdog: {stalled}", resumed, restarted)
        if ended and ended[0].outcome is not Outcome.SUCCEEDED \
                and self.params["safe_state"] == "zero_effort":
            return self._trip(ended[0].message, resumed, restarted, ended=True)
        return StepResult(StepKind.COMMAND, output.effort, output, resumed=resumed,
                          restarted=restarted)

    def _skip(self, reason: str) -> StepResult:
        kind = reason_kind(reason)
        self._skipped[kind] = self._skipped.get(kind, 0) + 1
        self._last_skip = reason
        return StepResult(StepKind.SKIPPED, None, reason=reason)

    def _trip(self, reason: str, resumed: bool, restarted: bool, *,
              ended: bool = False) -> StepResult:
        self._trips += 1
        self._last_trip = reason
        if not ended:
            self._end_execution(Outcome.ABORTED, "PATH_TOLERANCE_VIOLATED", reason)
        self._reset("")
        self._zero_reason = reason
        return StepResult(StepKind.TRIP, self.zero_effort.copy(), reason=reason,
                          resumed=resumed, restarted=restarted)

    def _reset(self, why: str, *, code: str = "PATH_TOLERANCE_VIOLATED") -> None:
        """Abort the trajectory (``why``, if one runs) and forget the controller's memory;
        zero effort is what the arm gets next, so the rate limit ramps from zero.
        """
        if why:
            self._end_execution(Outcome.ABORTED, code, why)
        self.core.reset()
        self.core.law.zero_applied()
        self.windup.reset()

    @property
    def has_events(self) -> bool:
        """Whether :meth:`drain_events` has something."""
        return bool(self._events)

    def drain_events(self) -> list[GoalEvent]:
        """The trajectories that ended since the last call (goals to finish), oldest first."""
        events, self._events = self._events, []
        return events

    @property
    def last_state_ns(self) -> int:
        """The stamp of the last joint state answered (a command, a fault, a trip), ns; 0
        before the first: where a decision falls among the states, for replay.
        """
        return self._last_answered_ns

    @property
    def active_goal(self) -> Any:
        """The id of the goal being executed, None if none (or a topic trajectory)."""
        return None if self._execution is None else self._execution.goal_id

    @property
    def executing(self) -> bool:
        """Whether a trajectory runs (or waits for its first state)."""
        return self.core.has_trajectory

    @property
    def safe_state(self) -> str:
        """Why the controller sits at zero effort ('' when it controls)."""
        return self._zero_reason

    def cancel(self, goal_id: Any) -> bool:
        """Cancel goal ``goal_id`` if it is the one executed: hold the measured position
        (its CANCELED event is queued). False if it is not executed.
        """
        if self._execution is None or goal_id is None or self._execution.goal_id != goal_id:
            return False
        self._end_execution(Outcome.CANCELED, "SUCCESSFUL", "canceled: holding position")
        self.core.hold()
        return True

    def abort(self, reason: str) -> None:
        """Stop: the running trajectory aborted with ``reason``, the controller reset, zero
        effort until a new trajectory (a deactivation, a stop from outside).
        """
        self._reset(reason)
        self._zero_reason = reason

    def hold(self) -> None:
        """Leave the zero-effort state: hold the next measured position (an activation)."""
        self._zero_reason = ""
        self.core.reset()

    def reference_at(self, time_ns: int) -> Reference | None:
        """The running trajectory's reference at ``time_ns`` (QueryTrajectoryState), or
        None without one or outside it (before its start, after its end).
        """
        sampler = self.core.sampler
        if sampler is None or not sampler.start_ns + round(sampler.times[0] * 1e9) <= time_ns \
                <= sampler.end_ns:
            return None
        return sampler.sample(time_ns)

    def _end_execution(self, outcome: Outcome, error_code: str, message: str) -> None:
        if self._execution is not None:
            self._events.append(self._execution.ended(outcome, error_code, message))
            self._execution = None

    def check_state_timeout(self, now_ns: int) -> float | None:
        """If the last valid state is older than ``state_timeout`` at ``now_ns``: reset the
        controller and return that age, s (the caller commands :attr:`zero_effort`, once:
        later calls return None until a valid state came back). Else None.
        """
        if self._last_valid_ns is None or self._timed_out:
            return None
        age = (now_ns - self._last_valid_ns) * 1e-9
        if age <= self.params["state_timeout"]:
            return None
        self._timed_out = True
        self._timeouts += 1
        # On resume, the TDE memory (tau_prev, the last velocity) would be stale: the effort
        # applied meanwhile was zero, and the robot moved. A reset starts from the zero
        # actually applied; holding the position measured on resume (not the trajectory,
        # whose reference ran on) avoids a jump. The arm may have moved: the first state
        # back is believed if it is within the limits.
        self._reset(f"no valid joint state for {age:.3f} s: zero effort", code="INVALID_GOAL")
        self.plausibility.forget()
        return age

    def health(self, now_ns: int | None = None) -> Health:
        """The counters and states of :class:`Health`; ``now_ns`` on the clock of
        ``received_ns`` for the state's age.
        """
        age = None if self._last_valid_ns is None or now_ns is None \
            else (now_ns - self._last_valid_ns) * 1e-9
        safe = "zero_effort" if self._zero_reason else ("timed out" if self._timed_out else "")
        return Health(age, self._steps, dict(self._skipped), self._last_skip, self._faults,
                      self._trips, self._last_trip, self._saturated, self._restarts,
                      self._timeouts, safe, self._unstamped, self.executing)

    # -- trajectories ------------------------------------------------------------------

    def on_trajectory(self, msg: Any, now_ns: int, *, goal_id: Any = None,
                      goal: Any = None) -> TrajectoryStatus:
        """Accept or reject a ``trajectory_msgs/JointTrajectory`` received at ``now_ns``
        (the controller's clock, ROS time; 0 means the clock has not started):
        :meth:`prepare_trajectory` then :meth:`start_trajectory`.

        A FollowJointTrajectory goal passes its ``goal_id`` and the ``goal`` message
        (its tolerances override the defaults). An accepted trajectory replaces the
        running one: a goal being executed ends, preempted (its event is queued).
        """
        prepared = self.prepare_trajectory(msg, now_ns, goal=goal)
        if isinstance(prepared, TrajectoryStatus):
            return prepared
        return self.start_trajectory(prepared, goal_id=goal_id)

    def check_trajectory(self, msg: Any, now_ns: int, *, goal: Any = None) -> TrajectoryStatus:
        """The verdict :meth:`on_trajectory` would give, changing nothing (an action
        server's goal callback).
        """
        prepared = self.prepare_trajectory(msg, now_ns, goal=goal)
        return prepared if isinstance(prepared, TrajectoryStatus) else prepared.status

    def prepare_trajectory(self, msg: Any, now_ns: int, *, goal: Any = None
                           ) -> PreparedGoal | TrajectoryStatus:
        """Check a trajectory (sizes first, then joint_trajectory_controller's rules) and
        compute its pieces, changing nothing: a :class:`PreparedGoal`, or the rejection.
        Safe to call off the control path (:func:`prepare_trajectory`).
        """
        return prepare_trajectory(self.params, msg, now_ns, goal=goal,
                                  after_state_ns=self.last_state_ns)

    def start_trajectory(self, prepared: PreparedGoal, *, goal_id: Any = None
                         ) -> TrajectoryStatus:
        """Run a prepared trajectory (constant time, on the control path); its final
        status. Leaves the zero-effort safe state.
        """
        self._zero_reason = ""
        self.core.start(prepared.prepared)
        by = "a new goal" if goal_id is not None else "a trajectory on the topic"
        self._end_execution(Outcome.ABORTED, "INVALID_GOAL", f"preempted by {by}")
        self._execution = Execution(self.params.joints, prepared.tolerances,
                                    prepared.prepared.segments.end_ns, goal_id=goal_id)
        return prepared.status._replace(after_state_ns=self.last_state_ns)

    # -- retunes -----------------------------------------------------------------------

    def retune(self, changes: Mapping[str, Any]) -> ControllerParams:
        """Apply parameter changes (dotted names) from the next step on; raises
        RbfntsmError (the running parameters stay) for an invalid set
        (:meth:`prepare_retune`).
        """
        return self.apply_retune(self.prepare_retune(changes))

    def prepare_retune(self, changes: Mapping[str, Any]) -> PreparedRetune:
        """Check a retune, changing nothing: every section is validated, read-only
        parameters (limits, timeouts, watchdog bounds, topics) are refused, and with a URDF
        a new Mbar must keep TDE stable. Raises RbfntsmError.
        """
        if "joints" in changes and tuple(changes["joints"]) != self.params.joints:
            raise InputError("joints cannot change while running")
        specs = controller_specs(self.params.joints)
        fixed = sorted(name for name, value in changes.items()
                       if name in specs and specs[name].read_only
                       and _differs(value, self.params.get(name)))
        if fixed:
            raise InputError(f"{', '.join(fixed)}: read-only at run time (limits, timeouts, "
                             "watchdog bounds and topics are set at start-up)")
        params = from_parameters({**self.params.values, **changes})
        if self._guard is not None or (params["robot_description"] and Requirement.TDE in
                                       law_class(params.law).requires):
            if self._guard is None:
                self._guard = TdeGuard(params["robot_description"], params.joints, self.limits)
            self._guard.check(params.mbar)
        return PreparedRetune(params, dict(changes))

    def apply_retune(self, retune: PreparedRetune) -> ControllerParams:
        """Use checked parameters from the next step on. The law is switched only while
        no trajectory runs (InputError otherwise): a switch mid-motion is a torque step.
        """
        if retune.params.law != self.params.law and self.executing:
            raise InputError(f"law: switch from {self.params.law} to {retune.params.law} only "
                             "while no trajectory runs (holding still): a switch mid-motion "
                             "is a torque step")
        self.core.retune(retune.params)  # builds the law: its checks apply too
        return retune.params


def prepare_trajectory(params: ControllerParams, msg: Any, now_ns: int, *, goal: Any = None,
                       after_state_ns: int = 0) -> PreparedGoal | TrajectoryStatus:
    """What :meth:`ControllerSession.prepare_trajectory` gives, from the parameters alone
    (``after_state_ns``: the stamp of the last state stepped on, for the verdict).

    A FollowJointTrajectory ``goal`` (fields by name) brings its tolerances.
    """
    try:
        names = msg.joint_names
        few = len(names) <= params["max_trajectory_joints"]
        check_trajectory_sizes(len(msg.points), len(names),
                               max(map(len, names), default=0) if few else 0, params)
        if now_ns == 0:
            raise TrajectoryError("the clock has not started (use_sim_time and no /clock "
                                  "yet): cannot tell when the trajectory starts")
        tolerances = Tolerances.from_params(params)
        if goal is not None:
            if len(goal.multi_dof_trajectory.points) or len(
                    goal.multi_dof_trajectory.joint_names):
                raise TrajectoryError("multi-DOF trajectories are not supported")
            tolerances = tolerances.with_goal(
                params.joints, goal.path_tolerance, goal.goal_tolerance,
                goal.goal_time_tolerance.sec + goal.goal_time_tolerance.nanosec * 1e-9)
        prepared = prepare_with(params, trajectory_from_msg(msg), now_ns)
    except RbfntsmError as exc:
        return TrajectoryStatus(False, str(exc), now_ns, code=getattr(exc, "code", "INVALID_GOAL"),
                                after_state_ns=after_state_ns)
    accepted = prepared.trajectory
    status = TrajectoryStatus(True, "", now_ns, accepted.joint_names, len(accepted.points),
                              accepted.points[-1].time, accepted.start_ns,
                              after_state_ns=after_state_ns)
    return PreparedGoal(status, prepared, tolerances)


def check_trajectory_sizes(points: int, names: int, longest_name: int,
                           params: Mapping[str, Any]) -> None:
    """TrajectoryError for a trajectory too big to take: more than
    ``max_trajectory_points`` points, ``max_trajectory_joints`` names, or a name longer
    than :data:`MAX_NAME_LENGTH`. The reason stays short whatever the message holds.
    """
    if points > params["max_trajectory_points"]:
        raise TrajectoryError(f"{points} points: more than max_trajectory_points "
                              f"({params['max_trajectory_points']})")
    if names > params["max_trajectory_joints"]:
        raise TrajectoryError(f"{names} joint names: more than max_trajectory_joints "
                              f"({params['max_trajectory_joints']})", "INVALID_JOINTS")
    if longest_name > MAX_NAME_LENGTH:
        raise TrajectoryError(f"a joint name of {longest_name} characters: more than "
                              f"{MAX_NAME_LENGTH}", "INVALID_JOINTS")


def _differs(value: Any, current: Any) -> bool:
    if isinstance(value, (list, tuple)) or isinstance(current, (list, tuple)):
        try:
            return tuple(value) != tuple(current)
        except TypeError:
            return True
    return bool(value != current)
