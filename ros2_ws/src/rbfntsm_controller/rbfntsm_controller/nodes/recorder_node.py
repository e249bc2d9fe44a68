"""recorder_node: record a run's topics into a rosbag2 bag (mcap or sqlite3), no rosbag2.

Parameters
    ``output`` (string, ""): bag directory to create; "" -> ``rbfntsm_YYYY_MM_DD-HH_MM_SS``
    in the working directory. An existing path is an error (never overwritten).
    ``storage`` (string, "mcap"): ``mcap`` or ``sqlite3``.
    ``topics`` (string[], :data:`~rbfntsm_controller.bags.recording.DEFAULT_TOPICS`):
    ``name`` or ``name:pkg/msg/Type``.
    ``custom_data_file`` (string, ""): a file (the controller's parameter YAML) stored
    whole in the bag's ``custom_data`` under ``controller_params``; its ``law`` under ``law``.
    ``custom_data`` (string[], []): extra ``key=value`` entries.
    The first message on ``/rbfntsm_controller/parameters`` (the controller's
    parameters in effect, overrides included) replaces ``controller_params`` and
    ``law``; the first on ``/plant_node/parameters`` is stored as ``plant_params``
    (:func:`~rbfntsm_controller.bags.recording.parameters_custom_data`), when those
    topics are recorded (they are by default).
    ``timestamp_source`` (string, "node"): ``node`` or ``system``, see below.
    ``compress`` (bool, false): zstd (mcap chunks / sqlite3 messages).
    ``flush_interval`` (double, 0.5 s): longest time a received message stays in
    memory before it is on disk (see Crashes below).
    ``thread_priority`` (integer, 40): ``SCHED_FIFO`` priority of the spinning (main)
    thread and Fast DDS's threads, below the control path's 50 (controller and plant),
    above ordinary processes; 0: ordinary scheduling. Without permission: a warning,
    ordinary scheduling (:mod:`.realtime`).
    ``use_sim_time`` (bool, false): rclpy's own.

Subscriptions
    Topics with a known type (the standard ones, or ``name:type``) are subscribed at
    start-up; the others when a publisher appears (a 0.1 s steady-clock timer asks
    the graph). Each subscription is ``raw=True`` — CDR bytes go to the bag without
    deserialisation — keep-last 1000, volatile, and reliable unless a publisher is
    best effort (then best effort, as ``ros2 bag record`` adapts). The publishers'
    QoS is stored as the topic's ``offered_qos_profiles`` when known at subscription.
    Messages published before the recorder's subscription matched the publisher
    (DDS discovery, typically 10-100 ms over loopback) are not recorded.

Timestamps
    A message's bag timestamp is its receive time. ``timestamp_source: node`` (the
    default) reads the node's clock, i.e. sim time when ``use_sim_time`` is true —
    the same time base as the JointState stamps and the controller's ``stamp``
    field, as with ``ros2 bag record --use-sim-time``; messages received before the
    first ``/clock`` (sim time still 0) are dropped and counted. ``system`` stamps
    with wall time always (``/clock`` itself is recorded as a topic either way).

Shutdown
    SIGINT and SIGTERM only set a flag (:mod:`.runner`), so a signal can never land
    in the middle of a bag write; the spin loop sees it within a spin slice, records
    what the subscriptions still hold, closes the bag (index, ``metadata.yaml``), logs
    per-topic counts and exits 0 (1 if the bag cannot be created, written or closed).

Crashes (SIGKILL, an OOM kill, a power cut)
    Every ``flush_interval`` the bag's writer puts what it holds on disk (mcap: a
    complete chunk, fsync'd; sqlite3: a commit), on the next message or from a
    steady-clock timer when none comes (:mod:`rbfntsm_controller.bags.writer`). A
    crash loses at most that interval plus what the subscriptions had not delivered;
    the bag has no ``metadata.yaml`` (nor mcap footer), the report and replay tools
    read it anyway and ``rbfntsm-bag-reindex`` finishes it
    (:mod:`rbfntsm_controller.bags.recovery`).

Write errors (disk full, a file size limit, an I/O error)
    Logged as an error naming the bag and what it keeps; the recorder stops
    recording (its subscriptions go, so it holds no publisher back), tries to close
    the bag and exits 1. The other nodes do not depend on it: publishers are
    keep-last, so a recorder that is gone or stopped blocks nobody.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any, cast

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from .. import __version__
from ..bags import BagRecorder, qos_from_profile
from ..bags.recording import (
    PARAMETER_TOPIC_KEYS,
    RECORDER_SCHEMA,
    SUBSCRIPTION_DEPTH,
    RequestPolicies,
    TimestampSource,
    default_bag_name,
    format_counts,
    parameters_custom_data,
    parse_custom_entries,
    parse_topics,
    recording_custom_data,
    request_policies,
)
from ..errors import BagError
from ..names import RECORDER_NODE
from ..parameters import parse_parameters
from . import realtime
from .message_types import keep_last_qos, message_class
from .runner import run_node
from .schema_parameters import declared_values

DISCOVERY_PERIOD = 0.1
"""Graph query period for topics not yet subscribed, s (steady clock)."""
FLUSH_CHECK_PERIOD = 0.1
"""How often the bag is asked whether its flush_interval passed, s (steady clock)."""


def subscription_qos(policies: RequestPolicies) -> QoSProfile:
    """The QoS to subscribe with, from what the publishers offer."""
    return keep_last_qos(SUBSCRIPTION_DEPTH, reliable=policies.reliable,
                         transient_local=policies.transient_local)


class RecorderNode(Node):
    """Records ``topics`` into one bag; :meth:`close_bag` finalises it."""

    def __init__(self) -> None:
        super().__init__(RECORDER_NODE)
        settings = parse_parameters(RECORDER_SCHEMA, declared_values(self, RECORDER_SCHEMA),
                                    RECORDER_NODE)
        started = datetime.now(UTC)
        requests = parse_topics(settings["topics"])
        self._source = TimestampSource.parse(settings["timestamp_source"])
        storage = settings["storage"]
        custom = recording_custom_data(
            package_version=__version__, storage=storage, timestamp_source=self._source,
            use_sim_time=bool(self.get_parameter("use_sim_time").value), started=started,
            params_file=settings["custom_data_file"],
            extra=parse_custom_entries(settings["custom_data"]))
        output = settings["output"] or default_bag_name(started.astimezone())
        self._bag = BagRecorder(output, storage=storage, custom_data=custom,
                                compress=settings["compress"],
                                flush_interval=settings["flush_interval"])
        self.failed = False
        """Writing failed (disk full...): recording stopped, the node is to exit 1."""
        self._stamp: Callable[[], int] = (
            time.time_ns if self._source is TimestampSource.SYSTEM
            else lambda: self.get_clock().now().nanoseconds)
        self._dropped: dict[str, int] = {}
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._retired: list[Any] = []  # replaced subscriptions (re-subscribed best effort)
        self._reliable: dict[str, bool] = {}
        self._pending: dict[str, str | None] = {}   # not subscribed yet: wanted type or None
        self._unverified: set[str] = set()           # subscribed with an assumed type
        self._parameters_to_store = set(PARAMETER_TOPIC_KEYS)  # first message -> custom_data

        try:
            self._start(requests)
        except BaseException:
            self._bag.close()
            raise
        # it spins in this thread; the middleware's threads exist with the node
        realtime.run_first(settings["thread_priority"], logger=self.get_logger(),
                           what="main and middleware threads")

    def _start(self, requests: tuple) -> None:
        for request in requests:
            topic = self.resolve_topic_name(request.topic)
            if request.msgtype is None:
                self._pending[topic] = None
                continue
            try:
                self._subscribe(topic, request.msgtype, offers=[])
            except BagError as exc:
                self.get_logger().error(f"not recording {topic}: {exc}")
                continue
            self._unverified.add(topic)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(DISCOVERY_PERIOD, self._discover, clock=steady)
        # a quiet topic is written out too; the writer checks its interval on each message
        self._flusher = self.create_timer(FLUSH_CHECK_PERIOD, self._flush_if_due, clock=steady)
        self.get_logger().info(
            f"recording {len(requests)} topics to {self._bag.path} ({self._bag.storage.value}, "
            f"timestamps: {self._source.value}); waiting for types of "
            f"{sorted(self._pending) or 'none'}")

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.failed:
            return
        if topic in self._parameters_to_store:
            self._store_parameters(topic, data)
        stamp = self._stamp()
        if stamp <= 0:
            self._dropped[topic] = self._dropped.get(topic, 0) + 1
            return
        try:
            self._bag.write_raw(topic, stamp, data)
        except BagError as exc:
            self._stop_recording(exc)

    def _flush_if_due(self) -> None:
        if self.failed:
            return
        try:
            self._bag.flush_if_due()
        except BagError as exc:
            self._stop_recording(exc)

    def _stop_recording(self, exc: BagError) -> None:
        """A write failed (disk full...): say so, stop taking messages; the node exits 1."""
        self.failed = True
        kept = sum(self._bag.counts.values())
        self.get_logger().error(
            f"recording stopped: {exc}. The bag keeps what reached the disk before (up to "
            f"{kept} messages were written; at most the last flush_interval of them may "
            "be missing); the other nodes are not affected")
        # the subscriptions go with the node once spinning stops (``done``): destroyed
        # while the EventsExecutor spins, a pending QoS event would raise InvalidHandle
        self._pending.clear()
        self._unverified.clear()

    def _store_parameters(self, topic: str, data: bytes) -> None:
        """The first ``~/parameters`` message -> custom_data (even before sim time starts)."""
        self._parameters_to_store.discard(topic)
        try:
            text = deserialize_message(data, String).data
        except Exception as exc:  # a publisher of another type on the topic
            self.get_logger().error(f"{topic}: not a std_msgs/String parameter YAML: {exc}")
            return
        try:
            for key, value in parameters_custom_data(topic, text).items():
                self._bag.set_custom_data(key, value)
        except BagError as exc:
            self._stop_recording(exc)
            return
        self.get_logger().info(f"stored the parameters from {topic} in the bag's custom data")

    def _subscribe(self, topic: str, msgtype: str, offers: list, *,
                   policies: RequestPolicies | None = None) -> None:
        cls = message_class(msgtype)
        self._bag.add_topic(topic, msgtype, qos=offers)
        policies = policies or request_policies(offers)
        old = self._subscriptions_by_topic.pop(topic, None)
        if old is not None:
            # retired, not destroyed: destroyed while the EventsExecutor spins, its pending
            # incompatible-QoS event raised InvalidHandle and took the recorder down; its
            # messages are ignored from now on (:meth:`_on_message`), it goes with the node
            self._retired.append(old)
        subscription = self.create_subscription(
            cls, topic, lambda data: self._on_current(topic, subscription, data),
            subscription_qos(policies), raw=True)
        self._subscriptions_by_topic[topic] = subscription
        self._reliable[topic] = policies.reliable

    def _on_current(self, topic: str, subscription: Any, data: object) -> None:
        """A message from ``subscription``: recorded while it is the topic's current one."""
        if self._subscriptions_by_topic.get(topic) is subscription:
            self._on_message(topic, cast(bytes, data))  # raw=True: the CDR bytes

    def _discover(self) -> None:
        for topic in list(self._pending):
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            types = sorted({info.topic_type for info in infos})
            if len(types) > 1:
                self.get_logger().warning(f"{topic} is published as {types}; recording {types[0]}")
            offers = [qos_from_profile(info.qos_profile) for info in infos]
            del self._pending[topic]
            try:
                self._subscribe(topic, types[0], offers)
            except BagError as exc:
                self.get_logger().error(f"not recording {topic}: {exc}")
                continue
            self.get_logger().info(f"recording {topic} ({types[0]})")
        for topic in list(self._unverified):
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            self._unverified.discard(topic)
            recorded = self._bag.topics[topic]
            if any(info.topic_type != recorded for info in infos):
                self.get_logger().error(
                    f"{topic} is published as {sorted({i.topic_type for i in infos})}, "
                    f"recorded as {recorded}: those publishers will not match")
            policies = request_policies([qos_from_profile(info.qos_profile) for info in infos])
            if self._reliable[topic] and not policies.reliable:
                self.get_logger().warning(f"{topic} has a best-effort publisher; "
                                          "re-subscribing best effort")
                self._subscribe(topic, recorded, [], policies=policies)
        if not self._pending and not self._unverified:
            self.destroy_timer(self._discovery)

    def drain(self) -> int:
        """Record what the subscriptions hold but the executor has not delivered yet.

        Called after spinning stopped, so messages that had arrived (been acknowledged,
        for reliable publishers) when the signal came are in the bag too. At most
        ``SUBSCRIPTION_DEPTH`` per topic: a publisher still going cannot hold us here.
        """
        count = 0
        for topic, subscription in self._subscriptions_by_topic.items():
            for _ in range(SUBSCRIPTION_DEPTH):
                with subscription.handle:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                if taken is None:
                    break
                self._on_message(topic, taken[0])
                count += 1
        return count

    def finish(self) -> None:
        """Record what the subscriptions still hold, then close the bag (once spinning
        stopped); raises BagError if the bag cannot be closed.
        """
        if not self.failed:
            try:
                self.drain()
            except Exception as exc:  # the bag matters more than its last messages
                self.get_logger().error(f"could not take the last messages: {exc}")
        self.close_bag()

    def close_bag(self) -> None:
        """Finalise the bag and log what it holds (idempotent)."""
        if self._bag.closed:
            return
        summary = self._bag.close()
        self.get_logger().info(
            f"closed bag {summary.path}: {summary.message_count} messages\n"
            + format_counts(summary.counts, self._dropped))
        if self._pending:
            self.get_logger().warning(f"never saw a publisher of {sorted(self._pending)}")


def main(args: list[str] | None = None) -> int:
    """The ``recorder_node`` executable (exit status: see :func:`run_node`)."""
    return run_node(RecorderNode, name=RECORDER_NODE, cannot_start="cannot record", args=args,
                    done=lambda node: node.failed, before_shutdown=RecorderNode.finish,
                    exit_code=lambda node: 1 if node.failed else 0)


if __name__ == "__main__":
    raise SystemExit(main())
