"""The layout of ``~/controller_state``, a ``std_msgs/Float64MultiArray``.

control_msgs has no pip wheel, so the controller publishes its internals as a
row-major (field x joint) matrix: ``data[f * n + j]`` is field ``f`` of joint ``j``
(``joints`` order). ``layout.dim[0]`` is labelled ``field`` (size F),
``layout.dim[1]`` ``joint`` (size n). The fields, in order, are :data:`FIELDS`.
"""

from __future__ import annotations

import numpy as np

from .core import CoreOutput

FIELDS = (
    "reference_position",      # q_d, rad
    "reference_velocity",      # dq_d, rad/s
    "reference_acceleration",  # ddq_d, rad/s^2
    "error",                   # e = q_d - q, rad
    "effort",                  # commanded torque, N m
    "torque_demand",           # before effort limits, N m
    "saturated",               # 1.0 where clamped to the effort limit
    "sliding_variable",        # S, rad
    "switching_term",          # u, rad/s^2
    "tde_estimate",            # tau_prev - Mbar ddq_prev, N m
    "rbf_weight_norm1",        # |W1_i|
    "rbf_weight_norm2",        # |W2_i|
    "period",                  # L used for this step, s (same for every joint)
    "stamp",                   # the joint state's stamp, s (same for every joint)
)


def pack(output: CoreOutput) -> np.ndarray:
    """CoreOutput -> flat data array of length ``len(FIELDS) * n``."""
    record = output.record
    n = output.effort.size
    return np.concatenate((
        output.reference.position, output.reference.velocity, output.reference.acceleration,
        output.error, output.effort, record.torque_demand, record.saturated.astype(float),
        record.sliding_variable, record.switching_term, record.tde_estimate,
        record.rbf_weight_norms[:, 0], record.rbf_weight_norms[:, 1], np.full(n, output.period),
        np.full(n, output.stamp_ns * 1e-9)))


def unpack(data: object, n_joints: int) -> dict[str, np.ndarray]:
    """Flat data -> {field: array of shape (n,)}; raises ValueError on a wrong size."""
    array = np.asarray(data, dtype=float)
    if array.size != len(FIELDS) * n_joints:
        raise ValueError(f"controller state has {array.size} values, expected "
                         f"{len(FIELDS)} x {n_joints}")
    matrix = array.reshape(len(FIELDS), n_joints)
    return {field: matrix[index] for index, field in enumerate(FIELDS)}
