"""Message <-> array conversions shared by the node, replay and the tools.

They read fields by name only, so they accept rclpy messages (from a
subscription) and rosbags messages (from a bag) alike: both have
``msg.header.stamp.sec/.nanosec``, ``msg.name``, ``msg.position``, ``msg.points``...
"""

from __future__ import annotations

import array
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import InputError
from .laws.base import all_finite
from .trajectory import JointTrajectory, PointTable, TrajectoryPoint
from .trajectory_cdr import ReceivedTrajectory


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` (or Duration) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp_fields(stamp_ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> (sec, nanosec) as in builtin_interfaces/Time."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nanosec


def joint_index(names: Sequence[str], joints: Sequence[str]) -> np.ndarray:
    """Where each of ``joints`` is in a joint state's ``names``: indices, shape
    (len(joints),); InputError for a name given twice or a joint missing.
    """
    names = tuple(names)
    if len(set(names)) != len(names):
        repeated = sorted(name for name, count in Counter(names).items() if count > 1)[:5]
        raise InputError(f"joint state names joints more than once: {repeated}")
    missing = [joint for joint in joints if joint not in names]
    if missing:
        raise InputError(f"joint state lacks joints {missing}")
    return np.array([names.index(joint) for joint in joints])


def pick_joints(names: int, index: np.ndarray, position: np.ndarray, velocity: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """A joint state's positions (rad) and velocities (rad/s), ``names`` values each,
    taken at ``index`` (:func:`joint_index`): float64 arrays of shape (len(index),), or
    InputError for lengths that are not one per name or a non-finite value among them.
    """
    if position.shape != (names,) or velocity.shape != (names,):
        raise InputError(f"joint state has {names} names but {position.size} "
                         f"positions and {velocity.size} velocities")
    position = position[index]
    velocity = velocity[index]
    if not all_finite(position, velocity):
        raise InputError("joint state has non-finite positions or velocities "
                         "for controlled joints")
    return position, velocity


class JointStateReader:
    """Picks the controlled joints out of ``sensor_msgs/JointState`` messages by name.

    Extra joints are ignored, order does not matter, NaN in fields the controller
    does not use (effort) is fine. The name -> index map is cached while the
    message's name list stays the same. (Its CDR bytes:
    :class:`~rbfntsm_controller.joint_state_cdr.JointStateCdrReader`, the same values.)
    """

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self._names: tuple[str, ...] | None = None
        self._index: np.ndarray | None = None

    def read(self, msg: Any) -> tuple[int, np.ndarray, np.ndarray]:
        """(stamp_ns, positions, velocities) in ``joints`` order, or raise InputError."""
        names = tuple(msg.name)
        if names != self._names or self._index is None:
            self._index = joint_index(names, self.joints)
            self._names = names
        position, velocity = pick_joints(len(names), self._index,
                                         np.asarray(msg.position, dtype=float),
                                         np.asarray(msg.velocity, dtype=float))
        return stamp_to_ns(msg.header.stamp), position, velocity


POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")


def _stacked(rows: list[Any]) -> np.ndarray:
    """Equal-length rows (rclpy's array.array, rosbags' arrays, lists) as (N, n) floats."""
    try:  # float64 buffers: their bytes joined, 25x np.array on 1000 rows
        kinds = ({row.typecode for row in rows} if isinstance(rows[0], array.array)
                 else {row.dtype.char for row in rows})
        if kinds == {"d"}:
            joined = np.frombuffer(b"".join(rows), dtype=np.float64)
            return joined.reshape(len(rows), -1).copy()
    except (AttributeError, BufferError, TypeError):
        pass
    return np.array(rows, dtype=float).reshape(len(rows), -1)


def trajectory_from_msg(msg: Any) -> JointTrajectory:
    """``trajectory_msgs/JointTrajectory`` (or a :class:`~.trajectory_cdr.ReceivedTrajectory`)
    -> :class:`JointTrajectory` (not yet checked; one already converted passes as it is).
    Points that all carry the same numbers of values become a
    :class:`~.trajectory.PointTable`.
    """
    if isinstance(msg, JointTrajectory):
        return msg
    if isinstance(msg, ReceivedTrajectory):
        return JointTrajectory(msg.joint_names, msg.points, msg.start_ns)
    names, stamp_ns = tuple(msg.joint_names), stamp_to_ns(msg.header.stamp)
    columns = [[getattr(point, field) for point in msg.points] for field in POINT_FIELDS]
    if columns[0] and len({tuple(map(len, values)) for values in zip(*columns, strict=True)}) == 1:
        times = [stamp_to_ns(point.time_from_start) * 1e-9 for point in msg.points]
        arrays = [_stacked(column) for column in columns]
        return JointTrajectory(names, PointTable(np.array(times), *arrays), stamp_ns)
    points = tuple(
        TrajectoryPoint(stamp_to_ns(point.time_from_start) * 1e-9,
                        np.asarray(point.positions, dtype=float),
                        *(np.asarray(values, dtype=float) if len(values) else None
                          for values in (point.velocities, point.accelerations, point.effort)))
        for point in msg.points)
    return JointTrajectory(names, points, stamp_ns)
