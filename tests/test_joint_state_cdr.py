"""Joint states read from their CDR bytes (the controller's raw subscription).

:class:`~rbfntsm_controller.joint_state_cdr.JointStateCdrReader` must give what
:class:`~rbfntsm_controller.conversions.JointStateReader` gives for the decoded message,
to the bit, with the same reasons for the states it refuses; bytes that are not a
JointState (truncated, hostile, another encapsulation) are refused with a short reason,
and a session skips them and counts them as it counts every skipped state. rclpy's own
serialisation is in tests/test_controller_messages.py's neighbourhood: here the bytes
come from rosbags (both byte orders) and from rclpy when it is importable.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from rbfntsm_controller.bags import jazzy_typestore
from rbfntsm_controller.conversions import JointStateReader
from rbfntsm_controller.errors import InputError
from rbfntsm_controller.joint_state_cdr import JointStateCdrReader, decode_joint_state
from rbfntsm_controller.params import from_parameters, load_controller_params
from rbfntsm_controller.session import ControllerSession, StepKind

from paths import CONFIG_DIR

STORE = jazzy_typestore()
TYPES = STORE.types
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINTS = ("joint1", "joint2")  # the paper arm's
MS = 1_000_000


def joint_state(stamp_ns: int, names, position, velocity, effort=(), frame_id: str = ""):
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    header = TYPES["std_msgs/msg/Header"](
        stamp=TYPES["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id)
    return TYPES[JOINT_STATE](header=header, name=list(names),
                              position=np.asarray(position, dtype=float),
                              velocity=np.asarray(velocity, dtype=float),
                              effort=np.asarray(effort, dtype=float))


def cdr(msg, little_endian: bool = True) -> bytes:
    return bytes(STORE.serialize_cdr(msg, JOINT_STATE, little_endian=little_endian))


def outcome(read, value):
    """(stamp, position bytes, velocity bytes) or the InputError's reason."""
    try:
        stamp_ns, position, velocity = read(value)
    except InputError as exc:
        return str(exc)
    assert position.dtype == np.float64 and velocity.dtype == np.float64
    assert position.dtype.isnative and position.flags.c_contiguous
    return stamp_ns, position.tobytes(), velocity.tobytes()


def stream():
    """States as a driver sends them, then the ways one can be wrong, then good again."""
    names = ("extra", "joint2", "joint1")
    rng = np.random.default_rng(11)
    def moving(k):  # smooth, with every bit of a double in use
        return 1e-3 * k + rng.normal(scale=1e-5, size=3), rng.normal(scale=1e-2, size=3)

    for k in range(1, 6):
        yield joint_state(k * MS, names, *moving(k), [np.nan] * 3, frame_id="base")
    yield joint_state(6 * MS, names, [0.0, np.nan, 1.0], [0.0, 0.0, 0.0])  # NaN, joint_b
    yield joint_state(7 * MS, names, [np.nan, 0.5, 1.0], [0.0, 0.0, 0.0])  # NaN, an extra joint
    yield joint_state(8 * MS, names, [0.0, 0.5, 1.0], [0.0, np.inf, 0.0])
    yield joint_state(9 * MS, names, [0.0, 0.5], [0.0, 0.0, 0.0])  # one position short
    yield joint_state(10 * MS, names, [0.0, 0.5, 1.0], [0.0, 0.0, 0.0, 0.0])
    yield joint_state(11 * MS, ("joint1", "joint1", "joint2"), [1.0] * 3, [0.0] * 3)
    yield joint_state(12 * MS, ("joint1", "other"), [1.0] * 2, [0.0] * 2)
    yield joint_state(13 * MS, JOINTS, [0.25, -0.5], [1e-300, -0.0], [])  # another layout
    yield joint_state(14 * MS, JOINTS, [0.5, -0.25], [0.0, 0.0], [1.0, 2.0])
    yield joint_state(15 * MS, (*JOINTS, "extra"), [0.5, -0.25, 3.0], [0.0, 0.0, 9.0])
    for k in range(16, 19):
        yield joint_state(k * MS, names, *moving(k), [np.nan] * 3, frame_id="base")


@pytest.mark.parametrize("little_endian", [True, False], ids=["little-endian", "big-endian"])
def test_the_bytes_read_to_what_the_decoded_message_reads_to_the_bit(little_endian):
    from_bytes, from_message = JointStateCdrReader(JOINTS), JointStateReader(JOINTS)
    outcomes = []
    for msg in stream():
        expected = outcome(from_message.read, msg)
        assert outcome(from_bytes.read, cdr(msg, little_endian)) == expected
        outcomes.append(expected)
    reasons = [o for o in outcomes if isinstance(o, str)]
    assert len(reasons) == 6 and len(outcomes) - len(reasons) == 12
    assert any("non-finite" in r for r in reasons) and any("more than once" in r for r in reasons)
    assert any("names but" in r for r in reasons) and any("lacks joints" in r for r in reasons)


def test_the_byte_orders_can_alternate():
    reader = JointStateCdrReader(JOINTS)
    msg = joint_state(5 * MS, JOINTS, [0.1, 0.2], [0.3, 0.4])
    first = outcome(reader.read, cdr(msg))
    assert outcome(reader.read, cdr(msg, little_endian=False)) == first
    assert outcome(reader.read, cdr(msg)) == first


def test_rclpy_bytes_read_as_rosbags_bytes():
    serialization = pytest.importorskip("rclpy.serialization")
    JointState = pytest.importorskip("sensor_msgs.msg").JointState
    reader = JointStateCdrReader(JOINTS)
    for k, names in enumerate((("x", "joint2", "joint1"), JOINTS, ("joint1", "joint2", "x"))):
        msg = JointState(name=list(names), position=[0.1 * k, 0.2, 0.3][:len(names)],
                         velocity=[0.4, 0.5, -0.6][:len(names)], effort=[])
        msg.header.stamp.sec, msg.header.stamp.nanosec = 3, k
        raw = serialization.serialize_message(msg)
        expected = outcome(JointStateReader(JOINTS).read, msg)
        assert outcome(reader.read, raw) == expected
        assert outcome(reader.read, raw) == expected  # the fast path


def test_truncated_bytes_are_refused_with_a_short_reason():
    raw = cdr(joint_state(5 * MS, ("joint2", "joint1"), [0.1, 0.2], [0.3, 0.4], [1.0, 2.0],
                          frame_id="base"))
    reader = JointStateCdrReader(JOINTS)
    good = outcome(reader.read, raw)
    assert not isinstance(good, str)
    for length in range(len(raw)):
        for each in (reader, JointStateCdrReader(JOINTS)):  # fast path, full decode
            reason = outcome(each.read, raw[:length])
            assert isinstance(reason, str) and len(reason) < 100, (length, reason)
    assert outcome(reader.read, raw) == good


@pytest.mark.parametrize("patch, reason", [
    (lambda raw: b"\x00\x07" + raw[2:], "not a plain-CDR joint state (encapsulation 0x0007)"),
    (lambda raw: b"\x01\x01" + raw[2:], "not a plain-CDR"),
    (lambda raw: raw[:20] + struct.pack("<I", 0xFFFFFFFF) + raw[24:], "truncated"),  # names
    (lambda raw: raw[:24] + struct.pack("<I", 0x7FFFFFFF) + raw[28:], "truncated"),  # a name
    (lambda raw: raw[:28] + b"jo\xffnt2\x00" + raw[35:], "not UTF-8"),
    (lambda raw: raw[:34] + b"X" + raw[35:], "without its terminating NUL"),
], ids=["xcdr2", "not cdr", "name count", "name length", "not utf-8", "no nul"])
def test_hostile_bytes_are_refused_with_the_reason(patch, reason):
    raw = cdr(joint_state(5 * MS, ("joint2", "joint1"), [0.1, 0.2], [0.3, 0.4]))
    assert raw[20:35] == struct.pack("<I", 2) + struct.pack("<I", 7) + b"joint2\x00"
    knowing = JointStateCdrReader(JOINTS)
    knowing.read(raw)  # it knows the layout: the fast path looks first
    for reader in (JointStateCdrReader(JOINTS), knowing):
        with pytest.raises(InputError) as caught:
            reader.read(patch(raw))
        assert reason in str(caught.value)


def test_sequence_counts_beyond_the_bytes_are_refused():
    raw = bytearray(cdr(joint_state(5 * MS, JOINTS, [0.1, 0.2], [0.3, 0.4], [1.0, 2.0])))
    reader = JointStateCdrReader(JOINTS)
    reader.read(bytes(raw))
    names_end = decode_joint_state(bytes(raw)).names_end
    count = names_end + -names_end % 4  # the positions' count
    # position, velocity, effort counts: a count, 2 doubles (8-aligned), 4 bytes of padding
    for offset in (count, count + 20, count + 44):
        assert struct.unpack_from("<I", raw, offset) == (2,)
        hostile = bytearray(raw)
        struct.pack_into("<I", hostile, offset, 0x10000000)
        with pytest.raises(InputError, match="truncated"):
            reader.read(bytes(hostile))


def test_random_bytes_raise_nothing_but_input_errors():
    rng = np.random.default_rng(3)
    raw = cdr(joint_state(5 * MS, JOINTS, [0.1, 0.2], [0.3, 0.4], [1.0, 2.0]))
    reader = JointStateCdrReader(JOINTS)
    for _ in range(2000):
        hostile = bytearray(raw)
        for position in rng.integers(0, len(raw), size=rng.integers(1, 4)):
            hostile[position] = int(rng.integers(0, 256))
        outcome(reader.read, bytes(hostile))  # a value or a reason, nothing else
        outcome(reader.read, raw)


def test_a_session_answers_bytes_as_it_answers_the_message():
    params = load_controller_params(CONFIG_DIR / "paper_2dof_stable.yaml")  # rbfntsmstw
    assert params.joints == JOINTS
    from_bytes, from_message = ControllerSession(params), ControllerSession(params)
    kinds = []
    for msg in stream():
        expected = from_message.on_joint_state(msg, 0)
        answer = from_bytes.on_joint_state(cdr(msg), 0)
        assert (answer.kind, answer.reason) == (expected.kind, expected.reason)
        if expected.effort is not None:
            assert answer.effort.tobytes() == expected.effort.tobytes()
        kinds.append(expected.kind)
    assert kinds.count(StepKind.COMMAND) > 5 and StepKind.SKIPPED in kinds
    assert from_bytes.health(0).skipped == from_message.health(0).skipped


def test_hostile_bytes_are_skipped_and_counted_by_the_session():
    session = ControllerSession(from_parameters({
        "law": "pid", "joints": list(JOINTS), "pid.kp": [10.0, 10.0], "pid.ki": [0.0, 0.0],
        "pid.kd": [0.0, 0.0], "pid.k_ff": [0.0, 0.0]}))
    raw = cdr(joint_state(5 * MS, JOINTS, [0.1, 0.2], [0.3, 0.4]))
    assert session.on_joint_state(raw, 0).kind is StepKind.COMMAND
    skipped = session.on_joint_state(raw[:30], 0)
    assert skipped.kind is StepKind.SKIPPED and skipped.effort is None
    assert skipped.reason.startswith("truncated joint state")
    health = session.health(0)
    assert health.steps == 1 and health.last_skip == skipped.reason
    assert sum(health.skipped.values()) == 1
