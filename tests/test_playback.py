"""bag_player's pacing (rbfntsm_controller.bags.playback), on an injected clock, no middleware.

The node (tests/test_bag_player.py) reads the steady clock, publishes what the pacer
hands out and passes the answers on; these tests pin when each message goes out:
the schedule at a rate, the start once subscribers listen, lockstep waiting for
answers, the timeout and the count of unanswered messages.
"""

from __future__ import annotations

import pytest

from rbfntsm_controller.bags import RawBagMessage
from rbfntsm_controller.bags.playback import Due, PlaybackPacer, ready_to_start
from rbfntsm_controller.errors import BagError

MS = 1_000_000
S = 1_000_000_000
STATES = "/joint_states"


def message(topic: str, timestamp_ns: int) -> RawBagMessage:
    return RawBagMessage(topic, "std_msgs/msg/String", timestamp_ns, b"")


def lockstep(messages: list[RawBagMessage], answer_timeout_ns: int = S) -> PlaybackPacer:
    return PlaybackPacer(messages, rate=1.0, lockstep_topic=STATES,
                         answer_timeout_ns=answer_timeout_ns)


def test_messages_go_out_at_their_bag_offsets_divided_by_the_rate():
    messages = [message("/a", 10 * S), message("/b", 10 * S + 200 * MS),
                message("/a", 10 * S + 600 * MS)]
    pacer = PlaybackPacer(messages, rate=2.0)
    assert pacer.due(5 * S) == Due((messages[0],), 100 * MS)  # the first call starts it
    assert pacer.due(5 * S + 99 * MS) == Due((), 1 * MS)
    assert pacer.due(5 * S + 100 * MS) == Due((messages[1],), 200 * MS)
    # called late: what is due goes out at once, the schedule stays where it was
    assert pacer.due(5 * S + 450 * MS) == Due((messages[2],), None)
    assert pacer.finished and pacer.sent == 3 and pacer.unanswered == 0


def test_nothing_to_play_is_finished_at_once():
    pacer = PlaybackPacer([], rate=1.0)
    assert pacer.finished and pacer.due(0) == Due((), None)


@pytest.mark.parametrize("rate", [0.0, -1.0])
def test_the_rate_must_be_positive(rate):
    with pytest.raises(BagError, match="rate must be > 0"):
        PlaybackPacer([], rate=rate)


def test_lockstep_waits_for_the_answer_and_shifts_the_schedule_by_its_lateness():
    first, other, second, third = (message(STATES, 0), message("/clock", 5 * MS),
                                   message(STATES, 10 * MS), message(STATES, 20 * MS))
    pacer = lockstep([first, other, second, third])
    assert pacer.due(0) == Due((first,), S)  # then wait, for the answer timeout at most
    assert pacer.due(50 * MS) == Due((), S - 50 * MS)  # /clock is due, but the answer is not in
    pacer.answered(60 * MS)  # 55 ms after /clock was due: the rest comes 55 ms later
    assert pacer.due(60 * MS) == Due((other,), 5 * MS)
    assert pacer.due(65 * MS) == Due((second,), S)
    pacer.answered(66 * MS)  # before the next one is due: no shift
    assert pacer.due(70 * MS) == Due((), 5 * MS)
    assert pacer.due(75 * MS) == Due((third,), None)  # the last answer is not waited for
    assert pacer.finished and pacer.unanswered == 0


def test_an_unanswered_message_is_counted_and_playback_goes_on_after_the_timeout():
    first, second = message(STATES, 0), message(STATES, 10 * MS)
    pacer = lockstep([first, second], answer_timeout_ns=100 * MS)
    pacer.due(0)
    assert pacer.due(99 * MS) == Due((), 1 * MS)
    assert pacer.due(100 * MS) == Due((second,), None)
    assert pacer.unanswered == 1


def test_an_answer_when_none_is_awaited_changes_nothing():
    messages = [message("/a", 0), message("/a", 10 * MS)]
    pacer = lockstep(messages)
    pacer.due(0)
    pacer.answered(500 * MS)
    assert pacer.due(5 * MS) == Due((), 5 * MS)


def test_without_a_lockstep_topic_nothing_waits_for_answers():
    messages = [message(STATES, 0), message(STATES, 0)]
    assert PlaybackPacer(messages, rate=1.0).due(0) == Due(tuple(messages), None)


@pytest.mark.parametrize("waiting, waited_ns, timeout_s, ready", [
    ([], 0, 30.0, True),
    ([], 60 * S, 30.0, True),
    (["/a"], 29 * S, 30.0, False),
    (["/a"], 3600 * S, 0.0, False),  # 0: wait forever
])
def test_playback_starts_once_no_waited_topic_lacks_a_subscriber(waiting, waited_ns, timeout_s,
                                                                 ready):
    assert ready_to_start(waiting, waited_ns, timeout_s) is ready


def test_waiting_longer_than_wait_timeout_is_an_error():
    with pytest.raises(BagError, match=r"no subscriber on \['/a', '/b'\] within 30 s"):
        ready_to_start(["/a", "/b"], 30 * S + 1, 30.0)


def test_a_trajectory_waits_for_its_verdict_not_for_a_command():
    trajectory_topic, status_topic = "/c/joint_trajectory", "/c/trajectory_status"
    trajectory, state = message(trajectory_topic, 0), message(STATES, 1 * MS)
    last = message(STATES, 2 * MS)
    pacer = PlaybackPacer([trajectory, state, last], rate=1.0, lockstep_topic=STATES,
                          verdicts={trajectory_topic: status_topic})
    assert pacer.due(0) == Due((trajectory,), S)
    pacer.answered(3 * MS)  # a command: not the verdict awaited
    assert pacer.due(3 * MS) == Due((), S - 3 * MS)
    pacer.answered(4 * MS, status_topic)
    assert pacer.due(4 * MS) == Due((state,), S)
    pacer.answered(5 * MS, status_topic)  # a verdict while a command is awaited
    assert pacer.due(5 * MS) == Due((), S - 1 * MS)
    pacer.answered(6 * MS)
    assert pacer.due(6 * MS) == Due((last,), None)
    assert pacer.unanswered == 0


@pytest.mark.parametrize("entry", ["/a", "/a=", "=/b", " = "])
def test_a_malformed_verdict_pair_is_refused(entry):
    from rbfntsm_controller.nodes.bag_player import verdict_pair
    with pytest.raises(BagError, match="expected 'topic=answer_topic'"):
        verdict_pair(entry)
