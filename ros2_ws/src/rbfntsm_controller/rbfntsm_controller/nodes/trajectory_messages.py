"""JointTrajectory <-> trajectory_msgs, and the status the controller publishes on it.

The controller answers each ``~/joint_trajectory`` message on ``~/trajectory_status``
(``std_msgs/String``) with one JSON object::

    {"accepted": true, "reason": "", "stamp_ns": 1712345678901234567,
     "joints": ["joint1", "joint2"], "points": 11, "duration": 10.0,
     "start_ns": 1712345678901234567,
     "request": {"joint_names": ["joint2", "joint1"], "points": 11,
                 "stamp_ns": 0, "end_ns": 10000000000}}

``stamp_ns`` is the controller's clock (ROS time, sim time with ``use_sim_time``)
when it decided; ``start_ns`` when the trajectory starts (header.stamp, or the
receipt time for a zero stamp); ``joints`` the controller's order. A rejected
trajectory has ``"accepted": false`` and the reason, and no ``joints``, ``points``,
``duration``, ``start_ns``. ``request`` summarises the message as received (names
as sent, point count, header stamp, last time_from_start), so a sender can tell its
answer from the answer to somebody else's trajectory.
"""

from __future__ import annotations

import json
from typing import Any, NamedTuple

from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from ..conversions import ns_to_stamp_fields, stamp_to_ns
from ..trajectory import JointTrajectory

STATUS_TOPIC = "trajectory_status"
TRAJECTORY_TOPIC = "joint_trajectory"


def trajectory_to_msg(trajectory: JointTrajectory, stamp_ns: int = 0) -> JointTrajectoryMsg:
    """A message for ``trajectory``; ``stamp_ns`` 0 means "start on receipt"."""
    sec, nanosec = ns_to_stamp_fields(stamp_ns)
    msg = JointTrajectoryMsg()
    msg.header.stamp = TimeMsg(sec=sec, nanosec=nanosec)
    msg.joint_names = list(trajectory.joint_names)
    for point in trajectory.points:
        sec, nanosec = ns_to_stamp_fields(round(point.time * 1e9))
        msg.points.append(JointTrajectoryPoint(
            positions=[float(v) for v in point.positions],
            velocities=[] if point.velocities is None else [float(v) for v in point.velocities],
            accelerations=([] if point.accelerations is None
                           else [float(v) for v in point.accelerations]),
            time_from_start=DurationMsg(sec=sec, nanosec=nanosec)))
    return msg


def request_summary(msg: JointTrajectoryMsg) -> dict[str, Any]:
    """What identifies a trajectory message in its status (see the module doc)."""
    return {"joint_names": list(msg.joint_names), "points": len(msg.points),
            "stamp_ns": stamp_to_ns(msg.header.stamp),
            "end_ns": stamp_to_ns(msg.points[-1].time_from_start) if msg.points else 0}


class TrajectoryStatus(NamedTuple):
    """The controller's verdict on one trajectory message."""

    accepted: bool
    reason: str
    stamp_ns: int
    joints: tuple[str, ...] = ()
    points: int = 0
    duration: float = 0.0
    start_ns: int | None = None
    request: dict[str, Any] | None = None

    def to_json(self) -> str:
        fields: dict[str, Any] = {"accepted": self.accepted, "reason": self.reason,
                                  "stamp_ns": self.stamp_ns}
        if self.accepted:
            fields.update(joints=list(self.joints), points=self.points,
                          duration=self.duration, start_ns=self.start_ns)
        if self.request is not None:
            fields["request"] = self.request
        return json.dumps(fields)

    @classmethod
    def from_json(cls, text: str) -> "TrajectoryStatus":
        """Parse a status message; raises ValueError when it is not one."""
        try:
            fields = json.loads(text)
            return cls(bool(fields["accepted"]), str(fields["reason"]), int(fields["stamp_ns"]),
                       tuple(fields.get("joints", ())), int(fields.get("points", 0)),
                       float(fields.get("duration", 0.0)), fields.get("start_ns"),
                       fields.get("request"))
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"not a trajectory status: {text!r} ({exc})") from None
