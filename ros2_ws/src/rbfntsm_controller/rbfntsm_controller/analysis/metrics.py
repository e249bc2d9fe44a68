"""Tracking criteria of a run, per joint.

- IAE, eq. (34): ``sum_k |e_k| L_k`` (rad s), the rectangle rule over the real periods.
- IATorque, eq. (35): ``sum_k |tau_k| L_k`` (N m s).
- Total variation of the command: ``sum_k |tau_k - tau_(k-1)|`` (N m), not normalised:
  the paper shows chattering only as plots; this is the number behind them.
- max |e| and final |e| (rad).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TrackingMetrics(NamedTuple):
    """Per-joint criteria, each a list of n floats (JSON-ready)."""

    iae: list[float]
    iatorque: list[float]
    tv: list[float]
    max_abs_error: list[float]
    final_abs_error: list[float]


def tracking_metrics(times: np.ndarray, error: np.ndarray, effort: np.ndarray
                     ) -> TrackingMetrics:
    """Criteria from sampled ``error`` (rad) and ``effort`` (N m), shapes (K, n).

    ``times`` (s, shape (K,)) are the sample instants; sample k's weight is the
    time to the next one (the last sample repeats the previous period).
    """
    times = np.asarray(times, dtype=float)
    error = np.asarray(error, dtype=float)
    effort = np.asarray(effort, dtype=float)
    if error.ndim != 2 or effort.shape != error.shape or times.shape != error.shape[:1]:
        raise ValueError(f"times (K,), error and effort (K, n) expected, got {times.shape}, "
                         f"{error.shape}, {effort.shape}")
    if len(times) == 0:
        zeros = [0.0] * error.shape[1]
        return TrackingMetrics(zeros, zeros, zeros, zeros, zeros)
    if len(times) > 1:
        weights = np.diff(times)
        weights = np.append(weights, weights[-1])
    else:
        weights = np.zeros(1)
    abs_error = np.abs(error)
    return TrackingMetrics(
        iae=(abs_error * weights[:, None]).sum(axis=0).tolist(),
        iatorque=(np.abs(effort) * weights[:, None]).sum(axis=0).tolist(),
        tv=np.abs(np.diff(effort, axis=0)).sum(axis=0).tolist(),
        max_abs_error=abs_error.max(axis=0).tolist(),
        final_abs_error=abs_error[-1].tolist(),
    )
