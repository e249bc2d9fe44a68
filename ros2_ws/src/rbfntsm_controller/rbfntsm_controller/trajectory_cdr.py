"""``trajectory_msgs/msg/JointTrajectory`` in CDR, read into and written from arrays.

A received trajectory is read with a handful of whole-array operations instead of
one Python object per point (:mod:`.trajectory_points` says why), when its points
share one layout: every point has the same number of positions, velocities,
accelerations and efforts, as every planner sends. Then the points sit at offsets
that repeat with a period of one or two points (CDR aligns a float64 to 8 bytes
from the start of the message, so a point's padding depends on where it starts),
which are computed, checked against the counts found there, and gathered. A
message whose points differ, or whose bytes do not add up, is left to a general
decoder (:func:`decode_trajectory` returns None).

:func:`encode_points` writes the points back at any offset: the controller's
status message embeds the trajectory as received.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import InputError
from .trajectory_points import PointTable

CDR_HEADER = 4
FIELDS = ("positions", "velocities", "accelerations", "effort")
MIN_POINT_SIZE = 24
"""Four empty sequences and a Duration, bytes."""
TRAILING_PADDING = 3
"""Bytes a CDR payload may carry past its last field (rosbags' tolerance)."""


class PointLayout(NamedTuple):
    """Where one point's parts lie, from its start (which is ``start_mod8`` mod 8)."""

    counts: tuple[int, ...]
    count_offsets: tuple[int, ...]
    data_offsets: tuple[int, ...]
    duration_offset: int
    size: int


def point_layout(counts: tuple[int, ...], start_mod8: int) -> PointLayout:
    """The layout of a JointTrajectoryPoint with ``counts`` values per field."""
    position = start_mod8
    count_offsets, data_offsets = [], []
    for count in counts:
        count_offsets.append(position - start_mod8)
        position += 4
        if count:  # an empty float64 sequence is not aligned
            position += -position % 8
        data_offsets.append(position - start_mod8)
        position += 8 * count
    duration = position - start_mod8  # after a uint32 or float64s: 4-aligned
    return PointLayout(counts, tuple(count_offsets), tuple(data_offsets), duration,
                       duration + 8)


class Points(NamedTuple):
    """The offsets (from the payload's start) of N points laid out alike."""

    starts: np.ndarray
    """(N,) where each point starts."""
    layouts: tuple[PointLayout, PointLayout]
    """For a start that is 0 and 4 mod 8."""
    end: int
    """Where the last point ends."""

    def _offsets(self, at_0: int, at_4: int) -> np.ndarray:
        """(N,) ``starts`` plus the offset in a point starting at 0 or at 4 mod 8."""
        return self.starts + np.where(self.starts % 8 == 0, at_0, at_4)

    def count_offsets(self, field: int) -> np.ndarray:
        """(N,) where each point's count of field ``field`` (index in FIELDS) lies."""
        return self._offsets(*(layout.count_offsets[field] for layout in self.layouts))

    def data_offsets(self, field: int) -> np.ndarray:
        """(N,) where each point's first value of field ``field`` lies."""
        return self._offsets(*(layout.data_offsets[field] for layout in self.layouts))

    def duration_offsets(self) -> np.ndarray:
        """(N,) where each point's time_from_start lies."""
        return self._offsets(*(layout.duration_offset for layout in self.layouts))


def lay_out_points(first: int, number: int, counts: tuple[int, ...]) -> Points:
    """The offsets of ``number`` points with ``counts`` from offset ``first`` (4-aligned)."""
    layouts = (point_layout(counts, 0), point_layout(counts, 4))
    if number == 0:
        return Points(np.zeros(0, dtype=np.int64), layouts, first)
    size_from = {0: layouts[0].size, 4: layouts[1].size}
    r0 = first % 8
    r1 = (r0 + size_from[r0]) % 8
    k = np.arange(number, dtype=np.int64)
    if r1 == r0:
        starts = first + size_from[r0] * k
    elif (r1 + size_from[r1]) % 8 == r1:
        starts = np.where(k == 0, first, first + size_from[r0] + size_from[r1] * (k - 1))
    else:  # alternating
        starts = first + (k // 2) * (size_from[r0] + size_from[r1]) + (k % 2) * size_from[r0]
    last = int(starts[-1])
    return Points(starts, layouts, last + size_from[last % 8])


@dataclass(frozen=True)
class ReceivedTrajectory:
    """A JointTrajectory as received: its header and names, and its points as a table."""

    stamp: tuple[int, int]
    """header.stamp (sec, nanosec)."""
    frame_id: str
    joint_names: tuple[str, ...]
    time_from_start: np.ndarray
    """(N, 2) each point's (sec, nanosec), int64."""
    points: PointTable
    counts: tuple[int, ...]
    """The values per point of positions, velocities, accelerations, effort."""

    @property
    def start_ns(self) -> int:
        """header.stamp, ns."""
        return self.stamp[0] * 1_000_000_000 + self.stamp[1]


class CdrReader:
    """Reads CDR fields in order from a payload (the bytes after the 4-byte header);
    InputError past its end.
    """

    def __init__(self, payload: memoryview, order: str) -> None:
        self._payload = payload
        self._order = order
        self.offset = 0

    def _unpack(self, code: str, size: int) -> int:
        self.offset += -self.offset % size
        end = self.offset + size
        if end > len(self._payload):
            raise InputError("truncated JointTrajectory")
        (value,) = struct.unpack_from(self._order + code, self._payload, self.offset)
        self.offset = end
        return int(value)

    def uint32(self) -> int:
        """The next uint32 (4-aligned)."""
        return self._unpack("I", 4)

    def int32(self) -> int:
        """The next int32 (4-aligned)."""
        return self._unpack("i", 4)

    def string(self) -> str:
        """The next string, decoded (UTF-8)."""
        length = self.uint32()
        end = self.offset + length
        if length == 0 or end > len(self._payload):
            raise InputError("truncated JointTrajectory")
        try:
            text = bytes(self._payload[self.offset:end - 1]).decode()
        except UnicodeDecodeError:
            raise InputError("a JointTrajectory string is not UTF-8") from None
        self.offset = end
        return text

    def skip_string(self) -> int:
        """Skip one string without decoding it; its length without the NUL."""
        length = self.uint32()
        self.offset += length
        if self.offset > len(self._payload):
            raise InputError("truncated JointTrajectory")
        return max(length - 1, 0)

    def counts(self) -> tuple[int, ...]:
        """The counts of the point at the offset (which is then past it)."""
        counts = []
        for _ in FIELDS:
            count = self.uint32()
            counts.append(count)
            if count:
                self.offset += -self.offset % 8 + 8 * count
        self.offset += 8
        return tuple(counts)


def decode_trajectory(raw: bytes) -> ReceivedTrajectory | None:
    """The JointTrajectory in CDR ``raw``, or None when its points are not all laid out
    alike (or its bytes do not add up): decode it in general then. InputError for bytes
    that cannot be one (truncated header or names, not CDR).
    """
    if len(raw) < CDR_HEADER or raw[1] not in (0, 1):
        raise InputError("not a CDR-serialised JointTrajectory")
    order = "<" if raw[1] == 1 else ">"
    payload = memoryview(raw)[CDR_HEADER:]
    reader = CdrReader(payload, order)
    stamp = (reader.int32(), reader.uint32())
    frame_id = reader.string()
    names = reader.uint32()
    if names > len(payload):  # each takes 5 bytes or more
        raise InputError("truncated JointTrajectory")
    joint_names = tuple(reader.string() for _ in range(names))
    number = reader.uint32()
    first = reader.offset
    if number * MIN_POINT_SIZE > len(payload) - first:
        raise InputError("truncated JointTrajectory")
    counts = reader.counts() if number else (0, 0, 0, 0)
    if number and 8 * max(counts) > len(payload):
        return None
    points = lay_out_points(first, number, counts)
    if not points.end <= len(payload) <= points.end + TRAILING_PADDING:
        return None
    words = np.frombuffer(payload, dtype=order + "u4", count=len(payload) // 4)
    for field, count in enumerate(counts):
        if not np.array_equal(words[points.count_offsets(field) // 4], np.full(number, count)):
            return None
    doubles = np.frombuffer(payload, dtype=order + "f8", count=len(payload) // 8)
    values = [doubles[(points.data_offsets(field) // 8)[:, None] + np.arange(count)]
              .astype(np.float64) for field, count in enumerate(counts)]
    durations = points.duration_offsets() // 4
    sec = words[durations].astype(np.int64)
    sec = np.where(sec >= 2 ** 31, sec - 2 ** 32, sec)  # int32
    nanosec = words[durations + 1].astype(np.int64)
    times = (sec * 1_000_000_000 + nanosec) * 1e-9
    return ReceivedTrajectory(stamp, frame_id, joint_names, np.stack((sec, nanosec), axis=1),
                              PointTable(times, *values), counts)


def encode_points(received: ReceivedTrajectory, at: int) -> bytes:
    """Little-endian CDR of ``received``'s points sequence (its count, then the points)
    placed at payload offset ``at`` (4-aligned) of a message.
    """
    number = len(received.points)
    counts = received.counts
    points = lay_out_points(at + 4, number, counts)
    base = at - at % 8  # 8-aligned, so that float64 offsets are whole indices
    buffer = np.zeros((points.end - base + 7) // 8 * 8, dtype=np.uint8)
    words = buffer.view("<u4")
    words[(at - base) // 4] = number
    table = received.points
    arrays = (table.positions, table.velocities, table.accelerations, table.effort)
    doubles = buffer.view("<f8")
    for field, (count, values) in enumerate(zip(counts, arrays, strict=True)):
        words[(points.count_offsets(field) - base) // 4] = count
        if count:
            assert values is not None
            doubles[((points.data_offsets(field) - base) // 8)[:, None]
                    + np.arange(count)] = values
    durations = (points.duration_offsets() - base) // 4
    words[durations] = received.time_from_start[:, 0].astype(np.int64) & 0xFFFFFFFF
    words[durations + 1] = received.time_from_start[:, 1]
    return buffer[at - base:points.end - base].tobytes()
