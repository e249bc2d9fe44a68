"""Gaussian RBF networks, a pair per joint, evaluated for all joints at once.

Joint i's networks take ``X_i = (S_i, S_{i+1})`` (eq. 19); the paper is silent on
the last joint, which here pairs with ``S_1`` (``input_pairing="wrap"``) or with
itself (``"self"``, which also decouples the joints). A node is
``h = exp(-||X - c||^2 / (2 sigma^2))`` with the squared distance of eq. (19).

For speed, network 1 and network 2 of every joint are one (n, J1 + J2) array of
nodes: columns ``[0, J1)`` are network 1, ``[J1, J1 + J2)`` network 2, where J1 and
J2 are the largest sizes over the joints. A joint with fewer nodes has its unused
columns' centres far away, so their activation underflows to exactly 0.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..errors import InputError
from .portable import exp_into

CentreLayout = Literal["diagonal", "grid"]
InputPairing = Literal["wrap", "self"]

_UNUSED_CENTRE = 1e6
"""Where unused nodes sit: exp(-(1e6)^2 / ...) is exactly 0.0 in float64."""


def network_centres(nodes: int, low: float, high: float, layout: CentreLayout) -> np.ndarray:
    """Centres of one network's nodes in the square [low, high]^2, shape (nodes, 2).

    ``diagonal``: ``c_j = (t_j, t_j)`` with t evenly spaced in [low, high].
    ``grid``: the first ``nodes`` points, row by row, of a near-square grid
    (``ceil(sqrt(nodes))`` columns) spanning the square.
    """
    if nodes < 1:
        raise InputError(f"a network needs at least one node, got {nodes}")
    if not low < high:
        raise InputError(f"centre range must have low < high, got [{low}, {high}]")
    if layout == "diagonal":
        t = np.linspace(low, high, nodes)
        return np.column_stack((t, t))
    if layout == "grid":
        columns = int(np.ceil(np.sqrt(nodes)))
        rows = int(np.ceil(nodes / columns))
        xs = np.linspace(low, high, columns)
        ys = np.linspace(low, high, rows) if rows > 1 else np.array([(low + high) / 2])
        return np.array([(x, y) for y in ys for x in xs])[:nodes]
    raise InputError(f"centre layout must be 'diagonal' or 'grid', got {layout!r}")


class RbfBank:
    """The 2n networks of a law: centres, spreads, and the column layout.

    Args:
        nodes1, nodes2: nodes of network 1 / 2 per joint.
        sigma1, sigma2: spreads per joint, shape (n,), positive.
        centre_range: (low, high) of the centres.
        layout: how the 2-D centres fill the square.
    """

    def __init__(self, nodes1: list[int], nodes2: list[int], sigma1: np.ndarray,
                 sigma2: np.ndarray, centre_range: tuple[float, float],
                 layout: CentreLayout) -> None:
        n = len(nodes1)
        self.size1, self.size2 = max(nodes1), max(nodes2)
        width = self.size1 + self.size2
        self.centres = np.full((n, width, 2), _UNUSED_CENTRE)
        self.minus_inverse_two_sigma_squared = np.empty((n, width))
        self.used = np.zeros((n, width), dtype=bool)
        for joint in range(n):
            self.centres[joint, :nodes1[joint]] = network_centres(nodes1[joint], *centre_range,
                                                                  layout)
            self.centres[joint, self.size1:self.size1 + nodes2[joint]] = network_centres(
                nodes2[joint], *centre_range, layout)
            self.used[joint, :nodes1[joint]] = True
            self.used[joint, self.size1:self.size1 + nodes2[joint]] = True
        self.minus_inverse_two_sigma_squared[:, :self.size1] = (-0.5 / sigma1 ** 2)[:, None]
        self.minus_inverse_two_sigma_squared[:, self.size1:] = (-0.5 / sigma2 ** 2)[:, None]
        # x and y apart: two (n, J) subtractions beat one (n, J, 2) and a reduction
        self.centre_x = np.ascontiguousarray(self.centres[..., 0])
        self.centre_y = np.ascontiguousarray(self.centres[..., 1])
        self.network1 = np.zeros(width, dtype=bool)
        self.network1[:self.size1] = True
        self.split = np.array([0, self.size1])

    def activations(self, first: np.ndarray, second: np.ndarray) -> np.ndarray:
        """Gaussian activations of every node, shape (n, J1 + J2), for the inputs
        ``X_i = (first_i, second_i)`` (each of shape (n,)).
        """
        dx = first[:, None] - self.centre_x
        dy = second[:, None] - self.centre_y
        return exp_into((dx * dx + dy * dy) * self.minus_inverse_two_sigma_squared)

    def split_norms(self, weights: np.ndarray) -> np.ndarray:
        """Euclidean norm of each network's weights, shape (n, 2)."""
        return np.sqrt(np.add.reduceat(weights * weights, self.split, axis=1))


def input_partner(n_joints: int, pairing: InputPairing) -> np.ndarray:
    """Index array P with ``X_i = (S_i, S[P_i])``: ``i + 1``, the last joint per pairing."""
    if pairing not in ("wrap", "self"):
        raise InputError(f"input_pairing must be 'wrap' or 'self', got {pairing!r}")
    partner = np.roll(np.arange(n_joints), -1)
    if pairing == "self":
        partner[-1] = n_joints - 1
    return partner
