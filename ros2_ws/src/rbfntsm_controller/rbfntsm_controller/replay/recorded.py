"""A recorded run as the controller saw it: its inputs in order, its commands, its parameters.

:func:`load_recorded_run` reads a bag (ours or any rosbag2 bag with the same topics)
into what replay needs, every message deserialised by rosbags:

inputs, in recorded (bag) order
    - each joint state on the controller's ``joint_states_topic``;
    - each ``~/trajectory_status`` (rbfntsm_msgs/TrajectoryStatus), where it was
      recorded: the trajectory as received (``trajectory``) at ``now_ns``, the
      controller's clock when it decided (``stamp``); for a FollowJointTrajectory
      goal (``source`` ACTION) with its goal id and tolerances; a cancel the
      controller obeyed (``source`` CANCEL) as a cancel of that goal id;
    - without any status recorded (a foreign bag), each trajectory on
      ``/<controller>/joint_trajectory`` at the bag timestamp (the recorder's receive
      time: the controller's clock only if the recorder ran on it, sim time with
      ``use_sim_time`` and ``timestamp_source: node``; otherwise the start of a
      zero-stamped trajectory shifts by the difference of the two clocks);
    - each ``~/parameters`` message after the first: a live retune.

the controller's parameters
    ``params`` given by the caller (``--config``), else the first message on
    ``/<controller>/parameters`` (what the controller used, overrides included),
    else the bag's custom data ``controller_params``.

the recorded commands
    every message on the controller's ``command_topic``, in bag order (one
    publisher, reliable: the order it published them).

the states the live controller answered
    the ``header.stamp`` of each ``~/law_state`` (one per answered state), if recorded;
    else of each ``~/controller_state``, which controllers before ``state_publish_rate``
    published every step too (a bag of a controller that published it at a lower rate,
    without ``~/law_state``, cannot tell: a note says so, and every state is fed).
"""

from __future__ import annotations

import enum
import os
from collections.abc import Iterable
from pathlib import Path
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np

from ..bags import BagMessage, bag_info, read_bag, read_bag_raw
from ..conversions import stamp_to_ns
from ..errors import BagError, ParameterError
from ..names import (
    COMMAND_TOPIC,
    CONTROLLER_NODE,
    CONTROLLER_STATE,
    JOINT_STATES_TOPIC,
    KEY_CONTROLLER_PARAMS,
    KEY_TIMESTAMP_SOURCE,
    KEY_USE_SIM_TIME,
    LAW_STATE,
    PARAMETERS,
    TRAJECTORY,
    TRAJECTORY_STATUS,
    node_topic,
)
from ..params import ControllerParams, controller_params_from_yaml


class InputKind(enum.StrEnum):
    """What a recorded input of the controller is."""

    STATE = "joint state"
    TRAJECTORY = "trajectory"
    CANCEL = "cancel"
    RETUNE = "retune"


class RecordedInput(NamedTuple):
    """One input of the controller, as recorded."""

    kind: InputKind
    timestamp_ns: int
    """Bag (receive) time, ns."""
    message: Any
    """JointState or JointTrajectory (fields by name); ControllerParams for a retune."""
    now_ns: int | None = None
    """Trajectories and cancels: the controller's clock on receipt, ns."""
    goal_id: str | None = None
    """A FollowJointTrajectory goal's (and a cancel's) id; None for a topic trajectory."""
    goal: Any = None
    """A goal's tolerances as the controller took them (fields by name), or None."""
    raw: bytes | None = None
    """A joint state's CDR bytes as recorded: what the controller's raw subscription
    read (replay feeds these, through the same reader), or None."""


class RecordedCommand(NamedTuple):
    """One effort command of the controller, as recorded."""

    timestamp_ns: int
    effort: np.ndarray
    """N m, ``data`` of the Float64MultiArray (the controller's ``joints`` order)."""


class ControllerTopics(NamedTuple):
    """The topics of one controller (name ``controller``) and its parameters."""

    joint_states: str
    commands: str
    trajectory: str
    status: str
    controller_state: str
    parameters: str
    law_state: str

    @classmethod
    def of(cls, controller: str, params: ControllerParams | None = None) -> ControllerTopics:
        """The topics of node ``controller``, with the topic parameters in ``params``."""
        node = controller.strip("/")
        values = params.values if params is not None else {}
        return cls(values.get("joint_states_topic", JOINT_STATES_TOPIC),
                   values.get("command_topic", COMMAND_TOPIC),
                   *(node_topic(node, topic)
                     for topic in (TRAJECTORY, TRAJECTORY_STATUS, CONTROLLER_STATE, PARAMETERS,
                                   LAW_STATE)))


class RecordedRun(NamedTuple):
    """What a bag holds of one controller's run: parameters, inputs, commands."""

    path: Path
    params: ControllerParams
    params_source: str
    """Where ``params`` came from (for the report)."""
    topics: ControllerTopics
    inputs: tuple[RecordedInput, ...]
    commands: tuple[RecordedCommand, ...]
    answered_stamps: np.ndarray | None
    """Sorted stamps (ns) of the states the live controller answered; None if the bag
    cannot tell (no law state or controller state messages, or controller states at a
    lower rate than the steps). Within about 1 us of the stamp (:func:`answered_live`)."""
    wall_clock_timestamps: bool
    """Bag timestamps run at the rate of the controller's steady clock (system time),
    so a gap between two states is the gap the controller's state timeout saw."""
    notes: tuple[str, ...]
    cut_short: bool = False
    """The recording was not closed (its recorder killed): it ends wherever the last
    write to disk did, possibly between a state's command and its law state."""

    @property
    def state_count(self) -> int:
        """How many joint states the inputs hold."""
        return sum(1 for item in self.inputs if item.kind is InputKind.STATE)


def load_recorded_run(path: str | os.PathLike[str], *, params: ControllerParams | None = None,
                      params_source: str = "given", controller: str = CONTROLLER_NODE
                      ) -> RecordedRun:
    """Read the bag at ``path``; raises BagError (not a bag, no joint states, no
    commands, no parameters stored and none given) or ParameterError (stored
    parameters that do not parse).
    """
    path = Path(path)
    info = bag_info(path)
    available, custom = info.topics, info.custom_data
    # one pass over the bag: its data topics are the ones the stored parameters name
    guess = ControllerTopics.of(controller, params or _custom_params(custom))
    messages = _read(path, available, guess)
    given = params is not None
    if params is None:
        params, params_source = _stored_params(
            path, [m.message.data for m in messages if m.topic == guess.parameters], custom, guess)
    topics = ControllerTopics.of(controller, params)
    if topics != guess:
        messages = _read(path, available, topics)
    for needed, what in ((topics.joint_states, "joint states"),
                         (topics.commands, "recorded commands to compare with")):
        if needed not in available:
            raise BagError(f"bag {path} has no {needed} topic, so no {what} (topics: "
                           f"{', '.join(sorted(available)) or 'none'})")
    with_statuses = any(m.topic == topics.status for m in messages)
    inputs: list[RecordedInput] = []
    commands: list[RecordedCommand] = []
    # a recorder that was killed: read as far as it reached the disk (bags.recovery)
    notes: list[str] = [] if info.recovery is None else [info.recovery.describe()]
    decisions: list[tuple[int, RecordedInput]] = []
    parameter_count = 0
    raw_states = iter(_raw_states(path, messages, topics.joint_states))
    for topic, timestamp, msg in messages:
        if topic == topics.joint_states:
            inputs.append(RecordedInput(InputKind.STATE, timestamp, msg,
                                        raw=next(raw_states, None)))
        elif topic == topics.commands:
            commands.append(RecordedCommand(timestamp, np.asarray(msg.data, dtype=float)))
        elif topic == topics.status:
            decisions.append(status_input(timestamp, msg))
        elif topic == topics.trajectory and not with_statuses:
            inputs.append(RecordedInput(InputKind.TRAJECTORY, timestamp, msg, timestamp))
        elif topic == topics.parameters:
            # the first is the start-up set (already in params); each later one a retune;
            # given parameters are the user's: no retunes on top of them
            if not given and parameter_count > 0:
                retuned = controller_params_from_yaml(
                    msg.data, f"{path}: {topics.parameters} message {parameter_count}")
                inputs.append(RecordedInput(InputKind.RETUNE, timestamp, retuned))
            parameter_count += 1
    _place_decisions(inputs, decisions)
    if not with_statuses and topics.trajectory in available:
        notes.append(f"no {topics.status} recorded: trajectories replayed at the recorder's "
                     f"receive time on {topics.trajectory}")
    if not any(item.kind is InputKind.STATE for item in inputs):
        raise BagError(f"bag {path} has a {topics.joint_states} topic but no messages on it")
    stamps = _answered(messages, topics, len(commands), notes)
    # empty: not recorded (or none arrived), nothing to tell by
    answered = stamps if stamps.size else None
    return RecordedRun(path, params, params_source, topics, tuple(inputs), tuple(commands),
                       answered, _wall_clock(custom), tuple(notes),
                       cut_short=info.recovery is not None)


def _read(path: Path, available: dict[str, str], topics: ControllerTopics) -> list[BagMessage]:
    return list(read_bag(path, [topic for topic in topics if topic in available]))


def _raw_states(path: Path, messages: list[BagMessage], topic: str) -> list[bytes]:
    """The CDR bytes of the joint states among ``messages``, in their order; [] if the
    bag's raw order is not theirs (then the decoded messages are fed).
    """
    states = [m.timestamp_ns for m in messages if m.topic == topic]
    raw = list(read_bag_raw(path, [topic]))
    if [m.timestamp_ns for m in raw] != states:
        return []
    return [bytes(m.data) for m in raw]


def _custom_params(custom: dict[str, str]) -> ControllerParams | None:
    try:
        return controller_params_from_yaml(custom.get(KEY_CONTROLLER_PARAMS, ""), "custom data")
    except ParameterError:
        return None


def _stored_params(path: Path, messages: list[str], custom: dict[str, str],
                   topics: ControllerTopics) -> tuple[ControllerParams, str]:
    if messages:
        return (controller_params_from_yaml(messages[0], f"{path}: {topics.parameters}"),
                f"topic {topics.parameters}")
    text = custom.get(KEY_CONTROLLER_PARAMS)
    if text:
        try:
            source = f"custom data {KEY_CONTROLLER_PARAMS}"
            return controller_params_from_yaml(text, f"{path}: {source}"), source
        except ParameterError as exc:
            raise ParameterError(f"{exc}; give the controller's parameters with --config") from None
    raise BagError(f"bag {path} stores no controller parameters (no {topics.parameters} "
                   f"messages, no '{KEY_CONTROLLER_PARAMS}' custom data): give them with "
                   "--config FILE")


def _answered(messages: list[BagMessage], topics: ControllerTopics, commands: int,
              notes: list[str]) -> np.ndarray:
    """The stamps of the answered states (see the module docstring), sorted, ns."""
    law_states = [m for m in messages if m.topic == topics.law_state]
    if law_states:
        return _answered_stamps(law_states)
    stamps = _answered_stamps(m for m in messages if m.topic == topics.controller_state)
    # one controller state per answered state gives about one per command (a few
    # commands are zeros of faults and stops); state_publish_rate's 50 Hz of a 1 kHz run
    # gives a twentieth
    if stamps.size and 2 * stamps.size < commands:
        notes.append(f"no {topics.law_state} recorded, and {stamps.size} "
                     f"{topics.controller_state} for {commands} commands (published at "
                     "state_publish_rate): every state fed, as if the live controller saw each")
        return stamps[:0]
    return stamps


def _answered_stamps(messages: Iterable[BagMessage]) -> np.ndarray:
    return np.sort(np.asarray([stamp_to_ns(msg.header.stamp) for _, _, msg in messages],
                              dtype=np.int64))

def _wall_clock(custom: dict[str, str]) -> bool:
    """Our recorder says which clock stamped the bag; any other tool: system time,
    as ``ros2 bag record`` without ``--use-sim-time``.
    """
    source = custom.get(KEY_TIMESTAMP_SOURCE)
    if source == "system":
        return True
    if source == "node":
        return custom.get(KEY_USE_SIM_TIME) != "true"
    return True


def state_stamp_ns(msg: Any) -> int:
    """A joint state's header stamp, ns (whatever else is wrong with it)."""
    return stamp_to_ns(msg.header.stamp)


def answered_live(stamps: np.ndarray, stamp_ns: int, within_ns: int = 1_000) -> bool:
    """Is ``stamp_ns`` among the (float-rounded) answered ``stamps``?"""
    k = int(np.searchsorted(stamps, stamp_ns))
    return any(0 <= i < len(stamps) and abs(int(stamps[i]) - stamp_ns) <= within_ns
               for i in (k - 1, k))


GOAL_SOURCES = {1: "action", 2: "cancel"}
"""``rbfntsm_msgs/TrajectoryStatus.source`` values other than SOURCE_TOPIC (0)."""


def status_input(timestamp_ns: int, status: Any) -> tuple[int, RecordedInput]:
    """A recorded ``rbfntsm_msgs/TrajectoryStatus`` as the controller's input it answered,
    with the stamp of the joint state it came after (0: before the first).
    """
    after_ns = stamp_to_ns(status.after_state_stamp)
    now_ns = stamp_to_ns(status.stamp)
    source = GOAL_SOURCES.get(int(status.source))
    if source == "cancel":
        return after_ns, RecordedInput(InputKind.CANCEL, timestamp_ns, None, now_ns,
                                       status.goal_id)
    if source is None:
        return after_ns, RecordedInput(InputKind.TRAJECTORY, timestamp_ns, status.trajectory,
                                       now_ns)
    goal = SimpleNamespace(path_tolerance=list(status.path_tolerance),
                           goal_tolerance=list(status.goal_tolerance),
                           goal_time_tolerance=status.goal_time_tolerance,
                           multi_dof_trajectory=SimpleNamespace(points=[], joint_names=[]))
    return after_ns, RecordedInput(InputKind.TRAJECTORY, timestamp_ns, status.trajectory,
                                   now_ns, status.goal_id or None, goal)


def _place_decisions(inputs: list[RecordedInput],
                     decisions: list[tuple[int, RecordedInput]]) -> None:
    """Insert each decision (in recorded order) right after the joint state it followed
    live: the state whose stamp it names, searched from the previous decision on (the
    states the controller answered have increasing stamps); 0: before the first state.
    A state not in the bag: after the last one stamped before it.
    """
    position = 0
    for after_ns, decision in decisions:
        if after_ns:
            states = [k for k in range(position, len(inputs))
                      if inputs[k].kind is InputKind.STATE]
            exact = [k for k in states if state_stamp_ns(inputs[k].message) == after_ns]
            before = [k for k in states if state_stamp_ns(inputs[k].message) <= after_ns]
            chosen = exact[0] if exact else (before[-1] if before else position - 1)
            position = chosen + 1
        else:
            position = min(position, len(inputs))
            position = next((k for k in range(position, len(inputs))
                             if inputs[k].kind is InputKind.STATE), len(inputs))
        inputs.insert(position, decision)
        position += 1
