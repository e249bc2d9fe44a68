"""Replay a recorded run through a fresh controller and compare its efforts with the recorded ones.

The recorded inputs go, in recorded order, through a new
:class:`~rbfntsm_controller.session.ControllerSession`, the class the node's
callbacks call, so the replay takes the node's code path: the same reader (joint
states as their recorded CDR bytes, as the node's raw subscription takes them), core,
law, trajectory acceptance, fault and timeout handling.

Pairing the computed commands with the recorded ones
    The controller publishes exactly one command per joint state it answers (the
    law's effort, or zero on a fault) and otherwise only zero efforts: on a state
    timeout and when it stops. Its commands come from one reliable publisher, so the
    bag holds them in the order they were published. The replay produces its
    commands the same way and pairs them in order, the i-th computed with the i-th
    recorded:

    - a state the session skips (a joint missing, a NaN, a stamp that does not
      advance, such as a lockstep plant's republished state) produces no command,
      here as live;
    - a state the live controller never answered (its depth-1 queue dropped it, or it
      arrived before the subscription matched) but the recorder has: when the bag has
      ``~/law_state`` (one per answered state, with its stamp; in older bags
      ``~/controller_state``, then published every step too), such a state is not fed,
      unless the session would fault on it (a fault publishes no law state);
    - when the bag's timestamps are on the wall clock, a gap longer than
      ``state_timeout`` between the last answered state and the next state fed replays
      the timeout (zero effort, reset), as the node's 20 ms steady timer would have
      (a gap within 20 ms past the timeout is ambiguous);
    - recorded commands after the last computed one that are all zero are the stop's
      (and a timeout's after the run): reported, not compared. Any other surplus, on
      either side, parts the two at the first unpaired command;
    - except in a bag that was not closed (its recorder killed, read as far as it
      reached the disk): its last write can split the last steps between a command
      and its controller state, so up to :data:`CUT_SURPLUS` commands on one side
      only at its end are reported as cut, not compared.

Trajectory receipt time: see :mod:`.recorded`.
"""

from __future__ import annotations

import copy
import os
from typing import NamedTuple

import numpy as np

from ..errors import BagError, InputError
from ..laws import DynamicsModel
from ..names import CONTROLLER_NODE
from ..params import load_controller_params
from ..session import ControllerSession, StepKind
from .deviation import Deviation, Parting, compare
from .recorded import InputKind, RecordedRun, answered_live, load_recorded_run, state_stamp_ns

CUT_SURPLUS = 10
"""How many commands at the end of a bag that was not closed may lack their counterpart
(recorded or computed) without parting: the steps its last write to disk split."""


class ComputedCommand(NamedTuple):
    """A command the replayed controller published."""

    kind: str
    """``command``, ``fault`` or ``timeout``."""
    input_index: int
    """The joint state it answers (index in ``RecordedRun.inputs``); for a timeout, the
    state whose late arrival revealed it."""
    stamp_ns: int
    """That joint state's stamp, ns."""
    effort: np.ndarray


class ControllerReplay(NamedTuple):
    """A recorded run replayed through the controller, and how far its efforts are."""

    run: RecordedRun
    computed: tuple[ComputedCommand, ...]
    skipped: dict[str, int]
    """Skip reasons (numbers included) -> count."""
    not_seen_live: int
    """States the live controller never answered, left out (see the module doc)."""
    trailing_zeros: int
    """Recorded zero commands after the last computed one (the stop)."""
    recorded: np.ndarray
    """The paired recorded efforts, (paired, joints), then any unpaired surplus."""
    efforts: np.ndarray
    """The computed efforts, as ``recorded``."""
    deviation: Deviation
    unpaired: str
    """Why the counts differ, or ''."""

    @property
    def paired(self) -> int:
        """How many computed commands have a recorded one to compare with."""
        return min(len(self.computed), len(self.run.commands) - self.trailing_zeros)


def replay_controller(run: RecordedRun, *, tolerance: float = 0.0,
                      model: DynamicsModel | None = None) -> ControllerReplay:
    """Feed ``run``'s inputs through a new session and compare (see the module doc)."""
    session = ControllerSession(run.params, model=model)
    computed: list[ComputedCommand] = []
    skipped: dict[str, int] = {}
    not_seen = 0
    for index, item in enumerate(run.inputs):
        if item.kind is InputKind.TRAJECTORY:
            assert item.now_ns is not None, "a trajectory input has its receipt time"
            session.on_trajectory(item.message, item.now_ns, goal_id=item.goal_id,
                                  goal=item.goal)
            continue
        if item.kind is InputKind.CANCEL:
            session.cancel(item.goal_id)
            continue
        if item.kind is InputKind.RETUNE:
            session.retune(item.message.values)
            continue
        stamp_ns = state_stamp_ns(item.message)
        candidate = session
        if run.answered_stamps is not None and not answered_live(run.answered_stamps, stamp_ns):
            candidate = copy.deepcopy(session)  # a probe: did the live controller see it?
        timed_out = (run.wall_clock_timestamps
                     and candidate.check_state_timeout(item.timestamp_ns) is not None)
        # the recorded bytes, as the node's raw subscription read them (same values as
        # the decoded message: tests/test_joint_state_cdr.py)
        result = candidate.on_joint_state(item.message if item.raw is None else item.raw,
                                          item.timestamp_ns)
        if result.kind is StepKind.COMMAND and candidate is not session:
            # it would have been answered: the live controller never saw it (nor, then,
            # the gap before it: a stopped controller times nothing out)
            not_seen += 1
            continue
        session = candidate
        if timed_out:
            computed.append(ComputedCommand("timeout", index, stamp_ns, session.zero_effort.copy()))
        if result.kind is StepKind.SKIPPED:
            skipped[result.reason] = skipped.get(result.reason, 0) + 1
            continue
        assert result.effort is not None, "a command or a fault has an effort"
        computed.append(ComputedCommand(result.kind.value, index, stamp_ns, result.effort))
    return _compare(run, tuple(computed), skipped, not_seen, tolerance)


def replay_bag(bag: str | os.PathLike[str], *, config: str | os.PathLike[str] | None = None,
               tolerance: float = 0.0, controller: str = CONTROLLER_NODE) -> ControllerReplay:
    """Load the run at ``bag`` and replay it, with the parameters of ``config`` (a
    parameter YAML with the controller's section) or those stored with the run.
    """
    if not tolerance >= 0:
        raise InputError(f"tolerance must be >= 0, got {tolerance}")
    params = (load_controller_params(config, node_name=controller) if config is not None
              else None)
    run = load_recorded_run(bag, params=params, params_source=f"--config {config}",
                            controller=controller)
    return replay_controller(run, tolerance=tolerance)


def _compare(run: RecordedRun, computed: tuple[ComputedCommand, ...], skipped: dict[str, int],
             not_seen: int, tolerance: float) -> ControllerReplay:
    joints = run.params.joints
    recorded = [command.effort for command in run.commands]
    wrong = next((k for k, effort in enumerate(recorded) if effort.shape != (len(joints),)), None)
    if wrong is not None:
        raise BagError(f"bag {run.path}: recorded command {wrong} on {run.topics.commands} has "
                       f"{recorded[wrong].size} values; the controller drives {len(joints)} "
                       f"joints {list(joints)}")
    surplus = recorded[len(computed):]
    trailing = len(surplus) if all(not effort.any() for effort in surplus) else 0
    recorded = recorded[:len(recorded) - trailing]
    paired = min(len(computed), len(recorded))
    unpaired = ""
    cut = max(len(computed), len(recorded)) - paired
    cut_by_crash = run.cut_short and 0 < cut <= CUT_SURPLUS
    if cut_by_crash:
        side = "recorded" if len(recorded) > paired else "computed"
        unpaired = (f"the last {cut} {side} command(s) have no counterpart: the recording was "
                    "cut there (not closed); not compared")
    elif len(recorded) > paired:
        unpaired = (f"{len(recorded) - paired} recorded command(s) after the last computed "
                    "one, not all zero")
    elif len(computed) > paired:
        unpaired = f"{len(computed) - paired} computed command(s) have no recorded counterpart"
    efforts = np.array([c.effort for c in computed], dtype=float).reshape(-1, len(joints))
    recorded_array = np.array(recorded, dtype=float).reshape(-1, len(joints))
    deviation = compare(recorded_array[:paired], efforts[:paired], joints, tolerance)
    if unpaired and deviation.first_parting is None and not cut_by_crash:
        # the sequences part where one of them ends
        deviation = deviation._replace(first_parting=_end_parting(
            recorded_array, efforts, paired, joints))
    return ControllerReplay(run, computed, skipped, not_seen, trailing, recorded_array, efforts,
                            deviation, unpaired)


def _end_parting(recorded: np.ndarray, computed: np.ndarray, row: int,
                 joints: tuple[str, ...]) -> Parting:
    """Where one sequence ends: the first unpaired row (NaN on the side that has none)."""
    def value(array: np.ndarray) -> float:
        return float(array[row, 0]) if row < len(array) else float("nan")

    return Parting(row, joints[0], value(recorded), value(computed))
