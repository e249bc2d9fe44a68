"""Trajectories read from CDR into arrays and written back (trajectory_cdr.py), against
rosbags' general codec: the same values, the same bytes, whatever the alignment."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rbfntsm_controller.bags import jazzy_typestore
from rbfntsm_controller.errors import InputError
from rbfntsm_controller.nodes.trajectory_intake import (
    STATUS_TYPE,
    TRAJECTORY_TYPE,
    TrajectoryCodec,
)
from rbfntsm_controller.trajectory_cdr import ReceivedTrajectory, decode_trajectory
from rbfntsm_controller.trajectory_status import TrajectoryStatus

STORE = jazzy_typestore()
TYPES = STORE.types
RNG = np.random.default_rng(3)


def message(names, counts_per_point, *, frame_id="base", stamp=(3, 7)):
    """A rosbags JointTrajectory whose point k has counts_per_point[k] values per field."""
    point = TYPES["trajectory_msgs/msg/JointTrajectoryPoint"]
    duration = TYPES["builtin_interfaces/msg/Duration"]
    header = TYPES["std_msgs/msg/Header"](
        stamp=TYPES["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1]),
        frame_id=frame_id)
    points = [point(*(RNG.normal(size=count) for count in counts),
                    time_from_start=duration(sec=k // 3, nanosec=(k * 333_333_333) % 10**9))
              for k, counts in enumerate(counts_per_point)]
    return TYPES[TRAJECTORY_TYPE](header=header, joint_names=list(names), points=points)


def encoded(msg, little_endian=True) -> bytes:
    return bytes(STORE.serialize_cdr(msg, TRAJECTORY_TYPE, little_endian=little_endian))


LAYOUTS = [counts for counts in itertools.product((1, 2, 3, 7), (0, 1), (0, 1), (0, 1))]


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("number", [0, 1, 2, 3, 6])
@pytest.mark.parametrize("name_length", [1, 2, 4, 5])  # shifts the points by 4 mod 8
def test_arrays_hold_what_rosbags_decodes(little_endian, number, name_length):
    for n, with_velocity, with_acceleration, with_effort in LAYOUTS:
        counts = (n, n * with_velocity, n * with_acceleration, n * with_effort)
        names = [f"{k}" * name_length for k in range(n)]
        msg = message(names, [counts] * number, frame_id="x" * name_length)
        received = decode_trajectory(encoded(msg, little_endian))
        assert received is not None
        assert received.joint_names == tuple(names) and received.frame_id == msg.header.frame_id
        assert received.stamp == (3, 7) and len(received.points) == number
        for k, point in enumerate(msg.points):
            row = received.points[k]
            np.testing.assert_array_equal(row.positions, point.positions)
            for field in ("velocities", "accelerations", "effort"):
                values = getattr(row, field)
                expected = getattr(point, field)
                assert (values is None) == (expected.size == 0)
                if values is not None:
                    np.testing.assert_array_equal(values, expected)
            nanoseconds = point.time_from_start.sec * 10**9 + point.time_from_start.nanosec
            assert row.time == nanoseconds * 1e-9


def test_points_laid_out_differently_are_left_to_the_general_decoder():
    msg = message(["a", "b"], [(2, 2, 0, 0), (2, 0, 0, 0), (2, 2, 0, 0)])
    raw = encoded(msg)
    assert decode_trajectory(raw) is None
    decoded = TrajectoryCodec().decode(raw)
    assert not isinstance(decoded, ReceivedTrajectory) and len(decoded.points) == 3


@pytest.mark.parametrize("cut", [3, 10, 30, -9, -1])
def test_cut_bytes_are_refused_or_left_to_the_general_decoder(cut):
    raw = encoded(message(["a", "b"], [(2, 2, 0, 0)] * 4))[:cut]
    try:
        received = decode_trajectory(raw)
    except InputError as exc:
        assert "truncated" in str(exc) or "CDR" in str(exc)
    else:
        assert received is None
        with pytest.raises(InputError, match="cannot decode"):
            TrajectoryCodec().decode(raw)


def test_a_huge_point_count_is_refused_without_allocating_it():
    raw = encoded(message(["a"], []))  # ends with the points' count, 0
    assert raw[-4:] == bytes(4)
    with pytest.raises(InputError, match="truncated"):
        decode_trajectory(raw[:-4] + (2**32 - 1).to_bytes(4, "little") + bytes(96))


@pytest.mark.parametrize("accepted", [True, False])
@pytest.mark.parametrize("name_length", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("reason", ["", "x", "point 3 has no positions", "é" * 5])
def test_the_status_embeds_the_points_as_rosbags_would(accepted, name_length, reason):
    codec = TrajectoryCodec()
    names = ["j" * name_length, "k" * (name_length + 1)]
    for counts in [(2, 2, 2, 0), (2, 0, 0, 0), (2, 2, 0, 2)]:
        for number in (1, 4, 5):
            raw = encoded(message(names, [counts] * number, frame_id="f" * name_length))
            status = TrajectoryStatus(accepted, "" if accepted else reason, 5_000_000_001,
                                      tuple(names), number, 2.0, 5_000_000_001 if accepted
                                      else None, after_state_ns=4_990_000_000)
            fast = codec.encode_status(status, codec.decode(raw), source="topic",
                                       points=number)
            general = codec.encode_status(status, STORE.deserialize_cdr(raw, TRAJECTORY_TYPE),
                                          source="topic", points=number)
            assert fast == general
            assert len(STORE.deserialize_cdr(fast, STATUS_TYPE).trajectory.points) == number
