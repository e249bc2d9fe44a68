"""Trajectories as tables (PointTable, SegmentTable) give what trajectories of single
points give, to the bit: the accepted points, the pieces, every sampled reference,
and the same rejection for the same fault."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rbfntsm_controller.errors import TrajectoryError
from rbfntsm_controller.trajectory import (
    JointTrajectory,
    PointTable,
    TrajectoryPoint,
    TrajectorySampler,
    accept_trajectory,
    trajectory_segments,
)

JOINTS = ("a", "b", "c")
S = 1_000_000_000


def as_table(points: list[TrajectoryPoint]) -> PointTable:
    def column(field):
        values = [getattr(point, field) for point in points]
        return None if values[0] is None else np.array(values)
    return PointTable(np.array([point.time for point in points]), column("positions"),
                      column("velocities"), column("accelerations"), column("effort"))


def random_points(rng, count, names, fields):
    times = np.cumsum(rng.uniform(0.001, 0.5, count))
    return [TrajectoryPoint(float(times[k]), *(rng.normal(size=len(names)) if field else None
                                               for field in fields)) for k in range(count)]


def sampled(trajectory, rng, join_ns, now_ns):
    accepted = accept_trajectory(trajectory, JOINTS, now_ns,
                                 allow_partial_joints=len(trajectory.joint_names) < 3)
    segments = trajectory_segments(accepted)
    sampler = TrajectorySampler(accepted, rng.normal(size=3), rng.normal(size=3),
                                join_ns=join_ns, segments=segments)
    stamps = np.linspace(join_ns - S // 10, sampler.end_ns + S // 10, 61).astype(np.int64)
    return (segments.point_ns.tolist(), sampler.end_ns, sampler.times.tolist(),
            [tuple(np.asarray(part).tolist() for part in sampler.sample(int(stamp)))
             for stamp in stamps],
            [(point.time, point.positions.tolist()) for point in sampler.points])


@pytest.mark.parametrize("fields", [(1, 0, 0), (1, 1, 0), (1, 1, 1)])  # linear, cubic, quintic
@pytest.mark.parametrize("names", [("a", "b", "c"), ("c", "a", "b"), ("c", "a")])
def test_a_table_and_its_points_sample_to_the_same_bits(fields, names):
    rng = np.random.default_rng(len(names) * 10 + sum(fields))
    for case in range(30):
        points = random_points(rng, int(rng.integers(1, 30)), names, fields)
        start_ns = int(rng.integers(0, 3)) * S
        join_ns = S + int(rng.integers(-5, 5)) * S // 10  # joins before, at, between points
        one = JointTrajectory(names, tuple(points), start_ns)
        table = JointTrajectory(names, as_table(points), start_ns)
        seed = int(rng.integers(1 << 30))
        assert sampled(one, np.random.default_rng(seed), join_ns, S) == sampled(
            table, np.random.default_rng(seed), join_ns, S), case


def faulty(fault: str) -> list[TrajectoryPoint]:
    points = random_points(np.random.default_rng(1), 6, JOINTS, (1, 1, 0))
    if fault == "time":
        points[4] = points[4]._replace(time=points[3].time)
    elif fault == "negative time":
        points[0] = points[0]._replace(time=-0.5)
    elif fault == "nan time":
        points[2] = points[2]._replace(time=math.nan)
    elif fault == "nan position":
        points[3].positions[1] = math.nan
    elif fault == "nan velocity before a bad time":
        points[1].velocities[2] = math.inf
        points[4] = points[4]._replace(time=0.0)
    elif fault == "bad time before a nan position":
        points[1] = points[1]._replace(time=0.0)
        points[3].positions[0] = math.nan
    elif fault == "effort":
        points = [point._replace(effort=np.ones(3)) for point in points]
    elif fault == "sizes":
        points = [point._replace(velocities=np.ones(2)) for point in points]
    elif fault == "no positions":
        points = [point._replace(positions=np.zeros(0)) for point in points]
    return points


@pytest.mark.parametrize("fault", [
    "time", "negative time", "nan time", "nan position", "nan velocity before a bad time",
    "bad time before a nan position", "effort", "sizes", "no positions"])
def test_a_table_is_rejected_for_what_its_points_are_rejected_for(fault):
    points = faulty(fault)
    reasons = []
    for trajectory in (JointTrajectory(JOINTS, tuple(points)),
                       JointTrajectory(JOINTS, as_table(points))):
        with pytest.raises(TrajectoryError) as error:
            accept_trajectory(trajectory, JOINTS, S)
        reasons.append(str(error.value))
    assert reasons[0] == reasons[1]
    assert reasons[0].startswith("point")


def rclpy_message(counts_per_point):
    from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
    from trajectory_msgs.msg import JointTrajectoryPoint

    rng = np.random.default_rng(5)
    msg = JointTrajectoryMsg(joint_names=["a", "b"])
    for k, counts in enumerate(counts_per_point):
        point = JointTrajectoryPoint(**{field: rng.normal(size=count).tolist() for field, count
                                        in zip(("positions", "velocities", "accelerations"),
                                               counts, strict=True)})
        point.time_from_start.sec, point.time_from_start.nanosec = k, 123_456_789
        msg.points.append(point)
    return msg


def test_a_message_whose_points_match_becomes_a_table_of_the_same_values():
    from rbfntsm_controller.conversions import trajectory_from_msg

    msg = rclpy_message([(2, 2, 0)] * 5)
    trajectory = trajectory_from_msg(msg)
    assert isinstance(trajectory.points, PointTable)
    for point, row in zip(msg.points, trajectory.points, strict=True):
        assert row.time == (point.time_from_start.sec * S + point.time_from_start.nanosec) * 1e-9
        np.testing.assert_array_equal(row.positions, point.positions)
        np.testing.assert_array_equal(row.velocities, point.velocities)
        assert row.accelerations is None and row.effort is None


def test_a_message_whose_points_differ_keeps_them_one_by_one():
    from rbfntsm_controller.conversions import trajectory_from_msg

    trajectory = trajectory_from_msg(rclpy_message([(2, 2, 0), (2, 0, 0), (3, 0, 0)]))
    assert isinstance(trajectory.points, tuple) and len(trajectory.points) == 3
    with pytest.raises(TrajectoryError, match="point 2: positions has 3 values for 2 joints"):
        accept_trajectory(trajectory, ("a", "b"), S)


def test_point_times_past_int64_nanoseconds_are_rounded_as_python_does():
    # time_from_start is an int32 of seconds on the wire, but a trajectory built in
    # Python (a file, a test) may say anything finite: 1e10 s is 1e19 ns, past int64
    points = [TrajectoryPoint(1.0, np.zeros(3)), TrajectoryPoint(1e10, np.ones(3))]
    start_ns = 5 * S
    for trajectory in (JointTrajectory(JOINTS, tuple(points), start_ns),
                       JointTrajectory(JOINTS, as_table(points), start_ns)):
        accepted = accept_trajectory(trajectory, JOINTS, S)
        assert trajectory_segments(accepted).point_ns.tolist() == [
            start_ns + S, start_ns + round(1e10 * 1e9)]
