"""The controller between messages and the law: what the node's callbacks call.

:class:`ControllerCore` turns one joint-state sample (stamp in ns, positions and
velocities in the controller's ``joints`` order) into one effort command. The
ROS node, the offline experiment and bag replay all drive this same object, so a
run replays to the same efforts. It has no ROS import: stamps are integer
nanoseconds, so periods and reference times are computed exactly the same way
everywhere.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .errors import InputError
from .laws import ControlLaw, DynamicsModel, LawRecord, make_law
from .laws.tde import TimeDelayLaw
from .params import ControllerParams
from .trajectory import (
    JointTrajectory,
    Reference,
    TrajectorySampler,
    TrajectorySegments,
    accept_trajectory,
    trajectory_segments,
)


class CoreOutput(NamedTuple):
    """One control step: the command and what led to it."""

    stamp_ns: int
    effort: np.ndarray
    """N m, in ``joints`` order."""
    reference: Reference
    error: np.ndarray
    """q_d - q, rad."""
    period: float
    """The period L used, s."""
    record: LawRecord
    position: np.ndarray
    """q measured, rad, ``joints`` order."""
    velocity: np.ndarray
    """dq measured, rad/s."""


class PreparedTrajectory(NamedTuple):
    """An accepted trajectory with its pieces computed: starting it is constant time."""

    trajectory: JointTrajectory
    """In ``joints`` order, its start resolved (:func:`.trajectory.accept_trajectory`)."""
    segments: TrajectorySegments


class ControllerCore:
    """Law + reference + timing for one set of joints.

    Args:
        params: controller parameters (law, joints, gains).
        model: the exact model, for ``ctc`` only.
    """

    def __init__(self, params: ControllerParams, *, model: DynamicsModel | None = None) -> None:
        self.params = params
        self._model = model
        self.law: ControlLaw = make_law(params, model=model)
        self.joints = params.joints
        self.reset()

    def reset(self) -> None:
        """Forget the trajectory, the held position and the law's memory."""
        self.law.reset()
        self._last_stamp_ns: int | None = None
        self._last_state: tuple[np.ndarray, np.ndarray] | None = None
        self._hold: Reference | None = None
        self._pending: PreparedTrajectory | None = None
        self._sampler: TrajectorySampler | None = None

    @property
    def has_trajectory(self) -> bool:
        """Whether a trajectory is active or accepted and waiting for a joint state to start."""
        return self._sampler is not None or self._pending is not None

    @property
    def trajectory_end_ns(self) -> int | None:
        """When the active trajectory's last point is reached, ns; None without one."""
        if self._sampler is not None:
            return self._sampler.end_ns
        if self._pending is not None:
            return self._pending.segments.end_ns
        return None

    @property
    def last_state(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(stamp ns, position, velocity) of the latest state stepped on, or None."""
        if self._last_state is None or self._last_stamp_ns is None:
            return None
        return (self._last_stamp_ns, *self._last_state)

    def accept(self, trajectory: JointTrajectory, now_ns: int) -> JointTrajectory:
        """``trajectory`` checked with joint_trajectory_controller's rules as the parameters
        set them, in ``joints`` order; TrajectoryError if rejected. Changes nothing.
        """
        return accept_with(self.params, trajectory, now_ns)

    def prepare(self, trajectory: JointTrajectory, now_ns: int) -> PreparedTrajectory:
        """:meth:`accept`, and the trajectory's pieces computed; changes nothing (a caller
        may run it off the control path: :func:`prepare_with`).
        """
        return prepare_with(self.params, trajectory, now_ns)

    def start(self, prepared: PreparedTrajectory) -> None:
        """Run a prepared trajectory (it replaces the old one), joined from the latest
        measured state; before any state arrives, from the first one
        (:class:`~rbfntsm_controller.trajectory.TrajectorySampler`).
        """
        self._pending = prepared
        self._sampler = None
        if self._last_state is not None and self._last_stamp_ns is not None:
            self._start_pending(self._last_stamp_ns, *self._last_state)

    def set_trajectory(self, trajectory: JointTrajectory, now_ns: int) -> JointTrajectory:
        """Accept a new trajectory and run it (:meth:`prepare`, :meth:`start`), or raise
        TrajectoryError.
        """
        prepared = self.prepare(trajectory, now_ns)
        self.start(prepared)
        return prepared.trajectory

    def hold(self) -> None:
        """Drop the trajectory and hold the latest measured position (JTC's hold on a
        cancel or a tolerance violation); before any state, the first one.
        """
        self._pending = None
        self._sampler = None
        self._hold = None
        if self._last_state is not None:
            self._hold = _at_rest(self._last_state[0])

    def _start_pending(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray) -> None:
        assert self._pending is not None, "no trajectory pending"
        self._sampler = TrajectorySampler(self._pending.trajectory, position, velocity,
                                          join_ns=stamp_ns, segments=self._pending.segments)
        self._pending = None

    @property
    def sampler(self) -> TrajectorySampler | None:
        """The running trajectory (None while holding or before the first state)."""
        return self._sampler

    def retune(self, params: ControllerParams) -> None:
        """Use new gains from the next step on, keeping the TDE memory.

        Changing ``joints`` is not a retune: build a new core.
        """
        if params.joints != self.joints:
            raise InputError("joints cannot change while running")
        law = make_law(params, model=self._model)
        if isinstance(law, TimeDelayLaw) and isinstance(self.law, TimeDelayLaw):
            law.take_memory(self.law)
        law.take_applied(self.law)
        self.law = law
        self.params = params

    def update(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray, *,
               hold_if: Callable[[Reference], bool] | None = None,
               checked: bool = False) -> CoreOutput:
        """One step from a measured state, in ``joints`` order.

        The period is the time since the previous sample (the nominal period on
        the first). ``hold_if(reference)``, before the law steps: True drops the
        trajectory and holds the measured position from this step on (a tolerance
        violated: the torque of this step already holds). Raises InputError for a
        stamp that does not advance; the law's errors pass through.

        ``checked``: the caller promises ``position`` and ``velocity`` are finite float64
        arrays of shape (n,) (the session's joint-state reader makes them so), and the
        law's input checks are skipped (:meth:`ControlLaw.step_checked`: the references
        are the core's own, from an accepted trajectory or the measured position).
        """
        stamp_ns = int(stamp_ns)
        if self._last_stamp_ns is None:
            period = float(self.params["period"])
        else:
            if stamp_ns <= self._last_stamp_ns:
                raise InputError(f"joint state stamp {stamp_ns} ns does not advance past "
                                 f"{self._last_stamp_ns} ns")
            period = (stamp_ns - self._last_stamp_ns) * 1e-9
        if self._pending is not None:
            self._start_pending(stamp_ns, position, velocity)
        if self._sampler is not None:
            reference = self._sampler.sample(stamp_ns)
        else:
            if self._hold is None:
                self._hold = _at_rest(position)
            reference = self._hold
        if hold_if is not None and hold_if(reference):
            self._pending = self._sampler = None
            self._hold = reference = _at_rest(position)
        step = self.law.step_checked if checked else self.law.step
        output = step(position, velocity, reference.position, reference.velocity,
                      reference.acceleration, period)
        self._last_stamp_ns = stamp_ns
        self._last_state = (position, velocity)
        return CoreOutput(stamp_ns, output.torque, reference, reference.position - position,
                          period, output.record, position, velocity)


def _at_rest(position: np.ndarray) -> Reference:
    zeros = np.zeros(len(position))
    return Reference(np.array(position, dtype=float), zeros, zeros.copy())


def accept_with(params: ControllerParams, trajectory: JointTrajectory,
                now_ns: int) -> JointTrajectory:
    """``trajectory`` checked with joint_trajectory_controller's rules as ``params`` set
    them, in ``params.joints`` order; TrajectoryError if rejected.
    """
    return accept_trajectory(
        trajectory, params.joints, now_ns,
        allow_partial_joints=params["allow_partial_joints_goal"],
        allow_nonzero_end_velocity=params["allow_nonzero_velocity_at_trajectory_end"])


def prepare_with(params: ControllerParams, trajectory: JointTrajectory,
                 now_ns: int) -> PreparedTrajectory:
    """:func:`accept_with`, and the trajectory's pieces computed: needs nothing of a
    running controller but its parameters (the intake process prepares with it).
    """
    accepted = accept_with(params, trajectory, now_ns)
    return PreparedTrajectory(accepted, trajectory_segments(accepted))
