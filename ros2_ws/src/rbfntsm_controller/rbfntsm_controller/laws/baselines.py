"""The laws users compare the paper's against.

- :class:`TimeDelayPd`: time-delay control with PD, ``tau = N_hat + Mbar (ddq_d + Kd de + Kp e)``,
  model-free like the paper's laws.
- :class:`ComputedTorque`: ``tau = M(q) (ddq_d + Kd de + Kp e) + C(q, dq) dq + G(q)`` with the
  exact model: a reference point, not model-free.
- :class:`EffortPid`: joint_trajectory_controller's effort PID,
  ``tau = k_ff dq_d + Kp e + Ki integral(e) + Kd de``, what a ros2_control user gets today.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..errors import InputError
from .base import ControlLaw, check_positive_vector, first_joint_vector
from .tde import TimeDelayLaw


class TimeDelayPd(TimeDelayLaw):
    """Time-delay control with PD (TDC).

    Args:
        kp: stiffness per joint, 1/s^2, shape (n,), positive.
        kd: damping per joint, 1/s, shape (n,), positive.
        mbar, acceleration_filter, effort_limits: see :class:`.tde.TimeDelayLaw`.
    """

    name = "tdc"

    def __init__(self, *, kp: object, kd: object, mbar: object,
                 acceleration_filter: float = 0.0, effort_limits: object = None) -> None:
        self.kp = first_joint_vector(kp, "kp")
        self.kd = check_positive_vector(kd, self.kp.size, "kd")
        super().__init__(self.kp.size, mbar=mbar, acceleration_filter=acceleration_filter,
                         effort_limits=effort_limits)

    def _acceleration_term(self, error, error_rate, period):
        switching = self.kd * error_rate + self.kp * error
        return switching, self._zeros, switching, self._zero_norms


class DynamicsModel(Protocol):
    """What :class:`ComputedTorque` needs of a robot model (arm_sim's plant provides it)."""

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), kg m^2, shape (n, n)."""

    def nonlinear_effects(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq + G(q), N m, shape (n,)."""


class ComputedTorque(ControlLaw):
    """Computed torque with an exact model (not model-free).

    Args:
        model: provides ``mass_matrix(q)`` and ``nonlinear_effects(q, dq)``.
        kp, kd: per joint, 1/s^2 and 1/s, positive.
        effort_limits: |tau| limits, N m, or None.
    """

    name = "ctc"
    model_free = False

    def __init__(self, *, model: DynamicsModel, kp: object, kd: object,
                 effort_limits: object = None) -> None:
        if not (hasattr(model, "mass_matrix") and hasattr(model, "nonlinear_effects")):
            raise InputError("computed torque needs a model with mass_matrix(q) and "
                             "nonlinear_effects(q, dq)")
        self.model = model
        self.kp = first_joint_vector(kp, "kp")
        self.kd = check_positive_vector(kd, self.kp.size, "kd")
        super().__init__(self.kp.size, effort_limits=effort_limits)

    def _reset_state(self) -> None:
        pass

    def _compute(self, q, dq, q_d, dq_d, ddq_d, period):
        switching = self.kd * (dq_d - dq) + self.kp * (q_d - q)
        demand = (self.model.mass_matrix(q) @ (ddq_d + switching)
                  + self.model.nonlinear_effects(q, dq))
        return demand, self._zeros, switching, self._zeros, self._zero_norms


class EffortPid(ControlLaw):
    """joint_trajectory_controller's effort PID with velocity feed-forward.

    Args:
        kp: N m/rad, shape (n,), positive.
        ki: N m/(rad s), shape (n,), >= 0.
        kd: N m s/rad, shape (n,), >= 0.
        k_ff: velocity feed-forward, N m s/rad, shape (n,), >= 0.
        i_clamp: bound on |ki * integral(e)|, N m, shape (n,), >= 0 (0: none), as
            control_toolbox's ``i_clamp``.
        effort_limits: |tau| limits, N m, or None.
    """

    name = "pid"

    def __init__(self, *, kp: object, ki: object, kd: object, k_ff: object,
                 i_clamp: object = None, effort_limits: object = None) -> None:
        self.kp = first_joint_vector(kp, "kp")
        n = self.kp.size
        self.ki = check_positive_vector(ki, n, "ki", allow_zero=True)
        self.kd = check_positive_vector(kd, n, "kd", allow_zero=True)
        self.k_ff = check_positive_vector(k_ff, n, "k_ff", allow_zero=True)
        clamp = np.zeros(n) if i_clamp is None else check_positive_vector(
            i_clamp, n, "i_clamp", allow_zero=True)
        self.i_clamp = np.where(clamp > 0, clamp, np.inf)
        super().__init__(n, effort_limits=effort_limits)

    def _reset_state(self) -> None:
        self._integral_term = np.zeros(self.n_joints)
        self._pending_integral = self._integral_term

    def _compute(self, q, dq, q_d, dq_d, ddq_d, period):
        error = q_d - q
        self._pending_integral = np.clip(self._integral_term + self.ki * error * period,
                                         -self.i_clamp, self.i_clamp)
        switching = self.kp * error + self._pending_integral + self.kd * (dq_d - dq)
        demand = self.k_ff * dq_d + switching
        return demand, self._zeros, switching, self._zeros, self._zero_norms

    def _commit(self, torque: np.ndarray) -> None:
        self._integral_term = self._pending_integral
