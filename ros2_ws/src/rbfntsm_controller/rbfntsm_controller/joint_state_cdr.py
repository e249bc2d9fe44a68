"""``sensor_msgs/JointState`` read from its CDR bytes: what a raw subscription delivers.

rclpy's deserialisation of a JointState into a message object costs more than the
rest of reading it (22-27 us of CPU at load 10, before every callback:
docs/benchmarks.md). From the bytes, a driver's states differ from one another only
in their stamp and their numbers: the header's ``frame_id`` and the ``name`` list
(the *names block*) are the same bytes every time. So :class:`JointStateCdrReader`
decodes the first message in full (:func:`decode_joint_state`), keeps its names block
and the offsets of the three float64[] after it, and reads the next ones with
``np.frombuffer`` at those offsets as long as their names block is byte for byte the
same and their sequences have one value per name; anything else (other names, other
lengths, another byte order) is decoded in full again. The doubles are the bytes
rclpy would have copied into the message: the values, and so the efforts, are the
same to the last bit.

Plain CDR (XCDR1, little- or big-endian: encapsulation 0x0000 / 0x0001), as rmw
serialises ROS 2 messages: a 4-byte encapsulation header, then the fields with each
primitive aligned to its size from the end of that header; a sequence is a uint32
count and its elements (aligned before the first only); a string a uint32 length
counting its terminating NUL, then the bytes. Bytes that are not such a JointState
(truncated, counts beyond the message, a name without its NUL or not UTF-8, another
encapsulation) raise InputError with a short reason: the session skips the state, as
it skips every state it cannot use.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .conversions import joint_index, pick_joints
from .errors import InputError
from .laws.base import all_finite

CDR_HEADER = 4
"""Bytes of the encapsulation header; alignment counts from its end."""
FRAME_ID_OFFSET = CDR_HEADER + 8
"""Where ``header.frame_id`` starts: after the stamp (int32 sec, uint32 nanosec)."""
ENCAPSULATIONS = {0: ">", 1: "<"}
"""Encapsulation kind (the header's second byte; the first is 0) -> struct byte order:
CDR_BE, CDR_LE."""
_UINT32 = {order: struct.Struct(order + "I") for order in ENCAPSULATIONS.values()}
_STAMP = {order: struct.Struct(order + "iI") for order in ENCAPSULATIONS.values()}
_DOUBLES = {order: np.dtype(order + "f8") for order in ENCAPSULATIONS.values()}


def _align(offset: int, size: int) -> int:
    """``offset`` rounded up to a multiple of ``size`` from the end of the CDR header."""
    return offset + (-(offset - CDR_HEADER)) % size


class DecodedJointState(NamedTuple):
    """A JointState decoded from CDR, the fields the controller reads."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    """float64, native byte order, one value per entry of the message (not yet checked)."""
    velocity: np.ndarray
    names_end: int
    """Offset just past the names block (``frame_id`` and ``name``), bytes."""
    byte_order: str
    """``<`` or ``>``."""


class _Cursor:
    """Reads CDR primitives from ``raw`` in order, InputError past its end."""

    def __init__(self, raw: bytes, order: str, offset: int) -> None:
        self.raw, self.order, self.offset = raw, order, offset

    def uint32(self) -> int:
        offset = _align(self.offset, 4)
        if offset + 4 > len(self.raw):
            raise InputError(f"truncated joint state ({len(self.raw)} bytes)")
        self.offset = offset + 4
        return int(_UINT32[self.order].unpack_from(self.raw, offset)[0])

    def string(self) -> str:
        length = self.uint32()
        end = self.offset + length
        if end > len(self.raw):
            raise InputError(f"truncated joint state ({len(self.raw)} bytes): a string of "
                             f"{length} bytes")
        data = self.raw[self.offset:end]
        self.offset = end
        if not length:
            return ""
        if data[-1] != 0:
            raise InputError("malformed joint state: a string without its terminating NUL")
        try:
            return data[:-1].decode()
        except UnicodeDecodeError:
            raise InputError("malformed joint state: a string that is not UTF-8") from None

    def doubles(self) -> np.ndarray:
        count = self.uint32()
        if count:
            self.offset = _align(self.offset, 8)
        end = self.offset + 8 * count
        if end > len(self.raw):
            raise InputError(f"truncated joint state ({len(self.raw)} bytes): a float64[] "
                             f"of {count}")
        values = np.frombuffer(self.raw, _DOUBLES[self.order], count, self.offset)
        self.offset = end
        return values.astype(np.float64)  # a copy, native byte order


def byte_order(raw: bytes) -> str:
    """The struct byte order of CDR bytes (``<``, ``>``), or InputError."""
    if len(raw) < FRAME_ID_OFFSET:
        raise InputError(f"truncated joint state ({len(raw)} bytes)")
    order = ENCAPSULATIONS.get(raw[1]) if raw[0] == 0 else None
    if order is None:
        raise InputError(f"not a plain-CDR joint state (encapsulation 0x{raw[0]:02x}{raw[1]:02x})")
    return order


def decode_joint_state(raw: bytes) -> DecodedJointState:
    """Every field of a CDR ``sensor_msgs/JointState`` the controller reads (effort is
    checked to be within the bytes, not kept); InputError for bytes that are not one.
    """
    order = byte_order(raw)
    sec, nanosec = _STAMP[order].unpack_from(raw, CDR_HEADER)
    cursor = _Cursor(raw, order, FRAME_ID_OFFSET)
    cursor.string()  # header.frame_id
    count = cursor.uint32()
    if count > (len(raw) - cursor.offset) // 4:  # each name takes 4 bytes at least
        raise InputError(f"truncated joint state ({len(raw)} bytes): {count} names")
    names = tuple(cursor.string() for _ in range(count))
    names_end = cursor.offset
    position = cursor.doubles()
    velocity = cursor.doubles()
    cursor.doubles()  # effort: not used, but a message must be whole
    return DecodedJointState(int(sec) * 1_000_000_000 + int(nanosec), names, position,
                             velocity, names_end, order)


class _Layout(NamedTuple):
    """Where a known names block's message keeps its numbers (one value per name)."""

    order: str
    encapsulation: bytes
    """The message's first two bytes."""
    block: bytes
    """The names block's bytes, from ``frame_id`` on."""
    names: int
    position_count: int
    velocity_count: int
    effort_count: int
    """Offsets of the three sequences' counts, bytes."""
    values: int
    """Offset of the first position; the velocities follow after their count, so
    ``2 names + 1`` doubles from here hold both (and the count's 8 bytes between)."""
    take: np.ndarray
    """Indices into those doubles: the controlled joints' positions, then velocities."""


class JointStateCdrReader:
    """:class:`~rbfntsm_controller.conversions.JointStateReader` for the CDR bytes of
    ``sensor_msgs/JointState``: the same checks, the same values, the same reasons
    (plus the ones for bytes that are not a JointState, see the module docstring).
    """

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self._layout: _Layout | None = None

    def read(self, raw: bytes) -> tuple[int, np.ndarray, np.ndarray]:
        """(stamp_ns, positions rad, velocities rad/s) in ``joints`` order, float64 (n,),
        finite; or InputError.
        """
        layout = self._layout
        if layout is None or not raw.startswith(layout.encapsulation) \
                or not raw.startswith(layout.block, FRAME_ID_OFFSET):
            return self._read_decoded(raw)
        # the fast path: the names block of the last good message, so the same offsets
        # if the sequences have one value per name (else the full decode says what is wrong)
        order, n, size = layout.order, layout.names, len(raw)
        uint32 = _UINT32[order].unpack_from
        if size < layout.effort_count + 4 or uint32(raw, layout.position_count)[0] != n \
                or uint32(raw, layout.velocity_count)[0] != n:
            return self._read_decoded(raw)
        efforts = uint32(raw, layout.effort_count)[0]
        if efforts and _align(layout.effort_count + 4, 8) + 8 * efforts > size:
            return self._read_decoded(raw)
        # one fancy index: a copy (the core keeps the arrays; the bytes are rclpy's)
        values = np.frombuffer(raw, _DOUBLES[order], 2 * n + 1, layout.values)[layout.take]
        if order != _NATIVE:
            values = values.astype(np.float64)
        if not all_finite(values):
            raise InputError("joint state has non-finite positions or velocities "
                             "for controlled joints")
        sec, nanosec = _STAMP[order].unpack_from(raw, CDR_HEADER)
        k = len(self.joints)
        return sec * 1_000_000_000 + nanosec, values[:k], values[k:]

    def _read_decoded(self, raw: bytes) -> tuple[int, np.ndarray, np.ndarray]:
        state = decode_joint_state(bytes(raw))
        index = joint_index(state.names, self.joints)
        position, velocity = pick_joints(len(state.names), index, state.position,
                                         state.velocity)
        self._layout = _layout(raw, state, index)
        return state.stamp_ns, position, velocity


_NATIVE = "<" if np.little_endian else ">"


def _layout(raw: bytes, state: DecodedJointState, index: np.ndarray) -> _Layout:
    """The offsets of a message with ``state``'s names block and one value per name
    (at least one: the controlled joints are among them).
    """
    n = len(state.names)
    position_count = _align(state.names_end, 4)
    values = _align(position_count + 4, 8)
    velocity_count = values + 8 * n  # 4 bytes short of 8-aligned: 4 of padding follow
    velocity = _align(velocity_count + 4, 8)
    assert velocity == velocity_count + 8, "CDR: the velocities are one double after"
    return _Layout(state.byte_order, bytes(raw[:2]), bytes(raw[FRAME_ID_OFFSET:state.names_end]),
                   n, position_count, velocity_count, velocity + 8 * n, values,
                   np.concatenate([index, index + n + 1]))
