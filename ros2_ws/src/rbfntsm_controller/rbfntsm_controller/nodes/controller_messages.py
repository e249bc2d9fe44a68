"""The controller's typed messages, built from the session's answers.

- ``~/controller_state``: ``control_msgs/msg/JointTrajectoryControllerState``, as
  joint_trajectory_controller publishes it: ``reference`` (q_d, dq_d, ddq_d),
  ``feedback`` (q, dq measured), ``error`` (q_d - q, dq_d - dq), ``output.effort``
  (the commanded torque), ``speed_scaling_factor`` 1.0; stamped with the joint
  state's stamp; at ``state_publish_rate`` (:class:`StatePublishRate`).
- ``~/law_state``: ``rbfntsm_msgs/msg/LawState``, the law's internals by name, one per
  control step: the record of which states the controller answered (replay reads it).
- ``~/trajectory_status``: ``rbfntsm_msgs/msg/TrajectoryStatus``, the verdict on each
  trajectory and goal (and each cancel obeyed).
- FollowJointTrajectory feedback (desired, actual, error).

The per-step messages are allocated once and refilled: a control step at 1 kHz
must not build message objects field by field. Serialising them is dearer still
(rclpy's conversion of a JointTrajectoryControllerState walks its nested points, tens
of us a message), so the two per-step messages are also kept serialised
(:class:`CdrPatch`): the CDR bytes ``rclpy.serialization.serialize_message`` gives for
the filled message, written in place at offsets found once, and published as they
are (``Publisher.publish(bytes)``). A test deserialises them and compares every field
with the message objects filled from the same step. The bytes are rclpy's cut at the
message's end, with the padding zeroed (:func:`..message_cdr.exact_cdr`: rclpy's run
past the end, and strict readers such as rosbags refuse them).
"""

from __future__ import annotations

import array
import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
from rbfntsm_msgs.msg import LawState
from rbfntsm_msgs.msg import TrajectoryStatus as TrajectoryStatusMsg
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from ..conversions import ns_to_stamp_fields
from ..core import CoreOutput
from ..execution import RESULT_CODES
from ..message_cdr import exact_cdr
from ..trajectory_status import TrajectoryStatus

SOURCES = {"topic": TrajectoryStatusMsg.SOURCE_TOPIC, "action": TrajectoryStatusMsg.SOURCE_ACTION,
           "cancel": TrajectoryStatusMsg.SOURCE_CANCEL}


def doubles(values: np.ndarray) -> array.array:
    """A message's float64[] field from an array, without per-element checks."""
    data = array.array("d")
    data.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return data


def _stamp(header: Any, stamp_ns: int) -> None:
    header.stamp.sec, header.stamp.nanosec = ns_to_stamp_fields(stamp_ns)


def _fill_point(point: JointTrajectoryPoint, position: np.ndarray, velocity: np.ndarray,
                acceleration: np.ndarray | None = None) -> None:
    point.positions = doubles(position)
    point.velocities = doubles(velocity)
    if acceleration is not None:
        point.accelerations = doubles(acceleration)


class CdrPatch:
    """A message's CDR bytes with its float64[] fields, a float64 and a bool[] at known
    offsets, rewritten in place: ``serialize_message`` of the same message (padding
    aside), without walking it.

    Built from a message whose variable-length fields already have their final lengths
    (every per-step array n values, the strings set): ``arrays`` name setters of the
    n-value float64[] fields, ``scalars`` of float64 fields. Each is set to distinct
    sentinel values, the message serialised once per field, and the field's offset is
    where its sentinel bytes are. The stamp (``stamped``: a std_msgs/Header first) is at
    offset 4; a bool[] last (``bools``) is the message's last n bytes. Little-endian CDR
    only.
    """

    def __init__(self, msg: Any, n: int, arrays: Sequence[Callable[[Any, Any], None]],
                 scalars: Sequence[Callable[[Any, float], None]] = (),
                 bools: Callable[[Any, list[bool]], None] | None = None,
                 stamped: bool = True) -> None:
        zeros = array.array("d", [0.0] * n)
        for setter in arrays:
            setter(msg, zeros)
        for scalar in scalars:
            scalar(msg, 0.0)
        if bools is not None:
            bools(msg, [False] * n)
        if stamped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
        template = exact_cdr(msg)  # cut at the message's end, padding zeroed
        if template[:2] != b"\x00\x01":
            raise RuntimeError("CdrPatch: the rmw does not serialise little-endian CDR")
        self.data = bytearray(template)
        self.arrays: list[np.ndarray] = []
        for k, setter in enumerate(arrays):
            sentinel = array.array("d", [-1.234567e-289 * (k + 1) * (i + 7) for i in range(n)])
            setter(msg, sentinel)
            self.arrays.append(self._view(serialize_message(msg), sentinel.tobytes(), n))
            setter(msg, zeros)
        self.scalars: list[np.ndarray] = []
        for k, scalar in enumerate(scalars):
            value = -9.87654e-287 * (k + 1)
            scalar(msg, value)
            self.scalars.append(self._view(serialize_message(msg), struct.pack("<d", value), 1))
            scalar(msg, 0.0)
        self.bools: np.ndarray | None = None
        if bools is not None:
            self.bools = np.frombuffer(self.data, dtype=np.uint8, count=n,
                                       offset=len(self.data) - n)
            bools(msg, [True] * n)
            if exact_cdr(msg)[-n:] != b"\x01" * n:
                raise RuntimeError("CdrPatch: the bool[] is not the message's last bytes")
            bools(msg, [False] * n)
        if stamped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = 0x12345678, 0x7abcdef0
            if serialize_message(msg)[4:12] != struct.pack("<iI", 0x12345678, 0x7abcdef0):
                raise RuntimeError("CdrPatch: the stamp is not at offset 4")

    def _view(self, data: bytes, pattern: bytes, count: int) -> np.ndarray:
        offset = data.find(pattern)
        if (offset < 0 or data.find(pattern, offset + 1) >= 0
                or offset + len(pattern) > len(self.data)):
            raise RuntimeError("CdrPatch: cannot locate a field in the serialised message")
        return np.frombuffer(self.data, dtype="<f8", count=count, offset=offset)

    def stamp(self, sec: int, nanosec: int) -> None:
        """Write ``header.stamp``."""
        struct.pack_into("<iI", self.data, 4, sec, nanosec)

    def serialized(self) -> bytes:
        """The message as published: a copy of the bytes."""
        return bytes(self.data)


def _setter(*path: str) -> Callable[[Any, Any], None]:
    def set_field(msg: Any, value: Any) -> None:
        for name in path[:-1]:
            msg = getattr(msg, name)
        setattr(msg, path[-1], value)
    return set_field


STATE_ARRAYS = (("reference", "positions"), ("reference", "velocities"),
                ("reference", "accelerations"), ("feedback", "positions"),
                ("feedback", "velocities"), ("error", "positions"), ("error", "velocities"),
                ("output", "effort"))
"""The float64[] fields of ``~/controller_state`` a step fills (``fill``'s order)."""
LAW_ARRAYS = ("error", "sliding_variable", "switching_term", "tde_estimate",
              "rbf_weight_norm_1", "rbf_weight_norm_2", "torque_demand", "effort")
"""The float64[] fields of ``~/law_state`` a step fills."""


class ControllerStateMessages:
    """The per-step messages of one controller (joints fixed), refilled each step.

    :meth:`fill` writes the serialised ``~/controller_state`` and ``~/law_state``
    (:attr:`state_cdr`, :attr:`law_state_cdr`, what the node publishes); the message
    objects :attr:`state` and :attr:`law_state` are filled from the same step only when
    asked for (:meth:`fill_messages`; :meth:`fill_feedback` does it).
    """

    def __init__(self, joints: Sequence[str], law: str) -> None:
        self.state = JointTrajectoryControllerState(joint_names=list(joints),
                                                    speed_scaling_factor=1.0)
        self.law_state = LawState(law=law, joint_names=list(joints))
        self.feedback = FollowJointTrajectory.Feedback(joint_names=list(joints))
        n = len(joints)
        self._state_patch = CdrPatch(
            JointTrajectoryControllerState(joint_names=list(joints), speed_scaling_factor=1.0),
            n, [_setter(*path) for path in STATE_ARRAYS])
        self._law_patch = CdrPatch(LawState(law=law, joint_names=list(joints)), n,
                                   [_setter(name) for name in LAW_ARRAYS],
                                   [_setter("period")], _setter("saturated"))
        self._command_patch = CdrPatch(Float64MultiArray(), n, [_setter("data")],
                                       stamped=False)
        self._command = self._command_patch.arrays[0]
        self._output: CoreOutput | None = None
        self._filled: CoreOutput | None = None

    def command_cdr(self, effort: np.ndarray) -> bytes:
        """``std_msgs/Float64MultiArray`` with ``data`` = ``effort`` (n values), serialised."""
        self._command[:] = effort
        return self._command_patch.serialized()

    def fill(self, output: CoreOutput, *, state: bool = True) -> None:
        """Write one control step into the serialised law-state message and, with
        ``state``, the controller-state one (:class:`StatePublishRate`: not every step).
        """
        record = output.record
        sec, nanosec = ns_to_stamp_fields(output.stamp_ns)
        if state:
            self._fill_state(output, sec, nanosec)
        law = self._law_patch
        law.stamp(sec, nanosec)
        (error, sliding, switching, tde, norm_1, norm_2, demand, law_effort) = law.arrays
        law.scalars[0][0] = output.period
        error[:] = output.error
        sliding[:] = record.sliding_variable
        switching[:] = record.switching_term
        tde[:] = record.tde_estimate
        norm_1[:] = record.rbf_weight_norms[:, 0]
        norm_2[:] = record.rbf_weight_norms[:, 1]
        demand[:] = record.torque_demand
        law_effort[:] = output.effort
        assert law.bools is not None, "LawState has saturated"
        law.bools[:] = record.saturated
        self._output = output

    def _fill_state(self, output: CoreOutput, sec: int, nanosec: int) -> None:
        reference = output.reference
        state = self._state_patch
        state.stamp(sec, nanosec)
        (reference_position, reference_velocity, reference_acceleration, position, velocity,
         position_error, velocity_error, effort) = state.arrays
        reference_position[:] = reference.position
        reference_velocity[:] = reference.velocity
        reference_acceleration[:] = reference.acceleration
        position[:] = output.position
        velocity[:] = output.velocity
        position_error[:] = output.error
        np.subtract(reference.velocity, output.velocity, out=velocity_error)
        effort[:] = output.effort

    @property
    def state_cdr(self) -> bytes:
        """``~/controller_state`` of the last step filled with ``state``, serialised."""
        return self._state_patch.serialized()

    @property
    def law_state_cdr(self) -> bytes:
        """``~/law_state`` of the last step filled, serialised."""
        return self._law_patch.serialized()

    def fill_messages(self) -> None:
        """Fill the message objects :attr:`state` and :attr:`law_state` with the last step
        filled (the serialised ones hold the same values).
        """
        output = self._output
        if output is None or output is self._filled:
            return
        self._filled = output
        reference, record = output.reference, output.record
        velocity_error = reference.velocity - output.velocity
        state = self.state
        _stamp(state.header, output.stamp_ns)
        _fill_point(state.reference, reference.position, reference.velocity,
                    reference.acceleration)
        _fill_point(state.feedback, output.position, output.velocity)
        _fill_point(state.error, output.error, velocity_error)
        state.output.effort = doubles(output.effort)
        law = self.law_state
        law.header.stamp = state.header.stamp
        law.period = float(output.period)
        law.error = state.error.positions
        law.sliding_variable = doubles(record.sliding_variable)
        law.switching_term = doubles(record.switching_term)
        law.tde_estimate = doubles(record.tde_estimate)
        law.rbf_weight_norm_1 = doubles(record.rbf_weight_norms[:, 0])
        law.rbf_weight_norm_2 = doubles(record.rbf_weight_norms[:, 1])
        law.torque_demand = doubles(record.torque_demand)
        law.effort = state.output.effort
        law.saturated = [bool(value) for value in record.saturated]

    def fill_feedback(self) -> FollowJointTrajectory.Feedback:
        """The action feedback of the last step filled (JTC's desired, actual, error)."""
        self.fill_messages()
        feedback, state = self.feedback, self.state
        feedback.header.stamp = state.header.stamp
        feedback.desired = state.reference
        feedback.actual = state.feedback
        feedback.error = state.error
        return feedback


class StatePublishRate:
    """When ``~/controller_state`` is due, at ``state_publish_rate``.

    joint_trajectory_controller's rule (a period since the last one published), on the
    steps' stamps (the controller's clock: sim time too), with half a nominal period of
    slack so that jittered stamps keep the rate: at 50 Hz on 1 kHz states, every
    twentieth step. A rate of 0, or one at least the joint-state rate (``1 / period``):
    every step. A stamp before the last one published (a restarted driver) is due.

    Args:
        rate: Hz, >= 0.
        period: the controller's nominal period, s, > 0.
    """

    def __init__(self, rate: float, period: float) -> None:
        every_step = rate <= 0 or rate * period >= 1.0
        self.interval_ns = 0 if every_step else round((1.0 / rate - period / 2) * 1e9)
        """Least stamp difference between two published states, ns (0: every step)."""
        self._last_ns: int | None = None

    def due(self, stamp_ns: int) -> bool:
        """Whether the step stamped ``stamp_ns`` publishes (and so counts as the last)."""
        last = self._last_ns
        if last is not None and 0 <= stamp_ns - last < self.interval_ns:
            return False
        self._last_ns = stamp_ns
        return True


def status_message(status: TrajectoryStatus, trajectory: JointTrajectoryMsg | None, *,
                   source: str, goal_id: str = "", goal: Any = None) -> TrajectoryStatusMsg:
    """``rbfntsm_msgs/msg/TrajectoryStatus`` for a verdict (or a cancel obeyed)."""
    msg = TrajectoryStatusMsg(accepted=status.accepted, reason=status.reason,
                              source=SOURCES[source], goal_id=goal_id,
                              error_code=0 if status.accepted else RESULT_CODES[status.code])
    msg.stamp.sec, msg.stamp.nanosec = ns_to_stamp_fields(status.stamp_ns)
    msg.after_state_stamp.sec, msg.after_state_stamp.nanosec = ns_to_stamp_fields(
        status.after_state_ns)
    if trajectory is not None:
        msg.trajectory = trajectory
        msg.points = len(trajectory.points)
    if status.accepted and status.start_ns is not None:
        msg.start_time.sec, msg.start_time.nanosec = ns_to_stamp_fields(status.start_ns)
        sec, nanosec = ns_to_stamp_fields(round(status.duration * 1e9))
        msg.duration = DurationMsg(sec=sec, nanosec=nanosec)
        msg.joint_names = list(status.joints)
    if goal is not None:
        msg.path_tolerance = [JointTolerance(name=t.name, position=t.position,
                                             velocity=t.velocity, acceleration=t.acceleration)
                              for t in goal.path_tolerance]
        msg.goal_tolerance = [JointTolerance(name=t.name, position=t.position,
                                             velocity=t.velocity, acceleration=t.acceleration)
                              for t in goal.goal_tolerance]
        msg.goal_time_tolerance = goal.goal_time_tolerance
    return msg
