"""The controller's per-step messages, serialised in place (CdrPatch), are the messages."""

import numpy as np
import pytest
from control_msgs.msg import JointTrajectoryControllerState
from rbfntsm_msgs.msg import LawState
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from rbfntsm_controller.core import CoreOutput
from rbfntsm_controller.laws.base import LawRecord
from rbfntsm_controller.message_cdr import exact_cdr
from rbfntsm_controller.nodes.controller_messages import ControllerStateMessages, StatePublishRate
from rbfntsm_controller.trajectory import Reference


def fields(msg):
    """Every field of a message, nested, float arrays as their bytes (exact)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: fields(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)):
        return [fields(value) for value in msg]
    if hasattr(msg, "tobytes"):
        return msg.tobytes()
    return msg


@pytest.mark.parametrize("n", [1, 2, 7])
def test_serialised_state_and_law_state_hold_what_the_message_objects_hold(n):
    messages = ControllerStateMessages([f"joint{i}" for i in range(n)], "rbfntsmstw")
    rng = np.random.default_rng(n)

    def vector():
        return rng.normal(size=n)

    for k in range(30):
        output = CoreOutput(1_797_851_346_790_063_161 + k * 1_000_003, vector(),
                            Reference(vector(), vector(), vector()), vector(),
                            float(rng.random()),
                            LawRecord(vector(), vector(), vector(), rng.normal(size=(n, 2)),
                                      vector(), rng.random(n) > 0.5), vector(), vector())
        messages.fill(output)
        state, law_state = messages.state_cdr, messages.law_state_cdr
        messages.fill_messages()
        assert fields(deserialize_message(state, JointTrajectoryControllerState)) == \
            fields(messages.state), k
        assert fields(deserialize_message(law_state, LawState)) == fields(messages.law_state), k
        # byte for byte the message's exact CDR: no bytes past its end, zero padding
        assert state == exact_cdr(messages.state)
        assert law_state == exact_cdr(messages.law_state)
        assert messages.state.header.stamp.nanosec == output.stamp_ns % 1_000_000_000
        command = deserialize_message(messages.command_cdr(output.effort), Float64MultiArray)
        assert fields(command) == fields(Float64MultiArray(data=output.effort.tolist()))


def test_feedback_is_the_last_step_filled():
    messages = ControllerStateMessages(["a", "b"], "tdc")
    zeros = np.zeros(2)
    record = LawRecord(zeros, zeros, zeros, np.zeros((2, 2)), zeros, np.zeros(2, dtype=bool))
    for k in (1, 2):
        position = np.array([0.1, 0.2]) * k
        messages.fill(CoreOutput(k * 10_000_000, zeros, Reference(zeros, zeros, zeros),
                                 -position, 0.01, record, position, zeros))
    feedback = messages.fill_feedback()
    assert list(feedback.actual.positions) == [0.2, 0.4]
    assert feedback.header.stamp.nanosec == 20_000_000


def test_a_step_without_its_controller_state_fills_the_law_state_only():
    messages = ControllerStateMessages(["a", "b"], "tdc")
    zeros = np.zeros(2)
    record = LawRecord(zeros, zeros, zeros, np.zeros((2, 2)), zeros, np.zeros(2, dtype=bool))

    def output(k):
        return CoreOutput(k * 10_000_000, zeros + k, Reference(zeros, zeros, zeros), zeros,
                          0.01, record, zeros, zeros)

    messages.fill(output(1))
    state = messages.state_cdr
    messages.fill(output(2), state=False)
    assert messages.state_cdr == state
    law_state = deserialize_message(messages.law_state_cdr, LawState)
    assert law_state.header.stamp.nanosec == 20_000_000 and list(law_state.effort) == [2.0, 2.0]


def due_steps(rate, period, stamps):
    publish_rate = StatePublishRate(rate, period)
    return [k for k, stamp in enumerate(stamps) if publish_rate.due(stamp)]


def test_controller_state_is_published_at_the_rate_on_the_stamps():
    ms = 1_000_000
    exact = [k * ms for k in range(200)]
    assert due_steps(50.0, 0.001, exact) == list(range(0, 200, 20))  # JTC's default
    assert due_steps(0.0, 0.001, exact) == list(range(200))  # 0: every step
    assert due_steps(1000.0, 0.001, exact) == list(range(200))  # the state rate: every step
    assert due_steps(5000.0, 0.001, exact) == list(range(200))
    rng = np.random.default_rng(2)
    jittered = [k * ms + int(rng.integers(-300_000, 300_000)) for k in range(2000)]
    assert due_steps(1000.0, 0.001, jittered) == list(range(2000))
    published = due_steps(50.0, 0.001, jittered)
    assert len(published) == 100 and set(np.diff(published)) <= {19, 20, 21}
    # a driver restarted: its stamps start over, and the first one is published
    assert due_steps(50.0, 0.001, [5 * ms, 6 * ms, 1 * ms, 2 * ms]) == [0, 2]
