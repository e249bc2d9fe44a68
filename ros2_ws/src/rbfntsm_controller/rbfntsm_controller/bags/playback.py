"""What ``bag_player`` publishes and when, kept free of rclpy.

:mod:`rbfntsm_controller.nodes.bag_player` is the rclpy side. Here: which of a bag's
topics are played and with which QoS, when playback may start, and when each message
is due (:class:`PlaybackPacer`, on an injected clock of integer ns).

QoS: the reliability and durability the topic's recording publishers offered (as
``ros2 bag play`` re-offers them), reliable and volatile when the bag stores none;
keep-last :data:`PLAYBACK_DEPTH`, or 1 for a transient-local (latched) topic so a
late subscriber gets its last message, as from the original publisher.

Timing: message i is due ``(t_i - t_start) / rate`` after playback starts, where
``t`` are bag timestamps (receive times) and ``t_start`` the first played one
(after ``start_offset``). In lockstep, nothing goes out after a message on the
lockstep topic until its answer came (or the answer timeout passed); an answer
that comes after the next message was due shifts the rest of the schedule by its
lateness, so the recorded gaps are kept and no message is sent early to make up.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence
from typing import NamedTuple

from rosbags.interfaces import QosDurability, QosReliability

from ..errors import BagError
from ..names import CLOCK_TOPIC, COMMAND_TOPIC
from ..parameters import ParameterSpec
from .reader import BagTopic, RawBagMessage

PLAYER_SCHEMA: tuple[ParameterSpec, ...] = (
    ParameterSpec("bag", "string", "", "bag directory (or .mcap/.db3 file) to play",
                  read_only=True),
    ParameterSpec("rate", "double", 1.0, "playback speed factor (2.0: twice as fast)", gt=0,
                  read_only=True),
    ParameterSpec("topics", "string_array", (), "topics to play (empty: all)", read_only=True),
    ParameterSpec("exclude_topics", "string_array", (), "topics not to play", read_only=True),
    ParameterSpec("clock", "bool", False,
                  "publish /clock from the bag timestamps (the recorded /clock is then not "
                  "played)", read_only=True),
    ParameterSpec("start_offset", "double", 0.0, "bag time skipped from the start", unit="s",
                  ge=0, read_only=True),
    ParameterSpec("wait_for_topics", "string_array", (),
                  "start once each of these topics has a subscriber", read_only=True),
    ParameterSpec("wait_timeout", "double", 30.0,
                  "how long to wait for wait_for_topics (0: forever)", unit="s", ge=0,
                  read_only=True),
    ParameterSpec("exit_when_done", "bool", True, "exit after the last message",
                  read_only=True),
    ParameterSpec("lockstep_topic", "string", "",
                  "after each message on this topic wait for one on answer_topic ('': no "
                  "waiting)", read_only=True),
    ParameterSpec("answer_topic", "string", COMMAND_TOPIC, "lockstep: the topic of the answers",
                  read_only=True),
    ParameterSpec("answer_timeout", "double", 1.0, "lockstep: longest wait for an answer",
                  unit="s", gt=0, read_only=True),
    ParameterSpec("lockstep_verdicts", "string_array", (),
                  "'topic=answer_topic' pairs: after each message on topic (a trajectory) wait "
                  "for one on answer_topic (its verdict) too", read_only=True),
)
"""The bag player node's parameters."""

PLAYBACK_DEPTH = 100
"""Keep-last depth of the player's volatile publishers."""


class PlaybackTopic(NamedTuple):
    """One topic to publish."""

    topic: str
    msgtype: str
    reliable: bool
    transient_local: bool
    depth: int


def playback_topics(connections: Sequence[BagTopic], include: Collection[str] = (),
                    exclude: Collection[str] = (), publish_clock: bool = False
                    ) -> tuple[PlaybackTopic, ...]:
    """The topics to play: ``include`` (all if empty) minus ``exclude``; the recorded
    ``/clock`` is left out when the player publishes its own from the bag time.

    Raises BagError for a name in ``include`` or ``exclude`` the bag does not have (a
    typo must not silently play nothing or everything).
    """
    names = {connection.topic for connection in connections}
    unknown = sorted((set(include) | set(exclude)) - names)
    if unknown:
        raise BagError(f"the bag has no topic(s) {unknown} (it has {sorted(names)})")
    chosen = []
    for connection in connections:
        if (include and connection.topic not in include) or connection.topic in exclude:
            continue
        if publish_clock and connection.topic == CLOCK_TOPIC:
            continue
        offers = connection.offered_qos
        reliable = all(q.reliability != QosReliability.BEST_EFFORT for q in offers)
        latched = bool(offers) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                       for q in offers)
        chosen.append(PlaybackTopic(connection.topic, connection.msgtype, reliable, latched,
                                    1 if latched else PLAYBACK_DEPTH))
    return tuple(chosen)


def due_ns(timestamp_ns: int, start_ns: int, rate: float) -> int:
    """When a message stamped ``timestamp_ns`` is due, ns after playback started."""
    if not rate > 0:
        raise BagError(f"rate must be > 0, got {rate}")
    return round((timestamp_ns - start_ns) / rate)


def ready_to_start(waiting: Collection[str], waited_ns: int, timeout_s: float) -> bool:
    """May playback start: none of ``wait_for_topics`` is ``waiting`` (without a
    subscriber) after ``waited_ns`` of waiting? Raises BagError once ``waited_ns``
    exceeds ``timeout_s`` (0: wait forever) with some still waiting.
    """
    if waiting and timeout_s > 0 and waited_ns > timeout_s * 1e9:
        raise BagError(f"no subscriber on {list(waiting)} within {timeout_s:g} s")
    return not waiting


class Due(NamedTuple):
    """The answer of :meth:`PlaybackPacer.due`."""

    messages: tuple[RawBagMessage, ...]
    """To publish now, in this order."""
    wait_ns: int | None
    """Ask again within this long, ns (sooner when an answer comes); None: nothing is
    left to play."""


class PlaybackPacer:
    """When each message of a playback goes out (see the module docstring).

    Args:
        messages: the messages to play, in bag order.
        rate: playback speed factor (2.0: twice as fast).
        lockstep_topic: after a message on this topic wait for :meth:`answered`
            ("": never wait).
        answer_timeout_ns: the longest wait for an answer, ns; a message left
            unanswered this long is counted in :attr:`unanswered`, and playback goes on.
        verdicts: more topics whose messages wait, each for a message on its own
            answer topic (``{trajectory topic: status topic}``).

    Times are integer ns on one monotonic clock; the first :meth:`due` call starts
    the playback.
    """

    def __init__(self, messages: Iterable[RawBagMessage], *, rate: float,
                 lockstep_topic: str = "", answer_timeout_ns: int = 1_000_000_000,
                 verdicts: Mapping[str, str] | None = None) -> None:
        if not rate > 0:
            raise BagError(f"rate must be > 0, got {rate}")
        self.rate = rate
        self.lockstep_topic = lockstep_topic
        # played topic -> the topic of its answer ("": the lockstep topic's, any answer)
        self._answers = {**(verdicts or {}), **({lockstep_topic: ""} if lockstep_topic else {})}
        self._awaited = ""
        self.answer_timeout_ns = answer_timeout_ns
        self._messages = iter(messages)
        self._next: RawBagMessage | None = next(self._messages, None)
        self._first_ns = self._next.timestamp_ns if self._next is not None else 0
        self.started_ns: int | None = None
        """When playback started (the first :meth:`due`), shifted by late answers."""
        self._awaiting_since: int | None = None  # when the unanswered message went out
        self.sent = 0
        """Messages handed out by :meth:`due`."""
        self.unanswered = 0
        """Messages on ``lockstep_topic`` that got no answer within ``answer_timeout_ns``."""

    @property
    def finished(self) -> bool:
        """Every message was handed out."""
        return self._next is None

    def due(self, now_ns: int) -> Due:
        """The messages due at ``now_ns``, and how long until more may be."""
        if self.started_ns is None:
            self.started_ns = now_ns
        out: list[RawBagMessage] = []
        while self._next is not None:
            if self._awaiting_since is not None:
                waited_ns = now_ns - self._awaiting_since
                if waited_ns < self.answer_timeout_ns:
                    return Due(tuple(out), self.answer_timeout_ns - waited_ns)
                self.unanswered += 1
                self.answered(now_ns, self._awaited)
            wait_ns = self._due_at(self._next) - now_ns
            if wait_ns > 0:
                return Due(tuple(out), wait_ns)
            message, self._next = self._next, next(self._messages, None)
            out.append(message)
            self.sent += 1
            if message.topic in self._answers and self._next is not None:
                self._awaiting_since = now_ns
                self._awaited = self._answers[message.topic]
                return Due(tuple(out), self.answer_timeout_ns)
        return Due(tuple(out), None)

    def answered(self, now_ns: int, topic: str = "") -> None:
        """An answer came at ``now_ns`` (on ``topic``; "": the lockstep topic's answer
        topic): go on; the schedule shifts by the time it was late (an answer while none
        is awaited, or not the one awaited, changes nothing).
        """
        if self._awaiting_since is None or topic != self._awaited:
            return
        if self._next is not None:
            assert self.started_ns is not None, "awaiting an answer: playback has started"
            self.started_ns += max(0, now_ns - self._due_at(self._next))
        self._awaiting_since = None

    def _due_at(self, message: RawBagMessage) -> int:
        assert self.started_ns is not None, "set by the first due()"
        return self.started_ns + due_ns(message.timestamp_ns, self._first_ns, self.rate)
