"""RBFNTSMSTW+: the paper's law made to work on references nobody tuned it to.

The faithful law (:mod:`.rbfntsmstw`) wins on eq. (33) and loses elsewhere
(docs/control-law.md, "Beyond the paper's reference"): its weights start at zero, so
its robust term is ~0 until they have learnt, and meanwhile ``S`` stays where the
start put it (``dS/dt = -gamma Lambda^-1 |de|^(gamma-1) (u - residual)``: with
``u = 0``, ``S`` is constant and ``e`` settles at ``S(0)``); its Gaussian nodes sit
on the diagonal ``S_i = S_(i+1)`` of ``[-1, 1]^2``, so an input elsewhere activates
almost none of them; joint 2's adaptation gains are ~100x smaller than joint 1's;
and at rest with a position error (``de = 0``) it neither acts nor learns. This law
keeps the surface, the equivalent term, TDE, eq. (15)'s networks and eq. (27)'s
gradient adaptation, and changes the rest. With ``S_b = sat(S, input_scale)``
(``S`` clipped to +-``input_scale``), per joint i::

    u_i = (Lambda_i / gamma) (beta sig(S_b,i, 1/2) + sqrt|S_b,i| W1_i.h_i + W2_i.h_i)
    h_i = normalised Gaussians of X_i = (S_b,i, S_b,p(i)) / input_scale on a grid
    dW1_i = delta1 |de_i|^(gamma-1) <S_b,i sqrt|S_b,i| h_i> - leakage W1_i
    dW2_i = delta2 |de_i|^(gamma-1) <S_b,i h_i> - leakage W2_i

- **a super-twisting term under the networks**, eq. (14)'s proportional term with a
  fixed gain ``beta`` (``stw_gain``): the robust term works from the first sample, and
  an arm at rest with a position error starts moving; the networks start at zero, as
  the paper's, and learn what it leaves;
- **inputs scaled to the centres' range** and saturated on the square ``[-1, 1]^2``;
  ``p(i) = i + 1``, the last joint wrapping to the first (``input_pairing``);
- **centres on a grid** covering the square (``grid`` x ``grid`` nodes per network),
  wherever ``(S_i, S_p(i))`` goes, and **normalised activations** ``h / sum(h)``: a
  partition of unity, so the networks' output never collapses;
- **output in units of dS/dt**: the factor ``Lambda_i / gamma`` makes
  ``dS_i/dt = -|de_i|^(gamma-1) (beta sig(S_b, 1/2) + W.h - ...)`` the same for every
  joint, so one set of gains fits them all (eq. 27's ``gamma delta / lambda_i`` is
  absorbed: per-joint adaptation without per-joint gains);
- **the networks see S saturated** (nodes, ``sqrt|S|`` and gradient alike): the
  robust term is bounded, as NTSMC's ``K sign S``, and a large start error cannot
  throw the weights far in one step;
- **the gradient averaged over the last two samples** (``<...>`` above): a TDE with
  a thin margin makes ``S`` alternate from one sample to the next, and learning that
  chatter feeds it;
- **leakage** (sigma-modification, 1/s) and an optional bound on each weight vector's
  norm, against drift under noise.

Every gain is a scalar shared by all joints, with defaults chosen on the tuning
families of the reference battery (docs/battery.md, benchmarks/tune_battery.py); the
faithful law is untouched.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError, ParameterError
from ..parameters import ParameterSpec, SearchRange, check_value
from .portable import exp_into, power, row_dots
from .rbf import InputPairing, input_partner
from .sliding import TerminalSlidingLaw
from .tde import TimeDelayLaw

GRID = ParameterSpec("grid", "integer", 5,
                     "centres per axis: each network has grid x grid nodes on [-1, 1]^2", ge=2)
SIGMA = ParameterSpec("sigma", "double", 1.0,
                      "Gaussian spread of the nodes, in units of the scaled input", gt=0,
                      search=SearchRange(0.1, 2.0, log=True))
INPUT_SCALE = ParameterSpec("input_scale", "double", 0.3,
                            "|S| mapped to the edge of the centres' square (larger saturates)",
                            unit="rad", gt=0, search=SearchRange(0.001, 1.0, log=True))
STW_GAIN = ParameterSpec("stw_gain", "double", 20.0,
                         "gain beta of the super-twisting term beta sig(S, 1/2) the networks "
                         "add to (0: the networks alone, as the paper)", unit="rad^(1/2)/s",
                         ge=0, search=SearchRange(1.0, 200.0, log=True))
DELTA1 = ParameterSpec("delta1", "double", 10000.0, "adaptation gain of network 1", ge=0,
                       search=SearchRange(1.0, 1e6, log=True))
DELTA2 = ParameterSpec("delta2", "double", 10000.0, "adaptation gain of network 2", ge=0,
                       search=SearchRange(1.0, 1e6, log=True))
LEAKAGE = ParameterSpec("leakage", "double", 1.0,
                        "rate at which the weights relax towards zero (sigma-modification)",
                        unit="1/s", ge=0)
WEIGHT_LIMIT = ParameterSpec("weight_limit", "double", 0.0,
                             "bound on each weight vector's norm (0: none)", ge=0)
PAIRING = ParameterSpec("input_pairing", "string", "wrap",
                        "network input of the last joint: wrap (S_n, S_1) or self (S_n, S_n)",
                        one_of=("wrap", "self"))


def grid_centres(per_axis: int) -> tuple[np.ndarray, np.ndarray]:
    """X and y of a ``per_axis`` x ``per_axis`` grid on [-1, 1]^2, row by row, (J,) each."""
    axis = np.linspace(-1.0, 1.0, per_axis)
    x, y = np.meshgrid(axis, axis, indexing="xy")
    return x.ravel(), y.ravel()


def normalised_activations(x: np.ndarray, y: np.ndarray, centre_x: np.ndarray,
                           centre_y: np.ndarray, sigma: float) -> np.ndarray:
    """``h_j / sum_k h_k`` with ``h_j = exp(-||X - c_j||^2 / (2 sigma^2))`` for the
    inputs ``X_i = (x_i, y_i)`` (each (n,)): shape (n, J), every row sums to 1. The
    largest exponent is subtracted first, so no input underflows to 0 / 0.
    """
    dx = x[:, None] - centre_x
    dy = y[:, None] - centre_y
    exponent = (dx * dx + dy * dy) * (-0.5 / (sigma * sigma))
    h = exp_into(exponent - exponent.max(axis=1, keepdims=True))
    return h / h.sum(axis=1, keepdims=True)


class RbfntsmstwPlus(TerminalSlidingLaw):
    """RBFNTSMSTW with scaled inputs, grid centres, normalised nodes, a fixed
    super-twisting term under the networks and leakage (module docstring).

    Args:
        grid: centres per axis (>= 2); each network has ``grid**2`` nodes.
        sigma: node spread in units of the scaled input, > 0.
        input_scale: rad, > 0: ``|S|`` at the edge of the centres' square.
        stw_gain: gain beta of the fixed super-twisting term, >= 0 (0: none).
        delta1, delta2: adaptation gains, >= 0 (0: that network does not learn).
        leakage: 1/s, >= 0.
        weight_limit: bound on each weight vector's norm, >= 0 (0: none).
        input_pairing: "wrap" or "self", as :class:`.rbfntsmstw.Rbfntsmstw`.
        lambda_, gamma, mbar, acceleration_filter, effort_limits: see
            :class:`.sliding.TerminalSlidingLaw`.
    """

    name = "rbfntsmstw_plus"
    summary = ("RBFNTSMSTW with scaled inputs, grid centres, normalised nodes, a "
               "super-twisting term under the networks and leakage (starts from rest, "
               "any reference)")
    parameters = (GRID, SIGMA, INPUT_SCALE, STW_GAIN, DELTA1, DELTA2, LEAKAGE, WEIGHT_LIMIT,
                  PAIRING)

    def __init__(self, *, grid: int = GRID.default, sigma: float = SIGMA.default,
                 input_scale: float = INPUT_SCALE.default,
                 stw_gain: float = STW_GAIN.default, delta1: float = DELTA1.default,
                 delta2: float = DELTA2.default, leakage: float = LEAKAGE.default,
                 weight_limit: float = WEIGHT_LIMIT.default,
                 input_pairing: InputPairing = PAIRING.default, **common: Any) -> None:
        self.centre_x: np.ndarray | None = None
        super().__init__(**common)
        values = {}
        for spec, value in ((SIGMA, sigma), (INPUT_SCALE, input_scale),
                            (STW_GAIN, stw_gain), (DELTA1, delta1), (DELTA2, delta2),
                            (LEAKAGE, leakage), (WEIGHT_LIMIT, weight_limit)):
            try:
                values[spec.name] = float(value)
                check_value(spec, values[spec.name], label=spec.name)
            except (ParameterError, TypeError, ValueError) as exc:
                raise InputError(str(exc)) from None
        least = GRID.ge if GRID.ge is not None else 1
        if isinstance(grid, bool) or int(grid) != grid or grid < least:
            raise InputError(f"grid must be an integer >= {least:g}, got {grid!r}")
        self.grid = int(grid)
        self.sigma = values["sigma"]
        self.input_scale = values["input_scale"]
        self.stw_gain = values["stw_gain"]
        self.leakage = values["leakage"]
        self.weight_limit = values["weight_limit"]
        self.input_pairing = input_pairing
        self._partner = input_partner(self.n_joints, input_pairing)
        self.centre_x, self.centre_y = grid_centres(self.grid)
        nodes = self.centre_x.size
        self._output_gain = self.lambda_ / self.gamma
        self._adaptation_gain = np.concatenate((np.full(nodes, values["delta1"]),
                                                np.full(nodes, values["delta2"])))
        self.reset()

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Current weights (W1, W2), each of shape (n, grid**2)."""
        assert self.centre_x is not None
        nodes = self.centre_x.size
        return self._weights[:, :nodes].copy(), self._weights[:, nodes:].copy()

    def _reset_law_state(self) -> None:
        if self.centre_x is None:  # the base constructor, before the networks exist
            return
        self._weights = np.zeros((self.n_joints, 2 * self.centre_x.size))
        self._pending_weights = self._weights
        self._last_gradient: tuple[np.ndarray, np.ndarray] | None = None
        self._pending_gradient = self._last_gradient

    def _robust_term(self, sliding, error_rate_magnitude, period):
        # The networks see S saturated at the input scale: their nodes (scaled input),
        # eq. (15)'s sqrt|S| and eq. (27)'s gradient alike, so the robust term is
        # bounded (as NTSMC's K sign S) and a large error cannot throw the weights far.
        scaled = np.clip(sliding / self.input_scale, -1.0, 1.0)
        bounded = scaled * self.input_scale
        h = normalised_activations(scaled, scaled[self._partner], self.centre_x,
                                   self.centre_y, self.sigma)
        root = np.sqrt(np.abs(bounded))
        regressor = np.concatenate((h * root[:, None], h), axis=1)
        switching = self._output_gain * (self.stw_gain * np.sign(bounded) * root
                                         + row_dots(self._weights, regressor))
        # The gradient averaged over this sample and the last: a TDE with a thin margin
        # makes S alternate from one sample to the next, which the weights must not learn.
        if self._last_gradient is None:
            signal, gradient = bounded, regressor
        else:
            signal = 0.5 * (bounded + self._last_gradient[0])
            gradient = 0.5 * (regressor + self._last_gradient[1])
        self._pending_gradient = (bounded, regressor)
        rate = power(error_rate_magnitude, self.gamma - 1.0) * signal * period
        weights = self._weights + self._adaptation_gain * rate[:, None] * gradient
        if self.leakage > 0.0:
            weights -= self.leakage * period * self._weights
        nodes = self.centre_x.size
        norms = np.column_stack((np.linalg.norm(weights[:, :nodes], axis=1),
                                 np.linalg.norm(weights[:, nodes:], axis=1)))
        if self.weight_limit > 0.0:
            scale = np.minimum(1.0, self.weight_limit / np.maximum(norms, 1e-300))
            weights = weights * np.repeat(scale, nodes, axis=1)
            norms = norms * scale
        self._pending_weights = weights
        return switching, norms

    def _commit_law_state(self) -> None:
        self._weights = self._pending_weights
        self._last_gradient = self._pending_gradient

    def take_memory(self, other: TimeDelayLaw) -> None:
        """Continue from ``other``'s TDE memory, and its weights when it is this law."""
        super().take_memory(other)
        if isinstance(other, RbfntsmstwPlus) and other._weights.shape == self._weights.shape:
            self._weights = other._weights
            self._last_gradient = other._last_gradient
