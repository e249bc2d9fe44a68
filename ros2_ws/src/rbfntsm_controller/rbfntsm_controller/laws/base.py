"""The interface every control law implements, and its input checks.

A law is a stateful object: ``reset()`` forgets the past, ``step()`` takes one
sample of the measured state and of the reference and returns the torque to hold
until the next sample. Every argument is checked at this entry point, and a step
never returns a non-finite torque: it raises :class:`NonFiniteOutputError`
instead, so a caller can stop the robot.
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar, NamedTuple

import numpy as np

from ..errors import InputError, NonFiniteOutputError, ParameterError
from ..parameters import ParameterSpec, check_value
from .specs import EFFORT_LIMITS, EFFORT_RATE_LIMIT, Requirement


class LawRecord(NamedTuple):
    """Internals of one step, for logging. All arrays have n rows.

    Quantities a law does not have are zeros (never NaN), so a record can be
    published and plotted as it is.
    """

    sliding_variable: np.ndarray
    """S, rad, shape (n,)."""
    switching_term: np.ndarray
    """The robust term u added to the reference acceleration, rad/s^2, shape (n,)
    (K sign S, the super-twisting term, the RBF term, or the PD/PID terms)."""
    tde_estimate: np.ndarray
    """Time-delay estimate of the unknown dynamics ``tau_prev - Mbar ddq_prev``, N m, (n,)."""
    rbf_weight_norms: np.ndarray
    """Euclidean norms of the two RBF weight vectors per joint, shape (n, 2)."""
    torque_demand: np.ndarray
    """Torque before the effort limits are applied, N m, shape (n,)."""
    saturated: np.ndarray
    """True where the torque was clamped to the effort limit, shape (n,)."""


class LawOutput(NamedTuple):
    """What ``ControlLaw.step`` returns."""

    torque: np.ndarray
    """Torque to apply, N m, shape (n,), finite, within the effort limits."""
    record: LawRecord


_new_tuple = tuple.__new__


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """Convert ``value`` to a float vector of shape ``(size,)`` or raise InputError."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a sequence of {size} numbers: {exc}") from None
    if array.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got shape {array.shape}")
    return array


def all_finite(*arrays: np.ndarray) -> bool:
    """Whether every entry is finite; on the few values of a control step a sum in
    Python floats is 5x faster than ``np.isfinite(...).all()`` (and, unlike NumPy's,
    raises no floating-point warning). Only an overflowing sum needs the exact check.
    """
    values: list[float] = []
    for array in arrays:
        values += array.tolist()
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def joint_vector(spec: ParameterSpec, value: object, n_joints: int | None = None) -> np.ndarray:
    """``value`` as a float vector checked by the rules of ``spec`` (bounds, one value
    per joint), or InputError naming the parameter. With ``n_joints`` None, the
    vector's length is the number of joints (it must not be empty).
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{spec.name} must be a list of numbers: {exc}") from None
    if array.ndim != 1 or (n_joints is None and array.size == 0):
        raise InputError(f"{spec.name} must be a non-empty list with one value per joint, "
                         f"got shape {array.shape}")
    values = tuple(array.tolist())
    if spec.kind == "integer_array" and not all(math.isfinite(v) and v == round(v)
                                                 for v in values):
        raise InputError(f"{spec.name} must be integers, got {list(values)}")
    try:
        check_value(spec, values, n_joints=array.size if n_joints is None else n_joints,
                    label=spec.name)
    except ParameterError as exc:
        raise InputError(str(exc)) from None
    return array


def check_gamma(gamma: float) -> float:
    """The terminal-sliding power must satisfy 1 < gamma < 2 (eq. 2)."""
    gamma = float(gamma)
    if not 1.0 < gamma < 2.0:
        raise InputError(f"gamma must satisfy 1 < gamma < 2, got {gamma}")
    return gamma


def check_mbar(mbar: object, size: int) -> np.ndarray:
    """Constant inertia estimate Mbar: a diagonal (n,) or a full (n, n) matrix.

    Returns the (n, n) matrix. A full matrix must be symmetric positive definite.
    """
    array = np.asarray(mbar, dtype=float)
    if array.shape == (size,):
        if not (np.isfinite(array).all() and (array > 0).all()):
            raise InputError(f"diagonal Mbar must be finite and positive, got {array.tolist()}")
        return np.diag(array)
    if array.shape == (size * size,):
        array = array.reshape(size, size)
    if array.shape != (size, size):
        raise InputError(
            f"Mbar must have {size} (diagonal) or {size * size} (full, row-major) "
            f"entries, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise InputError("Mbar must be finite")
    if not np.allclose(array, array.T, rtol=1e-9, atol=1e-12):
        raise InputError("a full Mbar must be symmetric")
    if np.linalg.eigvalsh(array).min() <= 0:
        raise InputError("a full Mbar must be positive definite")
    return array


class ControlLaw(abc.ABC):
    """Base of every law: input checks, effort limits, and the finite-output guard.

    Subclasses implement :meth:`_compute`, returning the torque demand and the
    record fields, and :meth:`_reset_state`.
    """

    name: ClassVar[str]
    """The law's name: the value of the ``law`` parameter, and its section in the YAML."""
    summary: ClassVar[str] = ""
    """One line: what the law is (the docs' and the tools' list of laws)."""
    parameters: ClassVar[tuple[ParameterSpec, ...]] = ()
    """The law's own gains: its YAML section (names without the section prefix)."""
    requires: ClassVar[frozenset[Requirement]] = frozenset()
    """What the law needs beyond its gains (shared parameters, the exact model)."""

    def __init__(self, n_joints: int, *, effort_limits: object = None) -> None:
        if int(n_joints) != n_joints or n_joints < 1:
            raise InputError(f"n_joints must be a positive integer, got {n_joints!r}")
        self.n_joints = int(n_joints)
        limits = joint_vector(EFFORT_LIMITS, () if effort_limits is None else effort_limits,
                              self.n_joints)
        self.effort_limits = limits if limits.size else np.full(self.n_joints, np.inf)
        self._limited = bool(np.isfinite(self.effort_limits).any())
        self._unsaturated = np.zeros(self.n_joints, dtype=bool)
        self._zeros = np.zeros(self.n_joints)
        self._zero_norms = np.zeros((self.n_joints, 2))
        self.effort_rate_limits = np.full(self.n_joints, np.inf)
        self._rate_limited = False
        self._applied = np.zeros(self.n_joints)
        self.reset()

    def set_effort_rate_limit(self, limits: object) -> None:
        """|d tau/dt| limit per joint, N m/s (empty or None: none), from the next step on.

        The limit is relative to the torque last applied, which a :meth:`reset` keeps:
        a restart must not step from that torque to a new one in one sample.
        """
        array = joint_vector(EFFORT_RATE_LIMIT, () if limits is None else limits, self.n_joints)
        self.effort_rate_limits = array if array.size else np.full(self.n_joints, np.inf)
        self._rate_limited = bool(np.isfinite(self.effort_rate_limits).any())

    def take_applied(self, other: ControlLaw) -> None:
        """Continue the effort-rate limit from ``other``'s last torque (a retune)."""
        if other.n_joints == self.n_joints:
            self._applied = other._applied

    def zero_applied(self) -> None:
        """Zero effort was applied instead of this law's torque (a fault, a timeout): the
        effort-rate limit ramps up from zero.
        """
        self._applied = np.zeros(self.n_joints)

    def reset(self) -> None:
        """Forget every past sample (TDE memory, integrals, RBF weights)."""
        self._reset_state()

    def step(self, q: object, dq: object, q_d: object, dq_d: object, ddq_d: object,
             period: float) -> LawOutput:
        """One control step.

        Args:
            q: measured joint positions, rad, shape (n,).
            dq: measured joint velocities, rad/s, shape (n,).
            q_d: reference position, rad, shape (n,).
            dq_d: reference velocity, rad/s, shape (n,).
            ddq_d: reference acceleration, rad/s^2, shape (n,).
            period: the real time since the previous sample, s, > 0 (on the
                first step after a reset, the nominal period).

        Returns:
            LawOutput with the torque (N m) to hold until the next sample.

        Raises:
            InputError: a wrong shape, a non-finite value, a period <= 0.
            NonFiniteOutputError: the law computed a non-finite torque (the
                internal state is left as it was before this step's commit).
        """
        n = self.n_joints
        q = as_vector(q, n, "q")
        dq = as_vector(dq, n, "dq")
        q_d = as_vector(q_d, n, "q_d")
        dq_d = as_vector(dq_d, n, "dq_d")
        ddq_d = as_vector(ddq_d, n, "ddq_d")
        if not all_finite(q, dq, q_d, dq_d, ddq_d):
            raise InputError("q, dq, q_d, dq_d and ddq_d must be finite")
        if not (isinstance(period, (int, float, np.floating)) and math.isfinite(period)
                and period > 0):
            raise InputError(f"period must be a finite number > 0 s, got {period!r}")
        return self.step_checked(q, dq, q_d, dq_d, ddq_d, float(period))

    def step_checked(self, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray,
                     ddq_d: np.ndarray, period: float) -> LawOutput:
        """:meth:`step` without its input checks, for a caller that made them already.

        The arguments must be what :meth:`step`'s checks make of its own: float64 arrays
        of shape (n,) (rad, rad/s, rad/s^2, as :meth:`step`) holding finite values, and a
        Python float period > 0 s. Nothing here checks that (``ControllerCore``'s
        control step: its states come checked from the joint-state reader and its
        references from an accepted trajectory; the five conversions and the finite
        check were a fifth of a 2-joint step). A non-finite value slipped through still
        ends as a non-finite torque, and so as :class:`NonFiniteOutputError`, never as
        a command. The results are :meth:`step`'s to the last bit.
        """
        demand, sliding, switching, tde, norms = self._compute(q, dq, q_d, dq_d, ddq_d, period)
        if not all_finite(demand):
            raise NonFiniteOutputError(
                f"{self.name} computed a non-finite torque {demand.tolist()}")
        if self._limited:
            torque = np.minimum(np.maximum(demand, -self.effort_limits), self.effort_limits)
            saturated = torque != demand
        else:
            torque, saturated = demand, self._unsaturated
        if self._rate_limited:
            change = self.effort_rate_limits * period
            torque = np.minimum(np.maximum(torque, self._applied - change), self._applied + change)
            saturated = torque != demand
        self._applied = torque
        self._commit(torque)
        # tuple.__new__: the named tuples' own __new__ is a Python call each (~0.3 us)
        return _new_tuple(LawOutput, (torque, _new_tuple(
            LawRecord, (sliding, switching, tde, norms, demand, saturated))))

    @abc.abstractmethod
    def _compute(self, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray,
                 ddq_d: np.ndarray, period: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (torque demand, S, u, TDE estimate, RBF weight norms)."""

    @abc.abstractmethod
    def _reset_state(self) -> None:
        """Reset the law's own memory."""

    def _commit(self, torque: np.ndarray) -> None:  # noqa: B027 (optional hook, a no-op here)
        """Called with the applied (clamped) torque once a step succeeded."""
