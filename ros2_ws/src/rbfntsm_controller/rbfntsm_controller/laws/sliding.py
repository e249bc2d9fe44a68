"""Nonsingular terminal sliding-mode laws with time delay estimation.

All three share ``tau = N_hat + Mbar [ddq_d + gamma^-1 Lambda sig(de, 2-gamma) + u]``
and differ in the robust term ``u``:

- :class:`Ntsmc` (eq. 7): ``u = K sign(S)``.
- :class:`SuperTwisting` (eq. 14): ``u = beta sig(S, 1/2) + alpha * integral(sign S)``.
- ``Rbfntsmstw`` (eq. 16, in :mod:`.rbfntsmstw`): the RBF-network estimate of the
  super-twisting term.

With ``e = q_d - q`` these signs give ``S dS/dt = -gamma Lambda^-1 |de|^(gamma-1) S u <= 0``.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from ..parameters import ParameterSpec, PerJoint, SearchRange
from .base import check_gamma, joint_vector
from .portable import power
from .powers import sig
from .specs import LAMBDA, Requirement
from .tde import TimeDelayLaw

K_SW = ParameterSpec("k_sw", "double_array", None, "NTSMC switching gain per joint",
                     unit="rad/s^2", per_joint=PerJoint.EXACT, gt=0,
                     search=SearchRange(0.1, 100.0, log=True))
ALPHA = ParameterSpec("alpha", "double_array", None, "super-twisting integral gain per joint",
                      unit="rad/s^3", per_joint=PerJoint.EXACT, gt=0,
                      search=SearchRange(0.01, 100.0, log=True))
BETA = ParameterSpec("beta", "double_array", None, "super-twisting proportional gain per joint",
                     per_joint=PerJoint.EXACT, gt=0, search=SearchRange(0.01, 100.0, log=True))


class TerminalSlidingLaw(TimeDelayLaw):
    """Common part of the NTSM laws: the surface and the equivalent term.

    Args:
        lambda_: diagonal of Lambda, shape (n,), positive.
        gamma: p / q, 1 < gamma < 2 (paper: 11 / 9).
        mbar, acceleration_filter, effort_limits: see :class:`TimeDelayLaw`.
    """

    requires = frozenset({Requirement.TDE, Requirement.SLIDING_SURFACE})

    def __init__(self, *, lambda_: object, gamma: float, mbar: object,
                 acceleration_filter: float = 0.0, effort_limits: object = None) -> None:
        self.lambda_ = joint_vector(LAMBDA, lambda_)
        self.gamma = check_gamma(gamma)
        self._equivalent_gain = self.lambda_ / self.gamma
        super().__init__(self.lambda_.size, mbar=mbar, acceleration_filter=acceleration_filter,
                         effort_limits=effort_limits)

    def _acceleration_term(self, error, error_rate, period):
        # sliding_variable() and equivalent_term() inlined, sharing sign and |de|:
        # this runs at every control step.
        sign = np.sign(error_rate)
        magnitude = np.abs(error_rate)
        sliding = error + sign * power(magnitude, self.gamma) / self.lambda_
        switching, norms = self._robust_term(sliding, magnitude, period)
        acceleration = (self._equivalent_gain * sign * power(magnitude, 2.0 - self.gamma)
                        + switching)
        return acceleration, sliding, switching, norms

    @abc.abstractmethod
    def _robust_term(self, sliding: np.ndarray, error_rate_magnitude: np.ndarray,
                     period: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (u in rad/s^2, RBF weight norms (n, 2)) from S and |de|."""


class Ntsmc(TerminalSlidingLaw):
    """NTSMC with TDE, eq. (7): ``u = K_sw sign(S)``.

    Args:
        k_sw: switching gain per joint, rad/s^2, shape (n,), positive.
    """

    name = "ntsmc"
    summary = "NTSMC with time delay estimation, eq. (7): u = K sign(S)"
    parameters = (K_SW,)

    def __init__(self, *, k_sw: object, **common: Any) -> None:
        super().__init__(**common)
        self.k_sw = joint_vector(K_SW, k_sw, self.n_joints)

    def _reset_law_state(self) -> None:
        pass

    def _robust_term(self, sliding, error_rate_magnitude, period):
        return self.k_sw * np.sign(sliding), self._zero_norms


class SuperTwisting(TerminalSlidingLaw):
    """Super-twisting NTSM with TDE, eq. (14).

    ``u = beta sig(S, 1/2) + alpha z`` with ``z = integral(sign S) dt``, integrated
    with the real period, the current sample included. The paper gives no values
    for alpha and beta.

    Args:
        alpha: integral gain per joint, rad/s^3, shape (n,), positive.
        beta: proportional gain per joint, shape (n,), positive.
    """

    name = "stw"
    summary = "super-twisting NTSM with time delay estimation, eq. (14)"
    parameters = (ALPHA, BETA)

    def __init__(self, *, alpha: object, beta: object, **common: Any) -> None:
        super().__init__(**common)
        self.alpha = joint_vector(ALPHA, alpha, self.n_joints)
        self.beta = joint_vector(BETA, beta, self.n_joints)

    def _reset_law_state(self) -> None:
        self._sign_integral = np.zeros(self.n_joints)
        self._pending_integral = self._sign_integral

    def _robust_term(self, sliding, error_rate_magnitude, period):
        self._pending_integral = self._sign_integral + np.sign(sliding) * period
        switching = self.beta * sig(sliding, 0.5) + self.alpha * self._pending_integral
        return switching, self._zero_norms

    def _commit_law_state(self) -> None:
        self._sign_integral = self._pending_integral

    def take_memory(self, other: TimeDelayLaw) -> None:
        """As :meth:`TimeDelayLaw.take_memory`, and the sign integral of a law of this kind."""
        super().take_memory(other)
        if isinstance(other, SuperTwisting):
            self._sign_integral = other._sign_integral
