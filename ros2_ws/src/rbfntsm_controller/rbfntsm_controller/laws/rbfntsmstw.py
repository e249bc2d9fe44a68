"""RBFNTSMSTW, eq. (16): the super-twisting term estimated by RBF networks.

``u_i = sqrt|S_i| W1_i . h1_i + W2_i . h2_i`` (eq. 15), weights starting at zero and
adapted by eq. (27), integrated each period (explicit Euler, after the output is
computed with the current weights)::

    dW1_i = gamma delta1_i / lambda_i |de_i|^(gamma-1) S_i sqrt|S_i| h1_i
    dW2_i = gamma delta2_i / lambda_i |de_i|^(gamma-1) S_i h2_i

``|de|^(gamma-1)`` needs no division and is zero at ``de = 0``, where adaptation
simply pauses: the paper's fallback to eq. (14) "to avoid a zero division" is not
needed and not implemented.

Two options practitioners expect, both off by default to match the paper:
``leakage`` (sigma-modification, ``dW -= leakage W``, 1/s) against weight drift
under noise, and ``weight_limit`` (projection of each weight vector onto the ball of
that Euclidean norm).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import check_positive_vector
from .rbf import CentreLayout, InputPairing, RbfBank, network_inputs
from .sliding import TerminalSlidingLaw
from .tde import TimeDelayLaw


class Rbfntsmstw(TerminalSlidingLaw):
    """Adaptive RBFNN super-twisting NTSM with TDE.

    Args:
        nodes1, nodes2: nodes of network 1 / 2 per joint, shape (n,) (paper: 18, 15 / 25, 25).
        sigma1, sigma2: Gaussian spreads per joint, shape (n,) (paper: 0.2).
        delta1, delta2: adaptation gains per joint, shape (n,) (paper: 40, 0.4 / 15, 2).
        centre_range: (low, high) of the centres (paper: [-1, 1]).
        centre_layout: "diagonal" or "grid", see :func:`.rbf.network_centres`.
        input_pairing: "wrap" (last joint with S_1) or "self".
        leakage: sigma-modification rate, 1/s, >= 0 (0: off).
        weight_limit: bound on each weight vector's norm, > 0, or 0 for none.
        lambda_, gamma, mbar, acceleration_filter, effort_limits: see
            :class:`.sliding.TerminalSlidingLaw`.
    """

    name = "rbfntsmstw"

    def __init__(self, *, nodes1: object, nodes2: object, sigma1: object, sigma2: object,
                 delta1: object, delta2: object,
                 centre_range: tuple[float, float] = (-1.0, 1.0),
                 centre_layout: CentreLayout = "diagonal",
                 input_pairing: InputPairing = "wrap",
                 leakage: float = 0.0, weight_limit: float = 0.0,
                 **common: object) -> None:
        self._ready = False
        super().__init__(**common)
        n = self.n_joints
        self.delta1 = check_positive_vector(delta1, n, "delta1")
        self.delta2 = check_positive_vector(delta2, n, "delta2")
        for name, value in (("nodes1", nodes1), ("nodes2", nodes2)):
            check_positive_vector(value, n, name)
        if input_pairing not in ("wrap", "self"):
            raise InputError(f"input_pairing must be 'wrap' or 'self', got {input_pairing!r}")
        if not (np.isfinite(leakage) and leakage >= 0):
            raise InputError(f"leakage must be >= 0 1/s, got {leakage}")
        if not (np.isfinite(weight_limit) and weight_limit >= 0):
            raise InputError(f"weight_limit must be >= 0 (0: none), got {weight_limit}")
        low, high = (float(v) for v in centre_range)
        self.net1 = RbfBank(nodes1, check_positive_vector(sigma1, n, "sigma1"),
                            (low, high), centre_layout)
        self.net2 = RbfBank(nodes2, check_positive_vector(sigma2, n, "sigma2"),
                            (low, high), centre_layout)
        self.input_pairing = input_pairing
        self.leakage = float(leakage)
        self.weight_limit = float(weight_limit)
        self._adaptation_scale = self.gamma / self.lambda_
        self._ready = True
        self.reset()

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Current weights (W1, W2), shapes (n, nodes1 max) and (n, nodes2 max), zero-padded."""
        return self._weights1.copy(), self._weights2.copy()

    def _reset_law_state(self) -> None:
        if not self._ready:
            return
        self._weights1 = np.zeros(self.net1.mask.shape)
        self._weights2 = np.zeros(self.net2.mask.shape)
        self._pending = (self._weights1, self._weights2)

    def _robust_term(self, sliding, error_rate, period):
        inputs = network_inputs(sliding, self.input_pairing)
        h1 = self.net1.activations(inputs)
        h2 = self.net2.activations(inputs)
        root = np.sqrt(np.abs(sliding))
        switching = root * (self._weights1 * h1).sum(axis=1) + (self._weights2 * h2).sum(axis=1)

        rate = (self._adaptation_scale * np.abs(error_rate) ** (self.gamma - 1.0) * sliding
                * period)[:, None]
        weights1 = self._weights1 + (self.delta1[:, None] * rate) * root[:, None] * h1
        weights2 = self._weights2 + (self.delta2[:, None] * rate) * h2
        if self.leakage > 0.0:
            weights1 -= self.leakage * period * self._weights1
            weights2 -= self.leakage * period * self._weights2
        norms = np.column_stack((np.linalg.norm(weights1, axis=1),
                                 np.linalg.norm(weights2, axis=1)))
        if self.weight_limit > 0.0:
            scale = np.minimum(1.0, self.weight_limit / np.maximum(norms, 1e-300))
            weights1 = weights1 * scale[:, :1]
            weights2 = weights2 * scale[:, 1:]
            norms = norms * scale
        self._pending = (weights1, weights2)
        return switching, norms

    def _commit_law_state(self) -> None:
        self._weights1, self._weights2 = self._pending

    def take_memory(self, other: TimeDelayLaw) -> None:
        super().take_memory(other)
        if (isinstance(other, Rbfntsmstw) and other._weights1.shape == self._weights1.shape
                and other._weights2.shape == self._weights2.shape):
            self._weights1, self._weights2 = other._weights1, other._weights2
