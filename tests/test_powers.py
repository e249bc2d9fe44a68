"""The sign conventions and powers a wrong sign or exponent would break."""

import math

import numpy as np
import pytest

from rbfntsm_controller.laws import equivalent_term, sig, sliding_variable

GAMMA = 11 / 9


@pytest.mark.parametrize("x, exponent, expected", [
    (-8.0, 1 / 3, -2.0),
    (8.0, 1 / 3, 2.0),
    (-4.0, 0.5, -2.0),
    (0.0, GAMMA, 0.0),
    (-2.0, GAMMA, -(2.0 ** GAMMA)),
])
def test_sig_preserves_the_sign_and_is_finite_for_negative_bases(x, exponent, expected):
    assert sig(np.array([x]), exponent)[0] == pytest.approx(expected)


def test_sig_is_odd():
    x = np.linspace(-3, 3, 61)
    np.testing.assert_allclose(sig(-x, 0.7), -sig(x, 0.7))
    assert np.isfinite(sig(x, 2 - GAMMA)).all()


def test_sliding_variable_is_e_plus_lambda_inverse_sig_de():
    error = np.array([0.1, -0.2])
    error_rate = np.array([-0.3, 0.5])
    lambda_ = np.array([1.1, 2.0])
    expected = error + np.sign(error_rate) * np.abs(error_rate) ** GAMMA / lambda_
    np.testing.assert_allclose(sliding_variable(error, error_rate, lambda_, GAMMA), expected)
    # by hand for joint 1: 0.1 + (-(0.3 ** (11/9))) / 1.1
    assert sliding_variable(error, error_rate, lambda_, GAMMA)[0] == pytest.approx(
        0.1 - 0.3 ** (11 / 9) / 1.1)


def test_equivalent_term_uses_gamma_inverse_and_two_minus_gamma():
    error_rate = np.array([-0.3, 0.5])
    lambda_ = np.array([1.1, 2.0])
    term = equivalent_term(error_rate, lambda_, GAMMA)
    assert term[0] == pytest.approx(-(1.1 / GAMMA) * 0.3 ** (2 - GAMMA))
    assert term[1] == pytest.approx((2.0 / GAMMA) * 0.5 ** (2 - GAMMA))


def test_equivalent_term_makes_the_surface_stationary():
    """Along de with dde = -equivalent_term, dS/dt = de + gamma/lambda |de|^(gamma-1) dde = 0."""
    lambda_ = np.array([1.1, 2.0])
    for error_rate in (np.array([0.3, -0.7]), np.array([-1.5, 2.0])):
        dde = -equivalent_term(error_rate, lambda_, GAMMA)
        dS = error_rate + GAMMA / lambda_ * np.abs(error_rate) ** (GAMMA - 1) * dde
        np.testing.assert_allclose(dS, 0.0, atol=1e-12)
    assert math.isclose(GAMMA, 11 / 9)
