"""A message's CDR bytes exactly: cut at the message's end, the alignment padding zeroed.

``rclpy.serialization.serialize_message`` returns the bytes rmw_fastrtps wrote into a
buffer it sized by an estimate, and its length is that estimate: the bytes can run past
the message's end (a 2-joint ``JointTrajectoryControllerState``: 428 bytes for 388 of
message), and the alignment padding, like those extra bytes, holds whatever the buffer
held before (seen in our bags: fragments of Python source from the process's heap).
Readers that check the size refuse such a message (rosbags: "CDR message size
mismatch"), and a bag of them differs from run to run. :func:`exact_cdr` walks the
message's fields (rosidl's field types, classic CDR alignment counted after the 4-byte
encapsulation header), keeps the bytes up to the message's end and zeroes every byte
no field covers; it checks that the result deserialises to the same message.
"""

from __future__ import annotations

from typing import Any

from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import (
    AbstractNestedType,
    AbstractSequence,
    AbstractString,
    AbstractType,
    AbstractWString,
    BasicType,
    NamespacedType,
)

from .errors import RbfntsmError

ENCAPSULATION_BYTES = 4
PRIMITIVE_SIZES = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1,
                   "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float": 4,
                   "int64": 8, "uint64": 8, "double": 8}
"""Bytes (and alignment) of each rosidl primitive type in CDR."""


class CdrLayoutError(RbfntsmError):
    """A message whose CDR layout :func:`exact_cdr` does not know (wstring, long double),
    or whose walked layout does not deserialise to the message.
    """


def exact_cdr(msg: Any) -> bytes:
    """``serialize_message(msg)`` up to the message's end, every padding byte zero.

    Raises CdrLayoutError for a field type it cannot lay out, or when the result does
    not deserialise to ``msg`` (then the layout walked here is not the rmw's).
    """
    raw = serialize_message(msg)
    content: list[tuple[int, int]] = []
    end = ENCAPSULATION_BYTES + _walk_message(msg, 0, content)
    if end > len(raw):
        raise CdrLayoutError(f"{type(msg).__name__}: the walked layout ({end} bytes) is "
                             f"longer than the serialised message ({len(raw)} bytes)")
    exact = bytearray(end)
    exact[:ENCAPSULATION_BYTES] = raw[:ENCAPSULATION_BYTES]
    for start, stop in content:
        exact[ENCAPSULATION_BYTES + start:ENCAPSULATION_BYTES + stop] = \
            raw[ENCAPSULATION_BYTES + start:ENCAPSULATION_BYTES + stop]
    result = bytes(exact)
    if deserialize_message(result, type(msg)) != msg:
        raise CdrLayoutError(f"{type(msg).__name__}: the walked layout does not "
                             "deserialise to the message")
    return result


def _aligned(position: int, size: int) -> int:
    return (position + size - 1) // size * size


def _walk_message(msg: Any, position: int, content: list[tuple[int, int]]) -> int:
    fields = msg.get_fields_and_field_types()
    for name, slot in zip(fields, msg.SLOT_TYPES, strict=True):
        position = _walk(getattr(msg, name), slot, position, content)
    return position


def _primitive_size(slot: BasicType) -> int:
    try:
        return PRIMITIVE_SIZES[slot.typename]
    except KeyError:
        raise CdrLayoutError(f"no CDR layout for {slot.typename}") from None


def _walk(value: Any, slot: AbstractType, position: int,
          content: list[tuple[int, int]]) -> int:
    if isinstance(slot, BasicType):
        size = _primitive_size(slot)
        position = _aligned(position, size)
        content.append((position, position + size))
        return position + size
    if isinstance(slot, AbstractWString):
        raise CdrLayoutError("no CDR layout for wstring")
    if isinstance(slot, AbstractString):
        position = _aligned(position, 4)
        end = position + 4 + len(value.encode()) + 1  # length, bytes, NUL
        content.append((position, end))
        return end
    if isinstance(slot, NamespacedType):
        return _walk_message(value, position, content)
    if not isinstance(slot, AbstractNestedType):
        raise CdrLayoutError(f"no CDR layout for {type(slot).__name__}")
    if isinstance(slot, AbstractSequence):
        position = _aligned(position, 4)
        content.append((position, position + 4))
        position += 4
    element = slot.value_type
    if isinstance(element, BasicType):
        size, count = _primitive_size(element), len(value)
        if count == 0:  # Fast CDR aligns before the first element only
            return position
        position = _aligned(position, size)
        content.append((position, position + size * count))
        return position + size * count
    for item in value:
        position = _walk(item, element, position, content)
    return position
