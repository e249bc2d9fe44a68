"""A recorded ROS run -> :class:`~rbfntsm_controller.analysis.runs.Run`.

The controller publishes ``~/controller_state``
(``control_msgs/msg/JointTrajectoryControllerState``) at ``state_publish_rate``:
every control step with 0, as ``rbfntsm-run`` sets it (at JTC's default 50 Hz, a Run
has a sample per published state only); a bag of that topic holds everything the
criteria need: the step's stamp, the reference, the error and the
effort. So the Run of a bag has one sample per control step, timed by the
joint-state stamps the controller saw, exactly as ``run_offline`` times its samples:

- ``times`` = ``header.stamp``, in s from the run's origin: the start of the
  trajectory the controller accepted (``start_time`` of the last accepted
  ``~/trajectory_status`` in the bag), or 0 when the bag has none; computed in
  integer ns, so sim-time stamps give exactly ``run_offline``'s ``k * period``;
- ``reference`` = ``reference.positions``, ``position`` = reference - ``error.positions``,
  ``effort`` = ``output.effort``; joint names: ``joint_names``;
- the law: custom data ``law``, else the parameters' ``law``, else ``unknown``;
- a run is cut and marked diverged where ``|e|`` first exceeds :data:`DIVERGENCE_ERROR`
  or a value is non-finite, the rule of the offline loop.

A bag of a session by hand holds several trajectories: :func:`runs_from_bag` gives
one Run per accepted trajectory, each in its own window (from its start to the
receipt of the next one), so steps held before or between trajectories, and a
state with a stray stamp, are in no window.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from ..bags import bag_custom_data, bag_topics, read_bag
from ..conversions import stamp_to_ns
from ..errors import BagError
from ..names import CONTROLLER_STATE_TOPIC, CONTROLLER_STATUS_TOPIC, KEY_CONTROLLER_PARAMS, KEY_LAW
from .runs import Run

DIVERGENCE_ERROR = np.pi
"""|q_d - q| beyond this (rad) marks a run diverged; arm_sim.experiment uses the same."""


class _Steps(NamedTuple):
    """The control steps of a bag, ordered by stamp, one per stamp."""

    stamps: np.ndarray
    """ns, int64, (k,)."""
    reference: np.ndarray
    """rad, (k, n)."""
    error: np.ndarray
    effort: np.ndarray
    joints: tuple[str, ...]


class TrajectoryWindow(NamedTuple):
    """Where one accepted trajectory ruled: [start_ns, end_ns) on the controller's clock."""

    start_ns: int
    end_ns: int | None
    """The next accepted trajectory's receipt; None for the last one."""


def run_from_bag(path: str | os.PathLike[str], *, origin_ns: int | None = None,
                 duration: float | None = None, topic: str = CONTROLLER_STATE_TOPIC) -> Run:
    """The Run recorded in the bag at ``path`` (a directory or a storage file).

    ``origin_ns``: time 0 of the run on the controller's clock (default: the
    recorded trajectory start, see the module docstring). ``duration``: keep only
    the steps with ``0 <= t < duration`` s, as ``run_offline(duration=...)``.
    Raises BagError for a path that is not a readable bag, or a bag without
    controller-state messages (the message says which topics it has).
    """
    path = Path(path)
    steps = _read_steps(path, topic)
    custom = bag_custom_data(path)
    if origin_ns is None:
        windows = trajectory_windows(path)
        origin_ns = windows[-1].start_ns if windows else 0
    keep = np.arange(len(steps.stamps))
    if duration is not None:
        offset = steps.stamps - origin_ns
        keep = keep[(offset >= 0) & (offset < round(duration * 1e9))]
        if not keep.size:
            raise BagError(f"bag {path} has no control step in the first {duration:g} s "
                           "of the trajectory")
    return _run(steps, keep, origin_ns, _law(custom))


def runs_from_bag(path: str | os.PathLike[str], *, topic: str = CONTROLLER_STATE_TOPIC
                  ) -> list[Run]:
    """One Run per accepted trajectory of the bag, each in its window (see the module
    docstring); the whole bag as one Run when it records no trajectory status.
    """
    path = Path(path)
    steps = _read_steps(path, topic)
    law = _law(bag_custom_data(path))
    windows = trajectory_windows(path)
    if not windows:
        return [_run(steps, np.arange(len(steps.stamps)), 0, law)]
    runs = []
    for number, window in enumerate(windows, start=1):
        inside = steps.stamps >= window.start_ns
        if window.end_ns is not None:
            inside &= steps.stamps < window.end_ns
        keep = np.flatnonzero(inside)
        if keep.size:
            name = law if len(windows) == 1 else f"{law} #{number}"
            runs.append(_run(steps, keep, window.start_ns, name))
    if not runs:
        raise BagError(f"bag {path}: no control step within any accepted trajectory")
    return runs


def trajectory_windows(path: str | os.PathLike[str]) -> list[TrajectoryWindow]:
    """The windows of the accepted trajectories recorded on ``~/trajectory_status``."""
    path = Path(path)
    if CONTROLLER_STATUS_TOPIC not in bag_topics(path):
        return []
    accepted = [(stamp_to_ns(msg.stamp), stamp_to_ns(msg.start_time))
                for _, _, msg in read_bag(path, [CONTROLLER_STATUS_TOPIC])
                if msg.accepted and len(msg.trajectory.points)]
    return [TrajectoryWindow(start, accepted[k + 1][0] if k + 1 < len(accepted) else None)
            for k, (_, start) in enumerate(accepted)]


def trajectory_start_ns(path: str | os.PathLike[str]) -> int | None:
    """The start of the last accepted trajectory recorded in the bag, or None."""
    windows = trajectory_windows(path)
    return windows[-1].start_ns if windows else None


def _read_steps(path: Path, topic: str) -> _Steps:
    topics = bag_topics(path)
    if topic not in topics:
        raise BagError(f"bag {path} has no {topic} topic, so no controller state to "
                       f"evaluate (topics: {', '.join(sorted(topics)) or 'none'})")
    stamps, reference, error, effort = [], [], [], []
    joints: tuple[str, ...] = ()
    for _, _, msg in read_bag(path, [topic]):
        joints = joints or tuple(msg.joint_names)
        stamps.append(stamp_to_ns(msg.header.stamp))
        reference.append(np.asarray(msg.reference.positions, dtype=float))
        error.append(np.asarray(msg.error.positions, dtype=float))
        effort.append(np.asarray(msg.output.effort, dtype=float))
    if not stamps:
        raise BagError(f"bag {path} has a {topic} topic but no messages on it")
    # Bag order is receive order; the control steps are ordered by their stamps.
    order = np.argsort(np.asarray(stamps), kind="stable")
    unique = [int(i) for k, i in enumerate(order) if k == 0 or stamps[i] != stamps[order[k - 1]]]
    try:
        return _Steps(np.asarray(stamps, dtype=np.int64)[unique],
                      np.array([reference[i] for i in unique]),
                      np.array([error[i] for i in unique]),
                      np.array([effort[i] for i in unique]), joints)
    except ValueError as exc:  # ragged: not one value per joint
        raise BagError(f"bag {path}: {topic}: {exc}") from None


def _run(steps: _Steps, keep: np.ndarray, origin_ns: int, law: str) -> Run:
    times = (steps.stamps[keep] - origin_ns) * 1e-9
    reference, error = steps.reference[keep], steps.error[keep]
    run = Run(law, steps.joints, times, reference - error, reference, steps.effort[keep])
    return _cut_at_divergence(run, error)


def _law(custom: dict[str, str]) -> str:
    return custom.get(KEY_LAW) or str(_params_from_custom_data(custom).get("law") or "unknown")


def _params_from_custom_data(custom: dict[str, str]) -> dict[str, Any]:
    """The controller's flat ``ros__parameters`` from the custom data ({} if absent)."""
    text = custom.get(KEY_CONTROLLER_PARAMS)
    if not text:
        return {}
    try:
        document = yaml.safe_load(text)
        section = next(iter(document.values()))["ros__parameters"]
    except (yaml.YAMLError, AttributeError, StopIteration, KeyError, TypeError):
        return {}
    return section if isinstance(section, dict) else {}


def _cut_at_divergence(run: Run, error: np.ndarray) -> Run:
    """Stop the run at its first diverged sample, kept as the offline loop keeps it."""
    finite = np.isfinite(error).all(axis=1) & np.isfinite(run.effort).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        return run._replace(times=run.times[:k], position=run.position[:k],
                            reference=run.reference[:k], effort=run.effort[:k],
                            diverged_at=float(run.times[k]),
                            divergence_reason="non-finite controller state")
    beyond = np.abs(error).max(axis=1, initial=0.0) > DIVERGENCE_ERROR
    if beyond.any():
        k = int(np.argmax(beyond)) + 1
        return run._replace(times=run.times[:k], position=run.position[:k],
                            reference=run.reference[:k], effort=run.effort[:k],
                            diverged_at=float(run.times[k - 1]),
                            divergence_reason=f"|e| > {DIVERGENCE_ERROR:.3f} rad")
    return run
