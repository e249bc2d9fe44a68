"""Gaussian RBF networks, one pair per joint, evaluated for all joints at once.

Joint i's networks take ``X_i = (S_i, S_{i+1})`` (eq. 19); the paper is silent on
the last joint, which here pairs with ``S_1`` (``input_pairing="wrap"``) or with
itself (``"self"``). A node is ``h = exp(-||X - c||^2 / (2 sigma^2))`` with the
squared distance of eq. (19). Networks of different sizes are padded to the
largest and masked, so one NumPy expression serves every joint.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..errors import InputError

CentreLayout = Literal["diagonal", "grid"]
InputPairing = Literal["wrap", "self"]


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
        grid = np.array([(x, y) for y in ys for x in xs])
        return grid[:nodes]
    raise InputError(f"centre layout must be 'diagonal' or 'grid', got {layout!r}")


class RbfBank:
    """The n networks of one kind (all "net 1" or all "net 2"), padded and masked.

    Args:
        nodes: nodes per joint, shape (n,) of positive ints.
        sigma: spread per joint, shape (n,), positive.
        centre_range: (low, high) of the centres.
        layout: how the 2-D centres fill the square.
    """

    def __init__(self, nodes: object, sigma: np.ndarray, centre_range: tuple[float, float],
                 layout: CentreLayout) -> None:
        counts = [int(c) for c in np.asarray(nodes).ravel()]
        if any(c != n or c < 1 for c, n in zip(counts, np.asarray(nodes, float).ravel())):
            raise InputError(f"node counts must be positive integers, got {nodes}")
        size = max(counts)
        self.centres = np.zeros((len(counts), size, 2))
        self.mask = np.zeros((len(counts), size))
        for joint, count in enumerate(counts):
            self.centres[joint, :count] = network_centres(count, *centre_range, layout)
            self.mask[joint, :count] = 1.0
        self.inverse_two_sigma_squared = (1.0 / (2.0 * np.asarray(sigma) ** 2))[:, None]

    def activations(self, inputs: np.ndarray) -> np.ndarray:
        """Gaussian activations h, shape (n, size), zero on padding; inputs (n, 2)."""
        offset = inputs[:, None, :] - self.centres
        squared = offset[..., 0] ** 2 + offset[..., 1] ** 2
        return np.exp(-squared * self.inverse_two_sigma_squared) * self.mask


def network_inputs(sliding: np.ndarray, pairing: InputPairing) -> np.ndarray:
    """``X_i = (S_i, S_{i+1})``, the last joint paired per ``pairing``; shape (n, 2)."""
    partner = np.roll(sliding, -1)
    if pairing == "self":
        partner[-1] = sliding[-1]
    return np.column_stack((sliding, partner))
