"""RBFNTSMSTW, eq. (16): the super-twisting term estimated by RBF networks.

``u_i = sqrt|S_i| W1_i . h1_i + W2_i . h2_i`` (eq. 15), weights starting at zero and
adapted by eq. (27), integrated each period (explicit Euler, after the output is
computed with the current weights)::

    dW1_i = gamma delta1_i / lambda_i |de_i|^(gamma-1) S_i sqrt|S_i| h1_i
    dW2_i = gamma delta2_i / lambda_i |de_i|^(gamma-1) S_i h2_i

``|de|^(gamma-1)`` needs no division and is zero at ``de = 0``, where adaptation
simply pauses: the paper's fallback to eq. (14) "to avoid a zero division" is not
needed and not implemented. (With zero weights and ``de = 0`` exactly, ``u = 0``:
the law starts learning once the reference or the arm moves.)

Two options practitioners expect, both off by default to match the paper:
``leakage`` (sigma-modification, ``dW -= leakage W``, 1/s) against weight drift
under noise, and ``weight_limit`` (projection of each weight vector onto the ball of
that Euclidean norm).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InputError, ParameterError
from ..parameters import ParameterSpec, PerJoint, SearchRange, check_value
from .base import joint_vector
from .portable import exp_into, matvec, power, power_floats, row_dots
from .rbf import CentreLayout, InputPairing, RbfBank, input_partner
from .sliding import TerminalSlidingLaw
from .tde import TimeDelayLaw

PYTHON_VECTORS_MAX = 4
"""Up to this many joints the fused step's (n,) arithmetic is done in Python floats."""

def _network_specs(network: int) -> tuple[ParameterSpec, ParameterSpec, ParameterSpec]:
    return (
        ParameterSpec(f"nodes{network}", "integer_array", None,
                      f"nodes of RBF network {network} per joint",
                      per_joint=PerJoint.EXACT, ge=1),
        ParameterSpec(f"sigma{network}", "double_array", None,
                      f"Gaussian spread of network {network} per joint",
                      per_joint=PerJoint.EXACT, gt=0, search=SearchRange(0.05, 2.0, log=True)),
        ParameterSpec(f"delta{network}", "double_array", None,
                      f"adaptation gain of network {network} per joint",
                      per_joint=PerJoint.EXACT, gt=0, search=SearchRange(0.01, 1000.0, log=True)),
    )


NODES1, SIGMA1, DELTA1 = _network_specs(1)
NODES2, SIGMA2, DELTA2 = _network_specs(2)
CENTRE_RANGE = ParameterSpec("centre_range", "double_array", (-1.0, 1.0),
                             "[low, high] of the RBF centres", size=2, increasing=True)
CENTRE_LAYOUT = ParameterSpec("centre_layout", "string", "diagonal",
                              "how 2-D centres fill the square: diagonal or grid",
                              one_of=("diagonal", "grid"))
INPUT_PAIRING = ParameterSpec("input_pairing", "string", "wrap",
                              "network input of the last joint: wrap (S_n, S_1) or self (S_n, S_n)",
                              one_of=("wrap", "self"))
LEAKAGE = ParameterSpec("leakage", "double", 0.0, "weight leakage rate (0: off, as the paper)",
                        unit="1/s", ge=0)
WEIGHT_LIMIT = ParameterSpec("weight_limit", "double", 0.0,
                             "bound on each weight vector's norm (0: none, as the paper)", ge=0)


class Rbfntsmstw(TerminalSlidingLaw):
    """Adaptive RBFNN super-twisting NTSM with TDE.

    Args:
        nodes1, nodes2: nodes of network 1 / 2 per joint, shape (n,) (paper: 18, 15 / 25, 25).
        sigma1, sigma2: Gaussian spreads per joint, shape (n,) (paper: 0.2).
        delta1, delta2: adaptation gains per joint, shape (n,) (paper: 40, 0.4 / 15, 2).
        centre_range: (low, high) of the centres (paper: [-1, 1]).
        centre_layout: "diagonal" or "grid", see :func:`.rbf.network_centres`.
        input_pairing: "wrap" (last joint with S_1) or "self" (every joint with itself).
        leakage: sigma-modification rate, 1/s, >= 0 (0: off).
        weight_limit: bound on each weight vector's norm, > 0, or 0 for none.
        lambda_, gamma, mbar, acceleration_filter, effort_limits: see
            :class:`.sliding.TerminalSlidingLaw`.
    """

    name = "rbfntsmstw"
    summary = "adaptive RBF-network super-twisting NTSM with time delay estimation, eq. (16)"
    parameters = (NODES1, NODES2, SIGMA1, SIGMA2, DELTA1, DELTA2, CENTRE_RANGE, CENTRE_LAYOUT,
                  INPUT_PAIRING, LEAKAGE, WEIGHT_LIMIT)

    def __init__(self, *, nodes1: object, nodes2: object, sigma1: object, sigma2: object,
                 delta1: object, delta2: object,
                 centre_range: tuple[float, float] = (-1.0, 1.0),
                 centre_layout: CentreLayout = "diagonal",
                 input_pairing: InputPairing = "wrap",
                 leakage: float = 0.0, weight_limit: float = 0.0,
                 **common: Any) -> None:
        self.bank: RbfBank | None = None
        super().__init__(**common)
        n = self.n_joints
        delta1 = joint_vector(DELTA1, delta1, n)
        delta2 = joint_vector(DELTA2, delta2, n)
        try:
            check_value(LEAKAGE, float(leakage), label="leakage")
            check_value(WEIGHT_LIMIT, float(weight_limit), label="weight_limit")
        except (ParameterError, TypeError, ValueError) as exc:
            raise InputError(str(exc)) from None
        low, high = (float(v) for v in joint_vector(CENTRE_RANGE, centre_range, 2))
        self.bank = RbfBank([int(v) for v in joint_vector(NODES1, nodes1, n)],
                            [int(v) for v in joint_vector(NODES2, nodes2, n)],
                            joint_vector(SIGMA1, sigma1, n), joint_vector(SIGMA2, sigma2, n),
                            (low, high), centre_layout)
        self._partner = input_partner(n, input_pairing)
        self.input_pairing = input_pairing
        self.leakage = float(leakage)
        self.weight_limit = float(weight_limit)
        # gamma delta / lambda per node column (delta1 on network 1, delta2 on network 2)
        self._adaptation_gain = np.where(self.bank.network1, delta1[:, None], delta2[:, None]) \
            * (self.gamma / self.lambda_)[:, None] * self.bank.used
        self._prepare_fused_step()
        self.reset()

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Current weights (W1, W2), shapes (n, max nodes1) and (n, max nodes2), zero-padded."""
        assert self.bank is not None, "built in the constructor"
        size1 = self.bank.size1
        return self._weights[:, :size1].copy(), self._weights[:, size1:].copy()

    def _reset_law_state(self) -> None:
        if self.bank is None:  # called by the base constructor, before the bank exists
            return
        self._weights = np.zeros(self.bank.used.shape)
        self._pending_weights = self._weights

    # -- the control step --------------------------------------------------------------
    #
    # _compute below is the step of TimeDelayLaw._compute + TerminalSlidingLaw.
    # _acceleration_term + _robust_term fused into one function: on arrays of a few
    # elements NumPy's cost is its ~0.4 us per call, not the arithmetic, so the (n,)
    # vector arithmetic is done in Python floats (IEEE double, as NumPy's), the (n, J)
    # network arithmetic in preallocated buffers. Every floating-point operation is the
    # one of the unfused path, in the same order, and the transcendental ones (power,
    # exp) and the reductions (einsum, reduceat) are the same calls (.portable's), so
    # the results are the same to the last bit
    # (tests/test_laws.py::test_rbfntsmstw_fused_step_is_bit_exact compares the two).
    # A subclass that overrides a part of the unfused path gets the unfused path.

    def _prepare_fused_step(self) -> None:
        assert self.bank is not None, "built in the constructor"
        cls = type(self)
        self._fused = (cls._robust_term is Rbfntsmstw._robust_term
                       and cls._acceleration_term is TerminalSlidingLaw._acceleration_term
                       and cls._tde_estimate is TimeDelayLaw._tde_estimate
                       and cls._compute is Rbfntsmstw._compute)
        self._bank = self.bank
        n, width = self.bank.used.shape
        size1 = self.bank.size1
        gamma = self.gamma
        # one power_floats for |de|^gamma, |de|^(gamma - 1), |de|^(2 - gamma)
        self._exponents = np.repeat([gamma, gamma - 1.0, 2.0 - gamma], n).tolist()
        self._lambda_list = self.lambda_.tolist()
        self._equivalent_gain_list = self._equivalent_gain.tolist()
        self._partner_list = self._partner.tolist()
        # the network inputs X = (S, S[P]), sqrt|S| and the adaptation rate, filled by
        # one assignment: rows of `_vector`, seen as (2, n, 1), (n, 1) and (n, 1)
        self._vector = np.empty(4 * n)
        self._inputs = self._vector[:2 * n].reshape(2, n, 1)
        self._sqrt_sliding = self._vector[2 * n:3 * n].reshape(n, 1)
        self._rate = self._vector[3 * n:].reshape(n, 1)
        self._centres = np.ascontiguousarray(np.stack([self.bank.centre_x, self.bank.centre_y]))
        self._distance = np.empty((2, n, width))
        self._distance_x, self._distance_y = self._distance[0], self._distance[1]
        self._shaped = np.empty((n, width))
        self._shaped1 = self._shaped[:, :size1]
        self._scratch = np.empty((n, width))
        self._weight_buffers = (np.empty((n, width)), np.empty((n, width)))
        # the (n,) part: Python floats up to PYTHON_VECTORS_MAX joints, NumPy beyond
        self._python_vectors = n <= PYTHON_VECTORS_MAX
        self._vector_rows = tuple(self._vector[k * n:(k + 1) * n] for k in range(4))
        self._powers = np.empty((3, n))
        self._powers_flat = self._powers.reshape(-1)
        self._error_rate, self._magnitude, self._sign, self._term = (np.empty(n) for _ in range(4))

    def _compute(self, q, dq, q_d, dq_d, ddq_d, period):
        if not self._fused:
            return super()._compute(q, dq, q_d, dq_d, ddq_d, period)
        bank = self._bank
        tde = self._tde_estimate(dq, period)
        # TerminalSlidingLaw._acceleration_term: e = q_d - q, de = dq_d - dq, sign(de),
        # |de|^gamma, |de|^(gamma - 1), |de|^(2 - gamma) (one power_floats), S; and
        # _robust_term's inputs X_i = (S_i, S[P_i]), sqrt|S_i|, the rate |de|^(gamma-1) S L
        # into self._vector
        if self._python_vectors:
            sliding, finish = self._vectors_in_floats(q, dq, q_d, dq_d, period)
        else:
            sliding, finish = self._vectors_in_arrays(q, dq, q_d, dq_d, period)
        # RbfBank.activations: exp((dx * dx + dy * dy) * (-1 / (2 sigma^2)))
        distance, shaped = self._distance, self._shaped
        np.subtract(self._inputs, self._centres, out=distance)
        np.multiply(distance, distance, out=distance)
        np.add(self._distance_x, self._distance_y, out=shaped)
        np.multiply(shaped, bank.minus_inverse_two_sigma_squared, out=shaped)
        exp_into(shaped)
        np.multiply(self._shaped1, self._sqrt_sliding, out=self._shaped1)
        switching = row_dots(self._weights, shaped)
        step = self._scratch
        np.multiply(self._adaptation_gain, self._rate, out=step)
        np.multiply(step, shaped, out=step)
        # a buffer that is not the weights in force (nor another law's, after take_memory)
        weights = self._weight_buffers[self._weights is self._weight_buffers[0]]
        np.add(self._weights, step, out=weights)
        if self.leakage > 0.0:
            weights -= self.leakage * period * self._weights
        np.multiply(weights, weights, out=step)
        norms = np.add.reduceat(step, bank.split, axis=1)
        np.sqrt(norms, out=norms)
        if self.weight_limit > 0.0:
            scale = np.minimum(1.0, self.weight_limit / np.maximum(norms, 1e-300))
            weights = weights * np.where(bank.network1, scale[:, :1], scale[:, 1:])
            norms = norms * scale
        self._pending_weights = weights
        # acceleration = gamma^-1 Lambda sign(de) |de|^(2-gamma) + u; tau = N + Mbar (ddq_d + a)
        demand = tde + matvec(self.mbar, finish(ddq_d, switching))
        return demand, sliding, switching, tde, norms

    def _vectors_in_floats(self, q, dq, q_d, dq_d, period):
        """The (n,) part of the step in Python floats (few joints: no per-call cost)."""
        n = self.n_joints
        error_rate = [b - a for a, b in zip(dq.tolist(), dq_d.tolist(), strict=True)]
        magnitude = [abs(v) for v in error_rate]
        powers = power_floats(magnitude * 3, self._exponents)
        lambda_ = self._lambda_list
        signs = []
        sliding_list = []
        roots = []
        rates = []
        for i, (position, reference) in enumerate(zip(q.tolist(), q_d.tolist(), strict=True)):
            value = error_rate[i]
            sign = 1.0 if value > 0.0 else (-1.0 if value < 0.0 else 0.0)
            signs.append(sign)
            sliding_i = (reference - position) + sign * powers[i] / lambda_[i]
            sliding_list.append(sliding_i)
            roots.append(math.sqrt(abs(sliding_i)))
            rates.append(powers[n + i] * sliding_i * period)
        self._vector[:] = (sliding_list + [sliding_list[j] for j in self._partner_list]
                           + roots + rates)

        def finish(ddq_d, switching):
            gain = self._equivalent_gain_list
            target = ddq_d.tolist()
            for i, u in enumerate(switching.tolist()):
                target[i] += gain[i] * signs[i] * powers[2 * n + i] + u
            return np.array(target)

        return np.array(sliding_list), finish

    def _vectors_in_arrays(self, q, dq, q_d, dq_d, period):
        """The (n,) part of the step in NumPy calls on preallocated arrays (more joints:
        a call's cost does not grow with n, a Python loop's does).
        """
        error_rate = np.subtract(dq_d, dq, out=self._error_rate)
        np.abs(error_rate, out=self._magnitude)
        self._powers_flat[:] = power_floats(self._magnitude.tolist() * 3, self._exponents)
        sign = np.sign(error_rate, out=self._sign)
        sliding, partner, roots, rates = self._vector_rows
        term = self._term
        np.subtract(q_d, q, out=sliding)  # e
        np.multiply(sign, self._powers[0], out=term)
        np.divide(term, self.lambda_, out=term)
        np.add(sliding, term, out=sliding)
        np.take(sliding, self._partner, out=partner)
        np.abs(sliding, out=roots)
        np.sqrt(roots, out=roots)
        np.multiply(self._powers[1], sliding, out=rates)
        np.multiply(rates, period, out=rates)

        def finish(ddq_d, switching):
            np.multiply(self._equivalent_gain, sign, out=term)
            np.multiply(term, self._powers[2], out=term)
            np.add(term, switching, out=term)
            return np.add(ddq_d, term, out=term)

        return sliding.copy(), finish

    def _robust_term(self, sliding, error_rate_magnitude, period):
        shaped = self.bank.activations(sliding, sliding[self._partner])
        # sqrt|S| multiplies network 1's columns (eq. 15 and eq. 27 alike)
        shaped[:, :self.bank.size1] *= np.sqrt(np.abs(sliding))[:, None]
        switching = row_dots(self._weights, shaped)
        rate = power(error_rate_magnitude, self.gamma - 1.0) * sliding * period
        weights = self._weights + self._adaptation_gain * rate[:, None] * shaped
        if self.leakage > 0.0:
            weights -= self.leakage * period * self._weights
        norms = self.bank.split_norms(weights)
        if self.weight_limit > 0.0:
            scale = np.minimum(1.0, self.weight_limit / np.maximum(norms, 1e-300))
            weights = weights * np.where(self.bank.network1, scale[:, :1], scale[:, 1:])
            norms = norms * scale
        self._pending_weights = weights
        return switching, norms

    def _commit_law_state(self) -> None:
        self._weights = self._pending_weights

    def take_memory(self, other: TimeDelayLaw) -> None:
        """As :meth:`TimeDelayLaw.take_memory`, and the RBF weights (same kind and shape)."""
        super().take_memory(other)
        if isinstance(other, Rbfntsmstw) and other._weights.shape == self._weights.shape:
            self._weights = other._weights
