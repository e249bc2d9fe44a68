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
from ..parameters import ParameterSpec, PerJoint, SearchRange
from .base import ControlLaw, joint_vector
from .portable import matvec
from .specs import Requirement
from .tde import TimeDelayLaw


def _stiffness(what: str) -> ParameterSpec:
    return ParameterSpec("kp", "double_array", None, f"{what} stiffness per joint",
                         unit="1/s^2", per_joint=PerJoint.EXACT, gt=0,
                         search=SearchRange(1.0, 1e4, log=True))


def _damping(what: str) -> ParameterSpec:
    return ParameterSpec("kd", "double_array", None, f"{what} damping per joint",
                         unit="1/s", per_joint=PerJoint.EXACT, gt=0,
                         search=SearchRange(0.1, 500.0, log=True))


TDC_KP, TDC_KD = _stiffness("TDC"), _damping("TDC")
CTC_KP, CTC_KD = _stiffness("computed-torque"), _damping("computed-torque")
PID_KP = ParameterSpec("kp", "double_array", None, "effort PID proportional gain",
                       unit="N m/rad", per_joint=PerJoint.EXACT, gt=0,
                       search=SearchRange(1.0, 1e5, log=True))
PID_KI = ParameterSpec("ki", "double_array", None, "effort PID integral gain",
                       unit="N m/(rad s)", per_joint=PerJoint.EXACT, ge=0,
                       search=SearchRange(0.0, 1e4))
PID_KD = ParameterSpec("kd", "double_array", None, "effort PID derivative gain",
                       unit="N m s/rad", per_joint=PerJoint.EXACT, ge=0,
                       search=SearchRange(0.0, 500.0))
PID_K_FF = ParameterSpec("k_ff", "double_array", None, "effort PID velocity feed-forward",
                         unit="N m s/rad", per_joint=PerJoint.EXACT, ge=0)
PID_I_CLAMP = ParameterSpec("i_clamp", "double_array", (),
                            "bound on the PID integral term (empty, or 0 for a joint: none)",
                            unit="N m", per_joint=PerJoint.OPTIONAL, ge=0)


class TimeDelayPd(TimeDelayLaw):
    """Time-delay control with PD (TDC).

    Args:
        kp: stiffness per joint, 1/s^2, shape (n,), positive.
        kd: damping per joint, 1/s, shape (n,), positive.
        mbar, acceleration_filter, effort_limits: see :class:`.tde.TimeDelayLaw`.
    """

    name = "tdc"
    summary = "time-delay control with PD (model-free baseline)"
    parameters = (TDC_KP, TDC_KD)

    def __init__(self, *, kp: object, kd: object, mbar: object,
                 acceleration_filter: float = 0.0, effort_limits: object = None) -> None:
        self.kp = joint_vector(TDC_KP, kp)
        self.kd = joint_vector(TDC_KD, kd, self.kp.size)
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
    summary = "computed torque with the exact model (a reference point, offline only)"
    parameters = (CTC_KP, CTC_KD)
    requires = frozenset({Requirement.MODEL})

    def __init__(self, *, model: DynamicsModel, kp: object, kd: object,
                 effort_limits: object = None) -> None:
        if not (hasattr(model, "mass_matrix") and hasattr(model, "nonlinear_effects")):
            raise InputError("computed torque needs a model with mass_matrix(q) and "
                             "nonlinear_effects(q, dq)")
        self.model = model
        self.kp = joint_vector(CTC_KP, kp)
        self.kd = joint_vector(CTC_KD, kd, self.kp.size)
        super().__init__(self.kp.size, effort_limits=effort_limits)

    def _reset_state(self) -> None:
        pass

    def _compute(self, q, dq, q_d, dq_d, ddq_d, period):
        switching = self.kd * (dq_d - dq) + self.kp * (q_d - q)
        demand = (matvec(self.model.mass_matrix(q), ddq_d + switching)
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
    summary = "joint_trajectory_controller's effort PID (what ros2_control users have)"
    parameters = (PID_KP, PID_KI, PID_KD, PID_K_FF, PID_I_CLAMP)

    def __init__(self, *, kp: object, ki: object, kd: object, k_ff: object,
                 i_clamp: object = None, effort_limits: object = None) -> None:
        self.kp = joint_vector(PID_KP, kp)
        n = self.kp.size
        self.ki = joint_vector(PID_KI, ki, n)
        self.kd = joint_vector(PID_KD, kd, n)
        self.k_ff = joint_vector(PID_K_FF, k_ff, n)
        clamp = joint_vector(PID_I_CLAMP, () if i_clamp is None else i_clamp, n)
        if clamp.size == 0:
            clamp = np.zeros(n)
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
