"""Trajectories off the control path: sized before they are read, read in Python.

The controller's intake process (:mod:`.intake_node`) subscribes to
``~/joint_trajectory`` *raw* (serialised bytes): rclpy's C deserialisation of a
100k-point message holds the interpreter lock for its whole length, and so would its
conversion back for the status that embeds it. Here instead:

- :func:`trajectory_sizes` reads the counts from the CDR bytes (names, the longest
  name, points) without decoding the rest, so an oversized message is rejected in
  microseconds, with a short reason;
- :class:`TrajectoryCodec` decodes what is within the bounds into arrays
  (:mod:`~rbfntsm_controller.trajectory_cdr`: a 10000-point trajectory in about a
  millisecond, and no object per point for the garbage collector to scan), and
  encodes the ``~/trajectory_status`` verdict, the trajectory's points written from
  those arrays into a status rosbags encodes without them. A trajectory whose points
  are laid out differently from one another is decoded by rosbags (pure Python, which
  yields the lock to the control loop's thread every switch interval).

The session takes either decoding.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from ..bags import jazzy_typestore
from ..conversions import ns_to_stamp_fields
from ..errors import InputError
from ..execution import RESULT_CODES
from ..trajectory_cdr import CdrReader, ReceivedTrajectory, decode_trajectory, encode_points
from ..trajectory_status import TrajectoryStatus

TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
STATUS_TYPE = "rbfntsm_msgs/msg/TrajectoryStatus"
SOURCES = {"topic": 0, "action": 1, "cancel": 2}
"""rbfntsm_msgs/msg/TrajectoryStatus's SOURCE_* values."""
CDR_HEADER = 4


class TrajectorySizes(NamedTuple):
    """What a serialised JointTrajectory holds, read without decoding it."""

    names: int
    longest_name: int
    points: int


def trajectory_sizes(raw: bytes, *, max_names: int) -> TrajectorySizes:
    """The counts of a CDR ``trajectory_msgs/msg/JointTrajectory``; names are not
    measured past ``max_names`` (``longest_name`` is then 0). InputError if truncated.
    """
    if len(raw) < CDR_HEADER or raw[1] not in (0, 1):
        raise InputError("not a CDR-serialised JointTrajectory")
    order = "<" if raw[1] == 1 else ">"
    reader = CdrReader(memoryview(raw)[CDR_HEADER:], order)
    reader.offset = 8  # header.stamp: int32 sec, uint32 nanosec
    reader.skip_string()  # header.frame_id
    names = reader.uint32()
    longest = 0
    if names <= max_names:
        for _ in range(names):
            longest = max(longest, reader.skip_string())
        points = reader.uint32()
    else:
        points = 0
    return TrajectorySizes(names, longest, points)


class TrajectoryCodec:
    """Decodes trajectories and encodes statuses with a rosbags typestore."""

    def __init__(self) -> None:
        self._store = jazzy_typestore()
        self._types = self._store.types

    def decode(self, raw: bytes) -> ReceivedTrajectory | Any:
        """The trajectory as arrays (:class:`~rbfntsm_controller.trajectory_cdr.
        ReceivedTrajectory`), or a rosbags JointTrajectory when its points differ in
        layout; InputError for bytes that are not one.
        """
        try:
            received = decode_trajectory(raw)
            if received is not None:
                return received
            return self._store.deserialize_cdr(raw, TRAJECTORY_TYPE)
        except Exception as exc:
            raise InputError(f"cannot decode the JointTrajectory: {exc}") from None

    def empty_trajectory(self) -> Any:
        """A JointTrajectory with nothing in it (the status of an oversized one)."""
        types = self._types
        header = types["std_msgs/msg/Header"](stamp=self._time(0), frame_id="")
        return types[TRAJECTORY_TYPE](header=header, joint_names=[], points=[])

    def encode_status(self, status: TrajectoryStatus, trajectory: Any, *, source: str,
                      points: int) -> bytes:
        """The CDR of ``rbfntsm_msgs/msg/TrajectoryStatus`` for a topic trajectory's
        verdict (``trajectory`` as :meth:`decode` gave it, or a rosbags message;
        ``points`` as received).
        """
        if not isinstance(trajectory, ReceivedTrajectory):
            return self._encode_status(status, trajectory, source=source, points=points)
        # Everything but the points through rosbags, then the points spliced in where
        # the empty sequence's count is: the fields after the trajectory need no more
        # than 4-byte alignment (a topic status has no tolerances), so they do not move.
        types = self._types
        header = types["std_msgs/msg/Header"](stamp=self._time_fields(*trajectory.stamp),
                                              frame_id=trajectory.frame_id)
        empty = types[TRAJECTORY_TYPE](header=header, joint_names=list(trajectory.joint_names),
                                       points=[])
        encoded = self._encode_status(status, empty, source=source, points=points)
        at = points_count_offset(status.reason, status_joints(status),
                                 trajectory.frame_id, trajectory.joint_names)
        start = CDR_HEADER + at
        return encoded[:start] + encode_points(trajectory, at) + encoded[start + 4:]

    def _encode_status(self, status: TrajectoryStatus, trajectory: Any, *, source: str,
                       points: int) -> bytes:
        types = self._types
        accepted = status.accepted and status.start_ns is not None
        duration_ns = round(status.duration * 1e9) if accepted else 0
        msg = types[STATUS_TYPE](
            stamp=self._time(status.stamp_ns), after_state_stamp=self._time(status.after_state_ns),
            accepted=status.accepted, reason=status.reason,
            start_time=self._time(status.start_ns if accepted and status.start_ns else 0),
            duration=self._duration(duration_ns),
            joint_names=list(status_joints(status)), points=points,
            trajectory=trajectory, source=SOURCES[source],
            error_code=0 if status.accepted else RESULT_CODES[status.code], goal_id="",
            path_tolerance=[], goal_tolerance=[], goal_time_tolerance=self._duration(0))
        return bytes(self._store.serialize_cdr(msg, STATUS_TYPE))

    def _time(self, stamp_ns: int) -> Any:
        return self._time_fields(*ns_to_stamp_fields(stamp_ns))

    def _time_fields(self, sec: int, nanosec: int) -> Any:
        return self._types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def _duration(self, duration_ns: int) -> Any:
        sec, nanosec = ns_to_stamp_fields(duration_ns)
        return self._types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec)


def status_joints(status: TrajectoryStatus) -> tuple[str, ...]:
    """The status message's ``joint_names``: the accepted trajectory's, else none."""
    return tuple(status.joints) if status.accepted and status.start_ns is not None else ()


def points_count_offset(reason: str, joints: tuple[str, ...], frame_id: str,
                        trajectory_names: tuple[str, ...]) -> int:
    """Where, in a TrajectoryStatus payload, ``trajectory.points``' count lies."""
    def string(position: int, text: str) -> int:
        position += -position % 4
        return position + 4 + len(text.encode()) + 1

    def strings(position: int, texts: tuple[str, ...]) -> int:
        position += -position % 4 + 4
        for text in texts:
            position = string(position, text)
        return position

    position = 8 + 8 + 1  # stamp, after_state_stamp, accepted
    position = string(position, reason)
    position += -position % 4 + 8 + 8  # start_time, duration
    position = strings(position, joints)
    position += -position % 4 + 4  # points
    position += -position % 4 + 8  # trajectory.header.stamp
    position = string(position, frame_id)
    position = strings(position, trajectory_names)
    return position + -position % 4
