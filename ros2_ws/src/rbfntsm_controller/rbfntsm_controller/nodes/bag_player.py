r"""bag_player: publish a bag's messages on their topics with their recorded timing.

    ros2 run rbfntsm_controller bag_player --ros-args -p bag:=tests/data/golden/paper_2dof_ntsmc \
        -p "topics:=[/clock, /joint_states, /rbfntsm_controller/joint_trajectory]"

Parameters
    ``bag`` (string, required): the bag directory (or .mcap/.db3 file).
    ``rate`` (double, 1.0): playback speed; 2.0 plays twice as fast.
    ``topics`` (string[], all): the topics to play.
    ``exclude_topics`` (string[], none): topics not to play, e.g. the recorded
    ``/effort_controller/commands`` when a live plant listens.
    ``clock`` (bool, false): publish ``/clock`` with each message's bag timestamp just
    before it (``ros2 bag play --clock``); the recorded ``/clock`` is then not played.
    Only meaningful when the bag timestamps are the time the subscribers should run
    on: a bag recorded with ``timestamp_source: node`` under sim time. ``rbfntsm-run``
    records wall-clock timestamps; play its recorded ``/clock`` instead.
    ``start_offset`` (double, 0.0): skip this much bag time from the start, s.
    ``wait_for_topics`` (string[], none): start only once each of these (played)
    topics has a subscriber, so the first messages are not lost to discovery.
    ``wait_timeout`` (double, 30.0): give up waiting after this long, s (0: never).
    ``exit_when_done`` (bool, true): exit after the last message (once reliable
    subscribers acknowledged it); false: stay, so latched topics keep serving.
    ``lockstep_topic`` (string, ""): after each message on this topic (``/joint_states``)
    wait for a message on ``answer_topic`` (``/effort_controller/commands``) before
    going on, for at most ``answer_timeout`` (1.0 s): the lockstep plant's pacing. The
    recorded timing is kept, but a message is never sent before the last answer came,
    so a controller with a depth-1 queue never has a state replaced unread. (The
    recorded timing is the recorder's receive times, whose jitter can put two states
    0.1 ms apart.) The answer subscription is remapped like any topic.
    ``lockstep_verdicts`` (string[], none): ``topic=answer_topic`` pairs; after each
    message on topic wait for one on answer_topic as well, e.g.
    ``/rbfntsm_controller/joint_trajectory=/rbfntsm_controller/trajectory_status``: the
    next state goes out once the controller has taken the trajectory (its intake is a
    process of its own, so a trajectory may otherwise reach the control loop a state
    later than when it was recorded).

Topics are remapped the ROS way: ``--ros-args -r /effort_controller/commands:=/recorded/commands``.

Messages are published as the CDR bytes the bag holds (``Publisher.publish(bytes)``,
rclpy's raw publish): nothing is deserialised or converted. QoS and timing:
:mod:`rbfntsm_controller.bags.playback`. Timing is on the steady clock: message i
goes out ``(t_i - t_0) / rate`` after the start, each at most a millisecond or so
late (the spin slice); a late message never makes the next one early. Exit code: 0, 2 for
bad parameters or a bag it cannot play, 1 for an error while playing.
"""

from __future__ import annotations

import functools
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bags import RawBagMessage, bag_connections, bag_info, read_bag_raw
from ..bags.playback import (
    PLAYBACK_DEPTH,
    PLAYER_SCHEMA,
    PlaybackPacer,
    playback_topics,
    ready_to_start,
)
from ..conversions import ns_to_stamp_fields
from ..errors import BagError
from ..names import BAG_PLAYER_NODE, CLOCK_TOPIC
from ..parameters import parse_parameters
from .message_types import keep_last_qos, message_class
from .runner import run_node
from .schema_parameters import declared_values

WAIT_POLL_S = 0.01
"""How often the subscribers of ``wait_for_topics`` are counted before the start, s."""
ACK_TIMEOUT_S = 2.0
CANNOT_START_EXIT_CODE = 2
"""Exit code for bad parameters or a bag that cannot be played (1: an error while playing)."""


def verdict_pair(entry: str) -> tuple[str, str]:
    """``"topic=answer_topic"`` -> (topic, answer_topic); BagError if malformed."""
    topic, sep, answer = entry.partition("=")
    if not sep or not topic.strip() or not answer.strip():
        raise BagError(f"lockstep_verdicts entry {entry!r}: expected 'topic=answer_topic'")
    return topic.strip(), answer.strip()


class BagPlayer(Node):
    """Raises BagError (or rclpy's ParameterException) for bad parameters or a bad bag."""

    def __init__(self) -> None:
        super().__init__(BAG_PLAYER_NODE)
        settings = parse_parameters(PLAYER_SCHEMA, declared_values(self, PLAYER_SCHEMA),
                                    BAG_PLAYER_NODE)
        path, offset = settings["bag"], settings["start_offset"]
        include, exclude = settings["topics"], settings["exclude_topics"]
        publish_clock = settings["clock"]
        self.wait_for: tuple[str, ...] = settings["wait_for_topics"]
        self.wait_timeout = settings["wait_timeout"]
        self.exit_when_done = settings["exit_when_done"]
        self.lockstep_topic = settings["lockstep_topic"]
        answer_topic = settings["answer_topic"]
        if not path:
            raise BagError("parameter 'bag' is required")
        connections = bag_connections(path)
        plan = playback_topics(connections, include, exclude, publish_clock)
        verdicts = dict(verdict_pair(entry) for entry in settings["lockstep_verdicts"])
        missing = sorted((set(self.wait_for) | ({self.lockstep_topic} - {""}) | set(verdicts))
                         - {topic.topic for topic in plan})
        if missing:
            raise BagError(f"wait_for_topics / lockstep_topic {missing} are not played")
        if self.lockstep_topic:
            answer_type = next((c.msgtype for c in connections if c.topic == answer_topic),
                               "std_msgs/msg/Float64MultiArray")
            self.create_subscription(message_class(answer_type), answer_topic, self._on_answer,
                                     QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
                                     raw=True)
        types = {c.topic: c.msgtype for c in connections}
        self._verdict_subs = {answered_topic: self.create_subscription(
                message_class(types.get(answered_topic, "rbfntsm_msgs/msg/TrajectoryStatus")),
                answered_topic, functools.partial(self._on_verdict, answered_topic),
                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), raw=True)
            for answered_topic in set(verdicts.values())}
        self._by_topic = {topic.topic: self.create_publisher(
            message_class(topic.msgtype), topic.topic,
            keep_last_qos(topic.depth, reliable=topic.reliable,
                          transient_local=topic.transient_local)) for topic in plan}
        self._clock_pub = (self.create_publisher(Clock, CLOCK_TOPIC,
                                                 QoSProfile(depth=PLAYBACK_DEPTH))
                           if publish_clock else None)
        first_ns = bag_info(path).start_ns + round(offset * 1e9)
        self._pacer = PlaybackPacer(
            (m for m in read_bag_raw(path, list(self._by_topic)) if m.timestamp_ns >= first_ns),
            rate=settings["rate"], lockstep_topic=self.lockstep_topic, verdicts=verdicts,
            answer_timeout_ns=round(settings["answer_timeout"] * 1e9))
        self._created_ns = time.monotonic_ns()
        self._playing_since = 0.0  # time.monotonic() once the subscribers came
        self.finished = False
        """Every message was published (and the reliable ones acknowledged, or not in time)."""
        self.get_logger().info(
            f"{path}: playing {', '.join(p.topic_name for p in self._by_topic.values())}"
            f" at rate {self._pacer.rate:g}"
            + (", /clock from the bag time" if publish_clock else "")
            + (f"; waiting for subscribers on {self.wait_for}" if self.wait_for else ""))

    def _on_answer(self, _data: bytes) -> None:
        self._pacer.answered(time.monotonic_ns())

    def _on_verdict(self, topic: str, _data: bytes) -> None:
        self._pacer.answered(time.monotonic_ns(), topic)

    def play(self) -> float | None:
        """Publish what is due (once every ``wait_for_topics`` topic has a subscriber);
        the longest wait until more may be, s (None: done). Raises BagError when the
        subscribers did not come within ``wait_timeout``.
        """
        if self.finished:
            return None
        if self._pacer.started_ns is None:
            waiting = [topic for topic in self.wait_for
                       if self._by_topic[topic].get_subscription_count() == 0]
            # a verdict published before its publisher matched ours would never come
            waiting += [f"{topic} (its publisher)" for topic, sub in self._verdict_subs.items()
                        if sub.get_publisher_count() == 0]
            if not ready_to_start(waiting, time.monotonic_ns() - self._created_ns,
                                  self.wait_timeout):
                return WAIT_POLL_S
            self._playing_since = time.monotonic()
        due = self._pacer.due(time.monotonic_ns())
        for message in due.messages:
            self._publish(message)
        if due.wait_ns is not None:
            return due.wait_ns * 1e-9
        self._finish()
        return None

    def _publish(self, message: RawBagMessage) -> None:
        if self._clock_pub is not None:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = ns_to_stamp_fields(message.timestamp_ns)
            self._clock_pub.publish(clock)
        self._by_topic[message.topic].publish(message.data)

    def _finish(self) -> None:
        unacked = [publisher.topic_name for publisher in self._by_topic.values()
                   if not publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))]
        self.get_logger().info(
            f"played {self._pacer.sent} messages in {time.monotonic() - self._playing_since:.3f} s"
            + (f", {self._pacer.unanswered} unanswered on {self.lockstep_topic}"
               if self.lockstep_topic else "")
            + (f" (not acknowledged by every subscriber of {unacked})" if unacked else ""))
        self.finished = True

    def report_stop(self) -> None:
        """After a signal while playing: how far it got."""
        if not self.finished:
            self.get_logger().info(f"stopped after {self._pacer.sent} messages")


def main(args: list[str] | None = None) -> int:
    """The ``bag_player`` executable; exit status :func:`run_node`'s (CANNOT_START_EXIT_CODE)."""
    return run_node(BagPlayer, name=BAG_PLAYER_NODE, cannot_start="cannot play", args=args,
                    start_error_code=CANNOT_START_EXIT_CODE, step=BagPlayer.play,
                    done=lambda player: player.finished and player.exit_when_done,
                    before_shutdown=BagPlayer.report_stop)


if __name__ == "__main__":
    raise SystemExit(main())
