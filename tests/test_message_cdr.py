"""exact_cdr: rclpy's CDR bytes cut at the message's end with the padding zeroed, the
bytes an independent serialiser (rosbags') writes for the same message."""

from __future__ import annotations

import array

import pytest
from builtin_interfaces.msg import Duration
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from test_msgs.msg import WStrings
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rbfntsm_controller.message_cdr import CdrLayoutError, exact_cdr

from golden import GOLDEN_BAGS

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def point(positions, velocities=(), seconds=0):
    return JointTrajectoryPoint(positions=list(positions), velocities=list(velocities),
                                time_from_start=Duration(sec=seconds, nanosec=7))


MESSAGES = {
    "joint state": ("sensor_msgs/msg/JointState",
                    JointState(name=["a", "bb", "ccc"], position=[1.0, 2.0, 3.0], effort=[])),
    "empty joint state": ("sensor_msgs/msg/JointState", JointState()),
    "odd frame id": ("sensor_msgs/msg/JointState",
                     JointState(name=["joint1"], velocity=[0.5])),
    "trajectory": ("trajectory_msgs/msg/JointTrajectory",
                   JointTrajectory(joint_names=["j1", "j22"],
                                   points=[point([0.1, 0.2], [0.0, 0.0], 1), point([0.3], [], 2)])),
    "float64 array": ("std_msgs/msg/Float64MultiArray",
                      Float64MultiArray(data=array.array("d", [1.5, -2.5]))),
    "string": ("std_msgs/msg/String", String(data="x" * 13)),
}


@pytest.mark.parametrize("typename, msg", MESSAGES.values(), ids=MESSAGES.keys())
def test_exact_cdr_is_what_an_independent_serialiser_writes(typename, msg):
    if typename == "sensor_msgs/msg/JointState":
        msg.header.frame_id = "base" if msg.name else "frame_of_7"
    exact = exact_cdr(msg)
    raw = serialize_message(msg)
    assert len(exact) <= len(raw)
    assert deserialize_message(exact, type(msg)) == msg
    # rosbags reads it strictly (no trailing bytes) and writes the same bytes back
    assert TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(exact, typename), typename) == exact


def test_rclpys_bytes_run_past_the_message_which_strict_readers_refuse():
    """Why exact_cdr exists: rclpy's length is rmw_fastrtps's estimate."""
    msg = MESSAGES["trajectory"][1]
    raw = serialize_message(msg)
    assert len(raw) > len(exact_cdr(msg))
    with pytest.raises(Exception, match="size mismatch"):
        TYPESTORE.deserialize_cdr(raw, "trajectory_msgs/msg/JointTrajectory")


def test_a_type_without_a_known_layout_is_refused():
    with pytest.raises(CdrLayoutError, match="wstring"):
        exact_cdr(WStrings())


@pytest.mark.parametrize("bag", GOLDEN_BAGS, ids=lambda path: path.name)
def test_every_recorded_message_decodes_strictly(bag):
    """What the stack publishes, as a recorder took it: rosbags, which refuses bytes
    past a message's end, decodes every message of every golden bag."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        count = 0
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)  # AnyReaderError: size mismatch
            count += 1
    assert count > 400
