"""Time delay estimation (TDE) and the laws built on it.

TDE replaces the unknown dynamics ``N = (M(q) - Mbar) ddq + C dq + G + F + tau_d``
by its value one sample ago, ``N_hat = tau_prev - Mbar ddq_prev`` (eqs. 5-6), so the
law needs no model of the robot, only a constant inertia estimate ``Mbar``.

``ddq_prev`` is the mean acceleration over the last period, ``(dq - dq_prev) / L``,
the period during which ``tau_prev`` was applied, optionally low-pass filtered.
The acceleration error then iterates with ``I - M(q)^-1 Mbar``: its spectral
radius must stay below 1 wherever the robot goes (``rbfntsm-check-tde``).
"""

from __future__ import annotations

import abc

import numpy as np

from ..errors import InputError, ParameterError
from ..parameters import check_value
from .base import ControlLaw, check_mbar
from .portable import matvec
from .specs import ACCELERATION_FILTER, Requirement


class TimeDelayLaw(ControlLaw):
    """``tau = N_hat + Mbar (ddq_d + a)`` where ``a`` is the law's acceleration term.

    Args:
        n_joints: number of joints n.
        mbar: constant inertia estimate, kg m^2: diagonal (n,) or full (n, n).
        acceleration_filter: time constant of a first-order low-pass filter on the
            finite-difference acceleration, s; 0 (default) uses it raw, as the paper.
        effort_limits: |tau| limits, N m, shape (n,), or None for none.
    """

    requires = frozenset({Requirement.TDE})

    def __init__(self, n_joints: int, *, mbar: object, acceleration_filter: float = 0.0,
                 effort_limits: object = None) -> None:
        self.mbar = check_mbar(mbar, n_joints)
        try:
            check_value(ACCELERATION_FILTER, float(acceleration_filter),
                        label="acceleration_filter")
        except (ParameterError, TypeError, ValueError) as exc:
            raise InputError(f"acceleration_filter: {exc}") from None
        self.acceleration_filter = float(acceleration_filter)
        super().__init__(n_joints, effort_limits=effort_limits)

    def _reset_state(self) -> None:
        self._torque_prev = np.zeros(self.n_joints)
        self._velocity_prev: np.ndarray | None = None
        self._acceleration_prev = np.zeros(self.n_joints)
        self._pending_velocity: np.ndarray | None = self._velocity_prev
        self._pending_acceleration = self._acceleration_prev
        self._reset_law_state()

    def _reset_law_state(self) -> None:
        """Reset the memory of the acceleration term (integrals, weights)."""

    def _tde_estimate(self, dq: np.ndarray, period: float) -> np.ndarray:
        """``tau_prev - Mbar ddq_prev``; the first step after a reset has ddq_prev = 0."""
        if self._velocity_prev is None:
            acceleration = self._acceleration_prev
        else:
            raw = (dq - self._velocity_prev) / period
            if self.acceleration_filter > 0.0:
                blend = period / (period + self.acceleration_filter)
                acceleration = self._acceleration_prev + blend * (raw - self._acceleration_prev)
            else:
                acceleration = raw
        self._pending_velocity = dq
        self._pending_acceleration = acceleration
        return self._torque_prev - matvec(self.mbar, acceleration)

    def _compute(self, q, dq, q_d, dq_d, ddq_d, period):  # the control step's hot path
        tde = self._tde_estimate(dq, period)
        acceleration, sliding, switching, norms = self._acceleration_term(
            q_d - q, dq_d - dq, period)
        demand = tde + matvec(self.mbar, ddq_d + acceleration)
        return demand, sliding, switching, tde, norms

    def take_memory(self, other: TimeDelayLaw) -> None:
        """Continue from ``other``'s last torque and velocity: a live retune without a
        torque jump. Subclasses also take what they share (integrals, weights).
        """
        if other.n_joints != self.n_joints:
            raise InputError("cannot take the memory of a law with another number of joints")
        self._torque_prev = other._torque_prev
        self._velocity_prev = other._velocity_prev
        self._acceleration_prev = other._acceleration_prev

    def _commit(self, torque: np.ndarray) -> None:
        self._torque_prev = torque
        self._velocity_prev = self._pending_velocity
        self._acceleration_prev = self._pending_acceleration
        self._commit_law_state()

    def _commit_law_state(self) -> None:
        """Apply the state update computed by the last ``_acceleration_term``."""

    @abc.abstractmethod
    def _acceleration_term(self, error: np.ndarray, error_rate: np.ndarray, period: float
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (acceleration added to ddq_d, S, u, RBF weight norms)."""

