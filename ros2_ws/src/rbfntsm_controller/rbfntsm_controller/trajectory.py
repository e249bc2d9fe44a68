"""Joint trajectories with joint_trajectory_controller's semantics, without ROS.

A :class:`JointTrajectory` holds points whose ``time`` is relative to its start
(``header.stamp``; 0 means "when received"). :func:`accept_trajectory` checks it
the way joint_trajectory_controller does and reorders it to the controlled joints;
:class:`TrajectorySampler` interpolates it: quintic between points that carry
positions, velocities and accelerations, cubic with positions and velocities,
linear with positions only. A trajectory whose first point lies after its start is
joined from the current state (JTC's behaviour), and the last point is held.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .errors import TrajectoryError
from .laws.portable import vecmat
from .trajectory_points import (
    PointTable,
    Segment,
    SegmentTable,
    TrajectoryPoint,
    derivative_coefficients,
    segment_coefficients,
    segment_table,
)

__all__ = [
    "JointTrajectory", "PointTable", "Reference", "TrajectoryPoint", "TrajectorySampler",
    "TrajectorySegments", "accept_trajectory", "trajectory_segments",
]


class JointTrajectory(NamedTuple):
    """A trajectory as received: names, points, and its start time in ns (0: now).

    After :func:`accept_trajectory`, ``held_joints`` names the controlled joints the
    message left out (``allow_partial_joints_goal``): they hold the position measured
    when the trajectory starts, whatever their placeholder values in the points.
    """

    joint_names: tuple[str, ...]
    points: Sequence[TrajectoryPoint]
    """A tuple, or a :class:`~.trajectory_points.PointTable` (what messages become)."""
    start_ns: int = 0
    held_joints: tuple[str, ...] = ()
    received_ns: int = 0
    """When the controller accepted it, ns (0: unknown, taken as its start)."""


class Reference(NamedTuple):
    """The reference at one instant: q_d (rad), dq_d (rad/s), ddq_d (rad/s^2)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


END_VELOCITY_TOLERANCE = float(np.finfo(np.float32).eps)
"""|velocity| of the last point above which it counts as non-zero (JTC's threshold)."""


def accept_trajectory(trajectory: JointTrajectory, joints: Sequence[str], now_ns: int, *,
                      allow_partial_joints: bool = False,
                      allow_nonzero_end_velocity: bool = True) -> JointTrajectory:
    """Check ``trajectory`` for the controller of ``joints`` and reorder it to them.

    Returns the trajectory in ``joints`` order with ``start_ns`` resolved (0 ->
    ``now_ns``) and, with ``allow_partial_joints``, the joints it leaves out in
    ``held_joints``. Raises TrajectoryError, with the reason and the result code, for:
    no joint names, no points, unknown or duplicate joint names, fewer joints than
    controlled (unless allowed), a point whose sizes do not match, non-finite values,
    effort in a point (this controller computes the effort: a feed-forward would be
    counted twice by time delay estimation), times that do not strictly increase, a
    non-zero velocity at the end (unless allowed) and a trajectory that ends in the past.
    """
    names = tuple(trajectory.joint_names)
    if not names:
        raise TrajectoryError("trajectory names no joints", "INVALID_JOINTS")
    if not trajectory.points:
        raise TrajectoryError("trajectory has no points")
    if len(set(names)) != len(names):
        raise TrajectoryError(f"duplicate joint names {list(names)}", "INVALID_JOINTS")
    unknown = [name for name in names if name not in joints]
    if unknown:
        raise TrajectoryError(f"unknown joints {unknown}; this controller drives {list(joints)}",
                              "INVALID_JOINTS")
    missing = tuple(name for name in joints if name not in names)
    if missing and not allow_partial_joints:
        raise TrajectoryError(f"joints {list(missing)} are missing: partial trajectories are "
                              f"not accepted (allow_partial_joints_goal is false), send all "
                              f"of {list(joints)}", "INVALID_JOINTS")
    start_ns = int(trajectory.start_ns) or int(now_ns)
    if isinstance(trajectory.points, PointTable):
        points: Sequence[TrajectoryPoint] = _accepted_table(trajectory.points, names, joints)
    else:
        points = _accepted_points(trajectory.points, names, joints)
    last = trajectory.points[-1]
    if not allow_nonzero_end_velocity and last.velocities is not None:
        moving = [f"{name} {value:.6g} rad/s"
                  for name, value in zip(names, last.velocities, strict=True)
                  if abs(value) > END_VELOCITY_TOLERANCE]
        if moving:
            raise TrajectoryError(
                f"the last point's velocity is not zero ({', '.join(moving)}): the arm would "
                "overshoot where the trajectory ends (allow_nonzero_velocity_at_trajectory_end "
                "is false)")
    end_ns = start_ns + round(points[-1].time * 1e9)
    if end_ns < now_ns:
        raise TrajectoryError(f"trajectory ends {(now_ns - end_ns) * 1e-9:.3f} s in the past",
                              "OLD_HEADER_TIMESTAMP")
    return JointTrajectory(tuple(joints), points, start_ns, missing, int(now_ns))


def _time_error(index: int, time: float) -> TrajectoryError:
    return TrajectoryError(
        f"point {index}: time_from_start {time} s must be >= 0 and strictly increasing")


def _effort_error(index: int) -> TrajectoryError:
    return TrajectoryError(
        f"point {index} has effort: this controller computes the effort itself and "
        "takes no feed-forward (time delay estimation would count it twice)")


def _accepted_points(points: Sequence[TrajectoryPoint], names: tuple[str, ...],
                     joints: Sequence[str]) -> tuple[TrajectoryPoint, ...]:
    """:func:`accept_trajectory`'s checks of each point, and the point in ``joints`` order."""
    accepted = []
    previous = -math.inf
    for index, point in enumerate(points):
        time = float(point.time)
        if not math.isfinite(time) or time < 0 or time <= previous:
            raise _time_error(index, time)
        previous = time
        if point.effort is not None and len(point.effort):
            raise _effort_error(index)
        fields: list[np.ndarray | None] = []
        for field, values in (("positions", point.positions), ("velocities", point.velocities),
                              ("accelerations", point.accelerations)):
            if values is None or len(values) == 0:
                if field == "positions":
                    raise TrajectoryError(f"point {index} has no positions")
                fields.append(None)
                continue
            array = np.asarray(values, dtype=float)
            if array.shape != (len(names),):
                raise TrajectoryError(f"point {index}: {field} has {array.size} values "
                                      f"for {len(names)} joints")
            if not np.isfinite(array).all():
                raise TrajectoryError(f"point {index}: {field} has non-finite values")
            fields.append(_to_joint_order(array, names, joints))
        positions, velocities, accelerations = fields
        assert positions is not None  # checked above
        accepted.append(TrajectoryPoint(time, positions, velocities, accelerations))
    return tuple(accepted)


def _accepted_table(table: PointTable, names: tuple[str, ...], joints: Sequence[str]
                    ) -> PointTable:
    """:func:`_accepted_points` with whole-array operations: the same checks, and the same
    error (the first point's that fails, its first failing check) when several fail.
    """
    errors: list[tuple[int, int, TrajectoryError]] = []  # (point, check order, error)
    times = table.times
    previous = np.concatenate(([-math.inf], times[:-1]))
    bad = ~np.isfinite(times) | (times < 0) | (times <= previous)
    if bad.any():
        index = int(bad.argmax())
        errors.append((index, 0, _time_error(index, float(times[index]))))
    if table.effort is not None:
        errors.append((0, 1, _effort_error(0)))
    if table.positions.shape[1] == 0:
        errors.append((0, 2, TrajectoryError("point 0 has no positions")))
    fields = (("positions", table.positions), ("velocities", table.velocities),
              ("accelerations", table.accelerations))
    for order, (field, values) in enumerate(fields, start=1):
        if values is None or values.shape[1] == 0:
            continue
        if values.shape[1] != len(names):
            errors.append((0, 2 * order + 1, TrajectoryError(
                f"point 0: {field} has {values.shape[1]} values for {len(names)} joints")))
            continue
        finite = np.isfinite(values).all(axis=1)
        if not finite.all():
            index = int((~finite).argmax())
            errors.append((index, 2 * order + 2,
                           TrajectoryError(f"point {index}: {field} has non-finite values")))
    if errors:
        raise min(errors, key=lambda error: error[:2])[2]
    columns = [list(joints).index(name) for name in names]

    def in_joint_order(values: np.ndarray | None) -> np.ndarray | None:
        if values is None:
            return None
        ordered = np.zeros((values.shape[0], len(joints)))
        ordered[:, columns] = values
        return ordered

    positions = in_joint_order(table.positions)
    assert positions is not None
    return PointTable(times.copy(), positions, in_joint_order(table.velocities),
                      in_joint_order(table.accelerations))


def _to_joint_order(values: np.ndarray, names: Sequence[str], joints: Sequence[str]
                    ) -> np.ndarray:
    """``values`` (in ``names`` order) in ``joints`` order; 0 for joints not named."""
    ordered = np.zeros(len(joints))
    for value, name in zip(values, names, strict=True):
        ordered[list(joints).index(name)] = value
    return ordered


class TrajectorySegments(NamedTuple):
    """A trajectory's pieces between consecutive points, computed once (off the control
    path: a goal of thousands of points takes milliseconds to prepare, then joins in
    constant time).
    """

    point_ns: np.ndarray
    """Each point's time on the controller's clock, ns, shape (points,), read-only: int64
    (one buffer, sent out of band to the control loop's process: as a tuple of Python
    ints, unpickling 10000 of them held the interpreter 0.7 ms there), or Python ints
    (dtype object) for times past int64."""
    segments: SegmentTable
    """The piece from point k to k + 1."""

    @property
    def end_ns(self) -> int:
        """When the last point is reached, ns (a Python int, whatever ``point_ns`` holds)."""
        return int(self.point_ns[-1])


INT64_SAFE_NS = 2 ** 62


def trajectory_segments(trajectory: JointTrajectory) -> TrajectorySegments:
    """The pieces of an accepted ``trajectory`` (:func:`accept_trajectory`'s output)."""
    table = segment_table(trajectory.points)
    offsets = table.times * 1e9
    if offsets.size and abs(trajectory.start_ns) + np.abs(offsets).max() < INT64_SAFE_NS:
        point_ns = np.rint(offsets).astype(np.int64) + trajectory.start_ns
    else:  # beyond int64: Python's integers (round() is rint, half to even, as above)
        point_ns = np.array([trajectory.start_ns + round(offset)
                             for offset in offsets.tolist()], dtype=object)
    point_ns.setflags(write=False)
    return TrajectorySegments(point_ns, table)


class TrajectorySampler:
    """Samples an accepted trajectory at absolute times (ns on the controller's clock).

    The trajectory is joined from the measured state: the state at ``join_ns`` (the
    stamp of the joint state it starts from) becomes its first point, and the points
    due by then, or by the time it was received, are dropped: they can no longer be
    reached. So the reference's position and velocity are continuous when a
    trajectory arrives or replaces another, whatever its stamp (JTC joins the same way
    from the state at receipt, but jumps to a point due at receipt or before: a stamp
    in the past, or a first point at 0 with a zero stamp). A point exactly at
    ``join_ns`` is the start itself (the offline loop, and a lockstep run, receive the
    trajectory at the stamp of the first state). When every point is due, the last
    one is held.
    Joints in ``held_joints`` hold the joined position. After the last point the
    reference holds it, at zero velocity.

    Args:
        trajectory: the output of :func:`accept_trajectory`.
        position, velocity: the measured state at ``join_ns``, rad and rad/s, (n,).
        join_ns: when that state was measured, ns (default: the trajectory's start).
        segments: :func:`trajectory_segments` of ``trajectory``, computed beforehand
            (None: computed here).
    """

    def __init__(self, trajectory: JointTrajectory, position: np.ndarray,
                 velocity: np.ndarray, *, join_ns: int | None = None,
                 segments: TrajectorySegments | None = None) -> None:
        n = len(trajectory.joint_names)
        position = np.array(position, dtype=float)
        velocity = np.array(velocity, dtype=float)
        self.start_ns = trajectory.start_ns
        join_ns = self.start_ns if join_ns is None else int(join_ns)
        table = segments if segments is not None else trajectory_segments(trajectory)
        self._held = [trajectory.joint_names.index(name) for name in trajectory.held_joints]
        self._held_position = position[self._held]
        join_time = (join_ns - self.start_ns) * 1e-9
        due_ns = max(join_ns, trajectory.received_ns)
        # The points left: those after due_ns (a range, so that joining a trajectory of
        # any length is constant time), and one exactly at join_ns if it is due.
        first_later = bisect.bisect_right(table.point_ns, due_ns)
        at_join = bisect.bisect_left(table.point_ns, join_ns)
        count = len(table.point_ns)
        extra = at_join if at_join < first_later and table.point_ns[at_join] == join_ns else None
        points = trajectory.points
        self._trajectory = trajectory
        self._left = (extra, first_later, count)
        head: list[Segment] = []  # the pieces before the table's: joined, or over dropped points
        table_from = table_to = 0
        if extra is None and first_later == count:  # every point is past: hold the last one
            self._prefix = [self._holding(points[-1])._replace(time=join_time)]
            last = self._prefix[0]
        else:
            self._prefix = []
            first_index = first_later if extra is None else extra
            first = self._holding(points[first_index])
            if first_later < count:
                table_from, table_to = first_later, count - 1
                if extra is not None and extra + 1 == first_later:
                    table_from = extra
                elif extra is not None:
                    head.append(self._segment(self._holding(points[extra]),
                                              self._holding(points[first_later])))
            if table.point_ns[first_index] > join_ns:
                start = TrajectoryPoint(
                    join_time, position, velocity if first.velocities is not None else None,
                    np.zeros(n) if first.accelerations is not None else None)
                head.insert(0, self._segment(start, first))
                self._prefix = [start]
            last = self._holding(points[count - 1 if first_later < count else first_index])
        self._head = head
        self._table = table.segments
        self._table_from = table_from
        self._piece_count = len(head) + table_to - table_from
        self.end_time = last.time
        self.times = np.concatenate(([piece[0] for piece in head],
                                     self._table.times[table_from:table_to], [self.end_time]))
        self._current = 0
        self._current_piece = self._piece(0) if self._piece_count else None
        self._hold = Reference(last.positions, np.zeros(n), np.zeros(n))
        first = self._prefix[0] if self._prefix else first
        self._first = Reference(first.positions,
                                np.zeros(n) if first.velocities is None else first.velocities,
                                np.zeros(n) if first.accelerations is None else first.accelerations)

    def _piece(self, index: int) -> Segment:
        head = self._head
        return head[index] if index < len(head) else self._table[
            self._table_from + index - len(head)]

    @property
    def points(self) -> tuple[TrajectoryPoint, ...]:
        """The points it runs through, from the joined state on (built when asked)."""
        extra, first_later, count = self._left
        indices = ([] if extra is None else [extra]) + list(range(first_later, count))
        return (*self._prefix,
                *(self._holding(self._trajectory.points[k]) for k in indices))

    @staticmethod
    def _segment(p0: TrajectoryPoint, p1: TrajectoryPoint) -> Segment:
        coefficients = segment_coefficients(p0, p1)
        return (p0.time, p1.time, coefficients, *derivative_coefficients(coefficients))

    def _holding(self, point: TrajectoryPoint) -> TrajectoryPoint:
        if not self._held:
            return point
        full = np.array(point.positions, dtype=float)
        full[self._held] = self._held_position
        return _holding(point, self._held, full)

    @property
    def end_ns(self) -> int:
        """When the last point is reached, ns."""
        return self.start_ns + round(self.end_time * 1e9)

    def sample(self, stamp_ns: int) -> Reference:
        """The reference at ``stamp_ns``: the first point before it, the last held after."""
        t = (stamp_ns - self.start_ns) * 1e-9
        if t >= self.end_time:
            return self._hold
        piece = self._current_piece
        if t < self.times[0] or piece is None:
            return self._first
        if not piece[0] <= t < piece[1]:  # time moves forward: the search is rarely needed
            index = int(np.searchsorted(self.times, t, side="right")) - 1
            self._current = min(max(index, 0), self._piece_count - 1)
            piece = self._current_piece = self._piece(self._current)
        start, _end, position, velocity, acceleration = piece
        dt = t - start
        powers = np.array((1.0, dt, dt * dt, dt * dt * dt, dt * dt * dt * dt, dt ** 5))
        reference = Reference(vecmat(powers, position), vecmat(powers[:5], velocity),
                              vecmat(powers[:4], acceleration))
        if self._held:  # pieces shared with the table carry the points' own values there
            reference.position[self._held] = self._held_position
            reference.velocity[self._held] = 0.0
            reference.acceleration[self._held] = 0.0
        return reference


def _holding(point: TrajectoryPoint, held: Sequence[int], position: np.ndarray
             ) -> TrajectoryPoint:
    """``point`` with the ``held`` joints at ``position``, at rest."""
    if not held:
        return point
    def holding(values: np.ndarray | None, hold: np.ndarray | float) -> np.ndarray | None:
        if values is None:
            return None
        values = values.copy()
        values[held] = hold if np.isscalar(hold) else np.asarray(hold)[held]
        return values
    positions = holding(point.positions, position)
    assert positions is not None
    return TrajectoryPoint(point.time, positions, holding(point.velocities, 0.0),
                           holding(point.accelerations, 0.0))


def paper_reference(t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (33): ``q_d = pi/2000 t^3 - pi/400 t^2`` (same for every joint), and derivatives."""
    t = np.asarray(t, dtype=float)
    return (math.pi / 2000 * t ** 3 - math.pi / 400 * t ** 2,
            3 * math.pi / 2000 * t ** 2 - math.pi / 200 * t,
            6 * math.pi / 2000 * t - math.pi / 200)


def paper_trajectory(joints: Sequence[str], duration: float = 10.0, segments: int = 10
                     ) -> JointTrajectory:
    """Eq. (33) as a JointTrajectory with positions, velocities and accelerations.

    Quintic interpolation of a cubic from its exact values is exact, so the
    sampled trajectory equals eq. (33) to rounding, whatever ``segments``.
    """
    if duration <= 0 or segments < 1:
        raise TrajectoryError("paper trajectory needs duration > 0 and segments >= 1")
    n = len(joints)
    points = []
    for time in np.linspace(0.0, duration, segments + 1):
        q, dq, ddq = (np.full(n, float(v)) for v in paper_reference(time))
        points.append(TrajectoryPoint(float(time), q, dq, ddq))
    return JointTrajectory(tuple(joints), tuple(points), 0)


def ended_at_rest(trajectory: JointTrajectory, stop_time: float = 1.0) -> JointTrajectory:
    """``trajectory`` with a stop appended when its last point moves: one more point
    ``stop_time`` s later, at rest, where a constant deceleration from the last
    velocity would end (``q + v T / 2``), joined by a quintic. A trajectory that ends at
    rest (or without velocities) is returned as it is.
    """
    last = trajectory.points[-1]
    if last.velocities is None or not np.any(np.abs(last.velocities) > END_VELOCITY_TOLERANCE):
        return trajectory
    if not stop_time > 0:
        raise TrajectoryError(f"stop_time must be > 0 s, got {stop_time}")
    n = len(last.positions)
    stop = TrajectoryPoint(last.time + stop_time,
                           np.asarray(last.positions) + np.asarray(last.velocities) * stop_time / 2,
                           np.zeros(n), np.zeros(n) if last.accelerations is not None else None)
    return trajectory._replace(points=(*trajectory.points, stop))
