"""The socket pair between the controller and its intake process (nodes/intake_link.py),
both ends in this process: requests answered by sequence number, values that are not
replies queued, a silent or closed controller turned into a refusal, not a hang.
"""

from __future__ import annotations

import socket
import struct
import threading

import numpy as np
import pytest

from rbfntsm_controller.conversions import trajectory_from_msg
from rbfntsm_controller.execution import GoalEvent, Outcome
from rbfntsm_controller.nodes.intake_link import (
    FRAME_HEADER,
    MAX_FRAME_BYTES,
    DurationFields,
    GoalFields,
    GoalsEnded,
    Link,
    Reply,
    ToleranceEntry,
    TrajectoryRequest,
)
from rbfntsm_controller.trajectory import JointTrajectory, PointTable
from rbfntsm_controller.trajectory_status import TrajectoryStatus


@pytest.fixture
def ends():
    controller_end, intake_end = socket.socketpair()
    controller, intake = Link(controller_end, name="c"), Link(intake_end, name="i")
    try:
        yield controller, intake
    finally:
        intake.close()
        controller.close()


def table(points: int = 3) -> JointTrajectory:
    times = np.arange(1, points + 1, dtype=float)
    positions = np.column_stack([times * 0.1, -times * 0.1])
    return JointTrajectory(("joint1", "joint2"),
                           PointTable(times, positions, np.zeros_like(positions), None, None))


def answer_with(controller: Link, status_of) -> threading.Thread:
    """The controller's side: answer one request with ``status_of(request)``."""
    def serve() -> None:
        seq, request = controller.incoming.get(timeout=5.0)
        controller.send(Reply(seq, status_of(request)))
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    return thread


def test_a_request_gets_its_own_reply_with_the_trajectory_arriving_whole(ends):
    controller, intake = ends
    goal = GoalFields((ToleranceEntry("joint1", 0.1, -1.0, 0.0),), (), DurationFields(2, 5))
    seen = []

    def status_of(request):
        seen.append(request)
        return TrajectoryStatus(True, "", request.received_ns, points=request.points)
    thread = answer_with(controller, status_of)
    reply = intake.request(TrajectoryRequest("action", 123, table(), 3, goal=goal))
    thread.join()
    assert reply.status == TrajectoryStatus(True, "", 123, points=3)
    [request] = seen
    assert request.goal == goal and request.source == "action"
    np.testing.assert_array_equal(request.trajectory.points.positions, table().points.positions)
    # the session takes what came as it took a message
    assert trajectory_from_msg(request.trajectory) is request.trajectory


def test_a_controller_that_does_not_answer_is_a_timeout_not_a_hang(ends):
    _, intake = ends
    with pytest.raises(TimeoutError, match="the controller did not answer"):
        intake.request(TrajectoryRequest("topic", 1, None, 0, error=("x", "INVALID_GOAL")),
                       timeout=0.2)


def test_a_closed_controller_ends_a_waiting_request_at_once(ends):
    controller, intake = ends
    threading.Timer(0.2, controller.close).start()
    with pytest.raises(TimeoutError, match="the controller has gone"):
        intake.request(TrajectoryRequest("topic", 1, table(), 3), timeout=30.0)
    assert intake.closed.wait(5.0)
    intake.send(GoalsEnded(()))  # sending to a closed link is dropped, not raised


def test_values_that_are_not_replies_are_queued_in_order(ends):
    controller, intake = ends
    events = [GoalsEnded((GoalEvent("ab" * 16, Outcome.SUCCEEDED, "SUCCESSFUL", "goal reached"),)),
              GoalsEnded(())]
    for value in events:
        controller.send(value)
    assert [intake.incoming.get(timeout=5.0) for _ in events] == events
    # a reply nobody waits for (a request that timed out) is dropped
    controller.send(Reply(99, None))
    controller.send(GoalsEnded(()))
    assert intake.incoming.get(timeout=5.0) == GoalsEnded(())


def test_a_prepared_10000_point_trajectory_arrives_whole_its_arrays_out_of_band(ends):
    from rbfntsm_controller.params import load_controller_params
    from rbfntsm_controller.session import PreparedGoal, prepare_trajectory

    from paths import CONFIG_DIR

    controller, intake = ends
    params = load_controller_params(CONFIG_DIR / "paper_2dof_stable.yaml")
    trajectory = table(10_000)
    prepared = prepare_trajectory(params, trajectory, 10**18)
    assert isinstance(prepared, PreparedGoal)
    intake.send((7, TrajectoryRequest("topic", 10**18, trajectory, 10_000, prepared=prepared)))
    seq, request = controller.incoming.get(timeout=5.0)
    assert seq == 7 and request.points == 10_000
    sent, came = prepared.prepared.segments, request.prepared.prepared.segments
    assert came.point_ns.dtype == np.int64
    np.testing.assert_array_equal(came.point_ns, sent.point_ns)
    for name in ("times", "position", "velocity", "acceleration"):
        np.testing.assert_array_equal(getattr(came.segments, name), getattr(sent.segments, name))
    np.testing.assert_array_equal(request.trajectory.points.positions, trajectory.points.positions)
    assert request.prepared.status == prepared.status


@pytest.mark.parametrize("header", [FRAME_HEADER.pack(MAX_FRAME_BYTES + 1, 0),
                                    FRAME_HEADER.pack(8, 2**32 - 1),
                                    FRAME_HEADER.pack(8, 1) + struct.pack("!Q", 2**62)],
                         ids=["pickle", "buffer count", "buffer"])
def test_a_frame_claiming_more_than_a_gibibyte_ends_the_link_not_the_memory(header):
    ours, theirs = socket.socketpair()
    link = Link(ours, name="c")
    try:
        theirs.sendall(header)
        assert link.closed.wait(5.0), "the link did not end"
        assert link.incoming.empty()
    finally:
        link.close()
        theirs.close()


def test_the_end_of_the_other_side_mid_frame_ends_the_link():
    ours, theirs = socket.socketpair()
    link = Link(ours, name="c")
    try:
        theirs.sendall(FRAME_HEADER.pack(100, 1) + struct.pack("!Q", 10) + b"partial")
        theirs.close()
        assert link.closed.wait(5.0), "the link did not end"
        assert link.incoming.empty()
    finally:
        link.close()
