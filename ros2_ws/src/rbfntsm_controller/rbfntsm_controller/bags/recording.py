"""The recorder's decisions, kept free of rclpy: topics, QoS, names and custom_data.

:mod:`rbfntsm_controller.nodes.recorder_node` is the rclpy side; everything here is
plain data in, plain data out, so it is tested without middleware.
"""

from __future__ import annotations

import enum
from datetime import datetime
from pathlib import Path
from typing import Any, Final, Mapping, NamedTuple, Sequence

import yaml
from rosbags.interfaces import Qos, QosDurability, QosReliability

from ..errors import BagError

CONTROLLER_PARAMETERS_TOPIC: Final = "/rbfntsm_controller/parameters"
PLANT_PARAMETERS_TOPIC: Final = "/plant_node/parameters"

DEFAULT_TOPICS: Final = (
    "/joint_states",
    "/effort_controller/commands",
    "/rbfntsm_controller/joint_trajectory",
    "/rbfntsm_controller/controller_state",
    "/clock",
    "/rbfntsm_controller/trajectory_status",
    CONTROLLER_PARAMETERS_TOPIC,
    PLANT_PARAMETERS_TOPIC,
)
"""What a run of the rbfntsm stack publishes: what ``rbfntsm-replay`` needs (joint
states, commands, trajectories and the controller's verdicts on them, the
parameters in effect) and what ``rbfntsm-report`` evaluates (controller state)."""

STANDARD_TYPES: Final[Mapping[str, str]] = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/rbfntsm_controller/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/clock": "rosgraph_msgs/msg/Clock",
}
"""Topics whose type is fixed by convention: subscribed at start-up, before any
publisher is discovered, so a one-shot message (a trajectory sent once) is not
missed. Every other topic (``controller_state`` included) is subscribed once a
publisher shows its type, with the durability it offers: the latched (transient
local) ``~/parameters`` and ``~/trajectory_status`` arrive however late that is."""

SUBSCRIPTION_DEPTH: Final = 1000
"""Keep-last depth of the recorder's subscriptions: 1 s of 1 kHz messages."""

# custom_data keys the recorder writes
KEY_CONTROLLER_PARAMS: Final = "controller_params"
KEY_CONTROLLER_PARAMS_FILE: Final = "controller_params_file"
KEY_CONTROLLER_PARAMS_SOURCE: Final = "controller_params_source"
KEY_PLANT_PARAMS: Final = "plant_params"
KEY_LAW: Final = "law"
KEY_PACKAGE_VERSION: Final = "package_version"
KEY_RECORDER: Final = "recorder"
KEY_RECORDING_STARTED: Final = "recording_started"
KEY_STORAGE: Final = "storage"
KEY_TIMESTAMP_SOURCE: Final = "timestamp_source"
KEY_USE_SIM_TIME: Final = "use_sim_time"


class TimestampSource(str, enum.Enum):
    """Which clock stamps a message when the recorder receives it."""

    NODE = "node"
    """The node's clock: sim time (``/clock``) when ``use_sim_time``, else system time."""
    SYSTEM = "system"
    """System (wall) time, always."""

    @classmethod
    def parse(cls, value: str) -> "TimestampSource":
        try:
            return cls(value.strip().lower())
        except ValueError:
            raise BagError(f"timestamp_source must be 'node' or 'system', got {value!r}") from None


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
