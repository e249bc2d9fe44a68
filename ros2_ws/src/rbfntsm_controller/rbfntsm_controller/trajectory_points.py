"""A trajectory's points, and the polynomial pieces between them, as arrays.

A trajectory's points are a sequence of :class:`TrajectoryPoint`: a tuple, or a
:class:`PointTable`, which keeps them as arrays with one row per point. A received
trajectory becomes a table (:mod:`.trajectory_cdr`), so a 10000-point one is checked
and prepared with whole-array operations: as 10000 Python objects it took 100 ms of
the interpreter, and the garbage collector scanned them for as long as they lived,
both while the control loop's thread waited for the interpreter lock.

The piece between consecutive points is quintic, cubic or linear by the fields both
points carry (:func:`segment_coefficients`); :func:`segment_table` computes all of a
table's pieces at once, to the same bits as one at a time (tested).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import NamedTuple, overload

import numpy as np

from .laws.portable import power


class TrajectoryPoint(NamedTuple):
    """One waypoint: ``time`` s after the start, rad, rad/s, rad/s^2, N m (None: absent)."""

    time: float
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    effort: np.ndarray | None = None


def _rows(values: np.ndarray | None, count: int, field: str) -> np.ndarray | None:
    if values is None:
        return None
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[0] != count:
        raise ValueError(f"{field}: shape {array.shape}, expected ({count}, n)")
    return array if array.shape[1] else None


class PointTable(Sequence[TrajectoryPoint]):
    """Points as arrays, one row per point; every point carries the same fields.

    Args:
        times: (N,) s after the trajectory's start.
        positions: (N, n) rad (n may be 0: points without positions, to be rejected).
        velocities, accelerations, effort: (N, n) or None (no point has them; an
            (N, 0) array is taken as None, as an empty field of a message).

    Indexing gives :class:`TrajectoryPoint` (rows are views, not copies; a slice is a
    table).
    """

    __slots__ = ("accelerations", "effort", "positions", "times", "velocities")

    def __init__(self, times: np.ndarray, positions: np.ndarray,
                 velocities: np.ndarray | None = None, accelerations: np.ndarray | None = None,
                 effort: np.ndarray | None = None) -> None:
        self.times = np.asarray(times, dtype=float)
        if self.times.ndim != 1:
            raise ValueError(f"times: shape {self.times.shape}, expected (N,)")
        count = self.times.size
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[0] != count:
            raise ValueError(f"positions: shape {positions.shape}, expected ({count}, n)")
        self.positions = positions
        self.velocities = _rows(velocities, count, "velocities")
        self.accelerations = _rows(accelerations, count, "accelerations")
        self.effort = _rows(effort, count, "effort")

    def __len__(self) -> int:
        return int(self.times.size)

    @overload
    def __getitem__(self, index: int) -> TrajectoryPoint: ...

    @overload
    def __getitem__(self, index: slice) -> PointTable: ...

    def __getitem__(self, index: int | slice) -> TrajectoryPoint | PointTable:
        if isinstance(index, slice):
            def part(values: np.ndarray | None) -> np.ndarray | None:
                return None if values is None else values[index]
            positions = part(self.positions)
            assert positions is not None
            return PointTable(self.times[index], positions, part(self.velocities),
                              part(self.accelerations), part(self.effort))
        times = self.times
        if not -times.size <= index < times.size:
            raise IndexError(f"point {index} of {times.size}")
        return TrajectoryPoint(
            float(times[index]), self.positions[index],
            *(None if values is None else values[index]
              for values in (self.velocities, self.accelerations, self.effort)))

    def __iter__(self) -> Iterator[TrajectoryPoint]:
        return (self[k] for k in range(len(self)))

    def __repr__(self) -> str:
        return f"PointTable({len(self)} points of {self.positions.shape[1]} joints)"


Segment = tuple[float, float, np.ndarray, np.ndarray, np.ndarray]
"""(t0, t1, position, velocity and acceleration coefficients) of one polynomial piece."""


def segment_coefficients(p0: TrajectoryPoint, p1: TrajectoryPoint) -> np.ndarray:
    """Polynomial coefficients c[0..5] (shape (6, n)) of the segment from p0 to p1,
    in the time since p0: quintic, cubic or linear by the fields both points carry.
    """
    T = p1.time - p0.time
    x0, x1 = p0.positions, p1.positions
    coefficients = np.zeros((6, x0.size))
    coefficients[0] = x0
    if p0.velocities is None or p1.velocities is None:
        coefficients[1] = (x1 - x0) / T
        return coefficients
    v0, v1 = p0.velocities, p1.velocities
    coefficients[1] = v0
    if p0.accelerations is None or p1.accelerations is None:
        coefficients[2] = (3 * (x1 - x0) - (2 * v0 + v1) * T) / T ** 2
        coefficients[3] = (2 * (x0 - x1) + (v0 + v1) * T) / T ** 3
        return coefficients
    a0, a1 = p0.accelerations, p1.accelerations
    coefficients[2] = a0 / 2
    coefficients[3] = ((20 * (x1 - x0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T ** 2)
                       / (2 * T ** 3))
    coefficients[4] = ((30 * (x0 - x1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T ** 2)
                       / (2 * T ** 4))
    coefficients[5] = (12 * (x1 - x0) - 6 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2 * T ** 5)
    return coefficients


def _table_coefficients(table: PointTable) -> np.ndarray:
    """:func:`segment_coefficients` of every pair of consecutive rows, (N - 1, 6, n)."""
    times = table.times
    durations = times[1:] - times[:-1]
    # libm's pow (laws.portable), which Python's ** in the one-piece function is too
    # (NumPy's rounds differently on some CPUs), once per distinct duration: a sampled
    # trajectory has few
    distinct, index = np.unique(durations, return_inverse=True)
    powers = [power(distinct, exponent)[index][:, None] for exponent in (2, 3, 4, 5)]
    T = durations[:, None]
    x0, x1 = table.positions[:-1], table.positions[1:]
    coefficients = np.zeros((durations.size, 6, table.positions.shape[1]))
    coefficients[:, 0] = x0
    if table.velocities is None:
        coefficients[:, 1] = (x1 - x0) / T
        return coefficients
    v0, v1 = table.velocities[:-1], table.velocities[1:]
    coefficients[:, 1] = v0
    T2, T3, T4, T5 = powers
    if table.accelerations is None:
        coefficients[:, 2] = (3 * (x1 - x0) - (2 * v0 + v1) * T) / T2
        coefficients[:, 3] = (2 * (x0 - x1) + (v0 + v1) * T) / T3
        return coefficients
    a0, a1 = table.accelerations[:-1], table.accelerations[1:]
    coefficients[:, 2] = a0 / 2
    coefficients[:, 3] = ((20 * (x1 - x0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2)
                          / (2 * T3))
    coefficients[:, 4] = ((30 * (x0 - x1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2)
                          / (2 * T4))
    coefficients[:, 5] = (12 * (x1 - x0) - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T5)
    return coefficients


def derivative_coefficients(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of the first (..., 5, n) and second (..., 4, n) derivatives of
    position coefficients (..., 6, n).
    """
    velocity = coefficients[..., 1:, :] * np.arange(1.0, 6.0)[:, None]
    acceleration = velocity[..., 1:, :] * np.arange(1.0, 5.0)[:, None]
    return velocity, acceleration


class SegmentTable(Sequence[Segment]):
    """The pieces between consecutive points, as arrays: piece k runs from point k to
    k + 1. Indexing gives a :data:`Segment` (views).

    Args:
        times: (N,) the points' times, s.
        position, velocity, acceleration: (N - 1, 6 | 5 | 4, n) coefficients.
    """

    __slots__ = ("acceleration", "position", "times", "velocity")

    def __init__(self, times: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                 acceleration: np.ndarray) -> None:
        self.times = times
        self.position = position
        self.velocity = velocity
        self.acceleration = acceleration

    def __len__(self) -> int:
        return int(self.position.shape[0])

    @overload
    def __getitem__(self, index: int) -> Segment: ...

    @overload
    def __getitem__(self, index: slice) -> Sequence[Segment]: ...

    def __getitem__(self, index: int | slice) -> Segment | Sequence[Segment]:
        if isinstance(index, slice):
            return [self[k] for k in range(len(self))[index]]
        count = len(self)
        if not -count <= index < count:
            raise IndexError(f"piece {index} of {count}")
        index %= count
        return (float(self.times[index]), float(self.times[index + 1]), self.position[index],
                self.velocity[index], self.acceleration[index])


def segment_table(points: Sequence[TrajectoryPoint]) -> SegmentTable:
    """The pieces between consecutive ``points``: a table's at once, others one by one."""
    if isinstance(points, PointTable):
        times = points.times
        coefficients = _table_coefficients(points)
    else:
        times = np.array([point.time for point in points], dtype=float)
        n = points[0].positions.size if len(points) else 0
        coefficients = np.zeros((max(len(points) - 1, 0), 6, n))
        for k in range(len(points) - 1):
            coefficients[k] = segment_coefficients(points[k], points[k + 1])
    return SegmentTable(times, coefficients, *derivative_coefficients(coefficients))
