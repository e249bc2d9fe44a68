"""The recorder's decisions, kept free of rclpy: topics, QoS, names and custom_data.

:mod:`rbfntsm_controller.nodes.recorder_node` is the rclpy side; everything here is
plain data in, plain data out, so it is tested without middleware.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, Final, NamedTuple

import yaml
from rosbags.interfaces import Qos, QosDurability, QosReliability

from ..errors import BagError
from ..names import (
    CLOCK_TOPIC,
    COMMAND_TOPIC,
    CONTROLLER_LAW_STATE_TOPIC,
    CONTROLLER_PARAMETERS_TOPIC,
    CONTROLLER_STATE_TOPIC,
    CONTROLLER_STATUS_TOPIC,
    CONTROLLER_TRAJECTORY_TOPIC,
    JOINT_STATES_TOPIC,
    KEY_CONTROLLER_PARAMS,
    KEY_CONTROLLER_PARAMS_FILE,
    KEY_CONTROLLER_PARAMS_SOURCE,
    KEY_LAW,
    KEY_PACKAGE_VERSION,
    KEY_PLANT_PARAMS,
    KEY_RECORDER,
    KEY_RECORDING_STARTED,
    KEY_STORAGE,
    KEY_TIMESTAMP_SOURCE,
    KEY_USE_SIM_TIME,
    PLANT_PARAMETERS_TOPIC,
)
from ..parameters import ParameterSpec

DEFAULT_TOPICS: Final = (
    JOINT_STATES_TOPIC,
    COMMAND_TOPIC,
    CONTROLLER_TRAJECTORY_TOPIC,
    CONTROLLER_STATE_TOPIC,
    CONTROLLER_LAW_STATE_TOPIC,
    CLOCK_TOPIC,
    CONTROLLER_STATUS_TOPIC,
    CONTROLLER_PARAMETERS_TOPIC,
    PLANT_PARAMETERS_TOPIC,
)
"""What a run of the rbfntsm stack publishes: what ``rbfntsm-replay`` needs (joint
states, commands, trajectories and the controller's verdicts on them, the
parameters in effect) and what ``rbfntsm-report`` evaluates (controller state)."""

STANDARD_TYPES: Final[Mapping[str, str]] = {
    JOINT_STATES_TOPIC: "sensor_msgs/msg/JointState",
    COMMAND_TOPIC: "std_msgs/msg/Float64MultiArray",
    CONTROLLER_TRAJECTORY_TOPIC: "trajectory_msgs/msg/JointTrajectory",
    CONTROLLER_STATE_TOPIC: "control_msgs/msg/JointTrajectoryControllerState",
    CONTROLLER_LAW_STATE_TOPIC: "rbfntsm_msgs/msg/LawState",
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
}
"""Topics whose type is fixed by convention: subscribed at start-up, before any
publisher is discovered, so a one-shot message (a trajectory sent once) is not
missed. Every other topic is subscribed once a publisher shows its type, with the
durability it offers: the latched (transient local) ``~/parameters`` and
``~/trajectory_status`` arrive however late that is."""

SUBSCRIPTION_DEPTH: Final = 1000
"""Keep-last depth of the recorder's subscriptions: 1 s of 1 kHz messages."""



class TimestampSource(enum.StrEnum):
    """Which clock stamps a message when the recorder receives it."""

    NODE = "node"
    """The node's clock: sim time (``/clock``) when ``use_sim_time``, else system time."""
    SYSTEM = "system"
    """System (wall) time, always."""

    @classmethod
    def parse(cls, value: str) -> TimestampSource:
        """The source named by ``value`` (case and spaces ignored); raises BagError."""
        try:
            return cls(value.strip().lower())
        except ValueError:
            raise BagError(f"timestamp_source must be 'node' or 'system', got {value!r}") from None


RECORDER_THREAD_PRIORITY: Final = 40
"""The recorder's default ``thread_priority``: under the control path's 50. At ordinary
scheduling, beneath a control loop and a plant running ``SCHED_FIFO`` on 2 cores, it
fell behind and a 10-minute soak's bag lost 29 383 messages (docs/real-robot.md)."""

RECORDER_SCHEMA: Final[tuple[ParameterSpec, ...]] = (
    ParameterSpec("output", "string", "",
                  "bag directory to create (must not exist); '' -> rbfntsm_YYYY_MM_DD-HH_MM_SS "
                  "in the working directory", read_only=True),
    ParameterSpec("storage", "string", "mcap", "rosbag2 storage", one_of=("mcap", "sqlite3"),
                  read_only=True),
    ParameterSpec("topics", "string_array", DEFAULT_TOPICS,
                  "topics to record: 'name' or 'name:pkg/msg/Type'", read_only=True),
    ParameterSpec("custom_data_file", "string", "",
                  "file stored whole in metadata custom_data 'controller_params' (the "
                  "controller's parameter YAML); '' -> none", read_only=True),
    ParameterSpec("custom_data", "string_array", (), "extra custom_data entries, key=value",
                  read_only=True),
    ParameterSpec("timestamp_source", "string", "node",
                  "bag timestamps: 'node' (node clock; sim time with use_sim_time) or "
                  "'system' (wall time)", one_of=("node", "system"), read_only=True),
    ParameterSpec("compress", "bool", False, "zstd compression (mcap chunks, sqlite3 messages)",
                  read_only=True),
    ParameterSpec("flush_interval", "double", 0.5,
                  "longest time a received message stays in memory before it is written to "
                  "disk (mcap chunk closed, sqlite3 commit): what a crash can lose", unit="s",
                  gt=0, read_only=True),
    ParameterSpec("thread_priority", "integer", RECORDER_THREAD_PRIORITY,
                  "SCHED_FIFO priority of the recorder's main (spinning) and Fast DDS threads: "
                  "below the control loop's and the driver's 50, above ordinary processes, "
                  "so a busy machine delays the recording, not the control, and loses "
                  "nothing of it; 0: ordinary scheduling. Needs an rtprio limit or root, "
                  "else a warning", ge=0, le=99, read_only=True),
)
"""The recorder node's parameters."""


class TopicRequest(NamedTuple):
    """A topic to record; ``msgtype`` None until a publisher shows it."""

    topic: str
    msgtype: str | None


def parse_topics(entries: Sequence[str]) -> tuple[TopicRequest, ...]:
    """``"name"`` or ``"name:pkg/msg/Type"`` entries -> requests (standard types filled in).

    A ``:`` cannot occur in a ROS topic name, so it separates an explicit type.
    """
    requests: dict[str, TopicRequest] = {}
    for entry in entries:
        name, _, msgtype = entry.strip().partition(":")
        name, msgtype = name.strip(), msgtype.strip()
        if not name:
            raise BagError(f"empty topic name in topics entry {entry!r}")
        if msgtype and msgtype.count("/") != 2:
            raise BagError(f"topic type must look like pkg/msg/Name, got {msgtype!r} in {entry!r}")
        requests[name] = TopicRequest(name, msgtype or STANDARD_TYPES.get(name))
    if not requests:
        raise BagError("no topics to record")
    return tuple(requests.values())


def default_bag_name(now: datetime) -> str:
    """``rbfntsm_YYYY_MM_DD-HH_MM_SS`` (as ``ros2 bag record``'s ``rosbag2_...``)."""
    return now.strftime("rbfntsm_%Y_%m_%d-%H_%M_%S")


class RequestPolicies(NamedTuple):
    """Reliability/durability for a subscription that every offer is compatible with."""

    reliable: bool
    transient_local: bool


def request_policies(offers: Sequence[Qos]) -> RequestPolicies:
    """Adapt the request to what publishers offer, as ``ros2 bag record`` does.

    Reliable unless some publisher is best effort (a reliable request would not match
    it); transient-local only when every publisher is (to get latched messages).
    No offers: reliable, volatile.
    """
    if not offers:
        return RequestPolicies(True, False)
    reliable = all(q.reliability != QosReliability.BEST_EFFORT for q in offers)
    transient = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)
    return RequestPolicies(reliable, transient)


def law_from_params_yaml(text: str) -> str | None:
    """The ``law`` of the first ``<node>: ros__parameters:`` section of a YAML, if any."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if not isinstance(document, dict):
        return None
    for section in document.values():
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            law = section["ros__parameters"].get("law")
            if isinstance(law, str):
                return law
    return None


def parse_custom_entries(entries: Sequence[str]) -> dict[str, str]:
    """``"key=value"`` entries -> {key: value} (value may contain ``=``)."""
    result: dict[str, str] = {}
    for entry in entries:
        key, sep, value = entry.partition("=")
        if not sep or not key.strip():
            raise BagError(f"custom_data entries are key=value, got {entry!r}")
        result[key.strip()] = value
    return result


def recording_custom_data(*, package_version: str, storage: str,
                          timestamp_source: TimestampSource, use_sim_time: bool,
                          started: datetime, params_file: str = "",
                          extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The ``custom_data`` of a recording.

    ``params_file`` (the controller's parameter YAML, or any text) is stored whole
    under :data:`KEY_CONTROLLER_PARAMS`, its path under
    :data:`KEY_CONTROLLER_PARAMS_FILE` and, when it is a parameter YAML with a
    ``law``, that law under :data:`KEY_LAW`. ``extra`` entries win over these.
    The controller's own ``~/parameters`` replace them once they arrive
    (:func:`parameters_custom_data`).
    """
    data = {
        KEY_RECORDER: "rbfntsm_controller/recorder_node",
        KEY_PACKAGE_VERSION: package_version,
        KEY_STORAGE: storage,
        KEY_TIMESTAMP_SOURCE: timestamp_source.value,
        KEY_USE_SIM_TIME: "true" if use_sim_time else "false",
        KEY_RECORDING_STARTED: started.isoformat(),
    }
    if params_file:
        path = Path(params_file)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise BagError(f"cannot read custom_data_file {path}: {exc}") from exc
        data[KEY_CONTROLLER_PARAMS] = text
        data[KEY_CONTROLLER_PARAMS_FILE] = str(path.resolve())
        data[KEY_CONTROLLER_PARAMS_SOURCE] = f"file {path.resolve()}"
        law = law_from_params_yaml(text)
        if law is not None:
            data[KEY_LAW] = law
    data.update(extra or {})
    return data


PARAMETER_TOPIC_KEYS: Final[Mapping[str, str]] = {
    CONTROLLER_PARAMETERS_TOPIC: KEY_CONTROLLER_PARAMS,
    PLANT_PARAMETERS_TOPIC: KEY_PLANT_PARAMS,
}
"""Latched parameter topics whose first message the recorder stores in custom_data."""


def parameters_custom_data(topic: str, text: str) -> dict[str, str]:
    """The custom_data entries one ``~/parameters`` message (a parameter YAML) sets.

    The controller's parameters as it uses them (command-line overrides such as
    ``-p law:=ntsmc`` included) replace the ``custom_data_file`` text under
    :data:`KEY_CONTROLLER_PARAMS`, with their ``law``; :data:`KEY_CONTROLLER_PARAMS_SOURCE`
    says where they came from. The plant's go under :data:`KEY_PLANT_PARAMS`. Other
    topics set nothing.
    """
    key = PARAMETER_TOPIC_KEYS.get(topic)
    if key is None:
        return {}
    data = {key: text}
    if key == KEY_CONTROLLER_PARAMS:
        data[KEY_CONTROLLER_PARAMS_SOURCE] = f"topic {topic}"
        law = law_from_params_yaml(text)
        if law is not None:
            data[KEY_LAW] = law
    return data


def format_counts(counts: Mapping[str, int], dropped: Mapping[str, Any] | None = None) -> str:
    """One line per topic: ``/topic: N messages`` (+ dropped before the clock started)."""
    lines = []
    for topic, count in counts.items():
        line = f"  {topic}: {count} messages"
        if dropped and dropped.get(topic):
            line += f" ({dropped[topic]} dropped: received before sim time started)"
        lines.append(line)
    return "\n".join(lines)
