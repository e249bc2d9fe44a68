"""What ``bag_player`` publishes and when, kept free of rclpy.

:mod:`rbfntsm_controller.nodes.bag_player` is the rclpy side. Here: which of a bag's
topics are played and with which QoS, and when each message is due.

QoS: the reliability and durability the topic's recording publishers offered (as
``ros2 bag play`` re-offers them), reliable and volatile when the bag stores none;
keep-last :data:`PLAYBACK_DEPTH`, or 1 for a transient-local (latched) topic so a
late subscriber gets its last message, as from the original publisher.

Timing: message i is due ``(t_i - t_start) / rate`` after playback starts, where
``t`` are bag timestamps (receive times) and ``t_start`` the first played one
(after ``start_offset``).
"""

from __future__ import annotations

from typing import Collection, NamedTuple, Sequence

from rosbags.interfaces import QosDurability, QosReliability

from ..errors import BagError
from .reader import BagTopic

CLOCK_TOPIC = "/clock"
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
        if include and connection.topic not in include or connection.topic in exclude:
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
