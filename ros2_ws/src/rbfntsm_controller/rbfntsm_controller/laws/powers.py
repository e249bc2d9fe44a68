"""Sign-preserving powers and the nonsingular terminal sliding surface.

Conventions (see docs/control-law.md): the tracking error is ``e = q_d - q``,
``de = dq_d - dq`` and ``gamma = p / q`` with ``1 < gamma < 2``. Every fractional
power is sign-preserving, ``sig(x, a) = sign(x) * |x|**a``: a plain ``x**a`` is
NaN for a negative ``x`` in NumPy. Powers are :func:`.portable.power` (the C library's
``pow``): the same last bit on every machine.
"""

from __future__ import annotations

import numpy as np

from .portable import power


def sig(x: np.ndarray, exponent: float) -> np.ndarray:
    """Return ``sign(x) * |x|**exponent`` element-wise (finite for every real x)."""
    return np.sign(x) * power(np.abs(x), exponent)


def sliding_variable(error: np.ndarray, error_rate: np.ndarray,
                     lambda_: np.ndarray, gamma: float) -> np.ndarray:
    """Nonsingular terminal sliding variable, eq. (2): ``S = e + Lambda^-1 sig(de, gamma)``.

    Args:
        error: position error ``e = q_d - q``, rad, shape (n,).
        error_rate: velocity error ``de = dq_d - dq``, rad/s, shape (n,).
        lambda_: diagonal of Lambda, 1/s**(2-gamma) per joint, shape (n,), positive.
        gamma: ``p / q``, 1 < gamma < 2.

    Returns:
        S, rad, shape (n,).
    """
    return error + sig(error_rate, gamma) / lambda_


def equivalent_term(error_rate: np.ndarray, lambda_: np.ndarray, gamma: float) -> np.ndarray:
    """Equivalent-control acceleration ``gamma^-1 Lambda sig(de, 2 - gamma)``, rad/s^2.

    It follows from ``dS/dt = 0``; eq. (14) of the paper prints ``gamma`` instead of
    ``gamma^-1``, eqs. (4), (7) and (16) have ``gamma^-1``, which is what we use.
    """
    return lambda_ * sig(error_rate, 2.0 - gamma) / gamma
