"""The arithmetic of the laws, with the same result to the last bit on every x86-64 CPU.

A replay is exact (0.0 N m) only if the replaying computer computes every operation as the
recording one did. NumPy does not promise that:

- ``np.exp``, ``np.power`` and ``np.tanh`` run SIMD approximations picked at import by the
  CPU: on an AVX-512 machine ``exp`` and ``power`` differ from the C library's in the last
  bit for about 5 % of the arguments (``benchmarks/portable_arithmetic.py`` counts them);
- ``@``, ``.dot`` and ``np.matvec`` go to OpenBLAS, whose kernel (Haswell, SkylakeX, Zen,
  ...) is picked by the CPU too and sums in its own order: two VMs of the same kind, one
  given Haswell kernels and one SkylakeX, replayed the same golden bags 3.6e-15 N m apart.

So the laws, and the simulated arm's friction, compute ``exp``, ``pow`` and ``tanh`` with
the C library's functions (``math.exp``, ``math.pow``, ``math.tanh``: glibc's, one code
path on every x86-64 CPU with FMA, the last ten years' CPUs), matrix-vector products as
sums in index order (no BLAS), and row dot products with einsum's own loops, which NumPy
compiles once for its baseline (no dispatch). ``sqrt``, ``+``, ``*`` and sums (NumPy's
pairwise summation) are exact or fixed-order already. ``tests/test_portable.py`` replays
the golden bags under every OpenBLAS kernel and NumPy SIMD level the test machine can run.

``exp``, ``pow`` and the matrix-vector products run in ``_libm.c`` (built by setup.py:
the same libm calls and sums in C loops, as fast as NumPy's calls); without it, in
Python loops, with the same bits but about 30 ns per element more (``COMPILED`` says
which).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import repeat

import numpy as np

try:  # the same libm calls in C (_libm.c), built by setup.py
    from . import _libm
except ImportError:  # a source tree used without colcon: the Python loops below
    _libm = None  # type: ignore[assignment]
COMPILED = _libm is not None
"""Whether exp, pow and the products run in _libm.c (else in Python, the same bits)."""

try:  # np.einsum without its Python wrapper (optimize=False calls exactly this: no BLAS)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - another NumPy layout
    _einsum = np.einsum


def _power_or_special(base: float, exponent: float) -> float:
    try:
        return math.pow(base, exponent)
    except (OverflowError, ValueError):
        # math.pow raises where IEEE gives inf or NaN (overflow, a negative base with a
        # fractional exponent, 0 to a negative power); those values are the same in
        # every implementation, NumPy's included.
        with np.errstate(all="ignore"):
            return float(np.power(base, exponent))


def _special_exp(value: float) -> float:
    try:
        return math.exp(value)
    except OverflowError:
        return math.inf


def power_floats(bases: Sequence[float], exponents: Sequence[float] | float) -> list[float]:
    """``base ** exponent`` per element of two equally long float lists (or one exponent
    for all), by the C library's ``pow``. inf and NaN where IEEE says so, never an error.
    """
    # repeat() and a sequence can both be mapped over again, should the first try raise
    exponent_list = repeat(exponents) if isinstance(exponents, (int, float)) else exponents
    try:
        return list(map(math.pow, bases, exponent_list))
    except (OverflowError, ValueError):
        return list(map(_power_or_special, bases, exponent_list))


def power(base: np.ndarray, exponent: float) -> np.ndarray:
    """``base ** exponent`` element-wise (the C library's ``pow``), same shape as ``base``
    (a scalar for a scalar).

    ``base`` is any float array (a negative base with a fractional exponent gives NaN,
    as ``np.power``); exponent 0.5 is ``np.sqrt``, correctly rounded everywhere.
    """
    if not (isinstance(base, np.ndarray) and base.dtype == np.float64
            and base.flags.c_contiguous):
        base = np.asarray(base, dtype=float)
        if not base.flags.c_contiguous:
            base = base.copy(order="C")
    if exponent == 0.5:
        with np.errstate(invalid="ignore"):
            return np.sqrt(base)
    if _libm is None:
        result = _power_in_python(base, exponent)
    else:
        result = np.empty(base.shape)
        _libm.power_into(base, exponent, result)
    return result[()] if result.ndim == 0 else result  # a scalar for a scalar, as NumPy


def _power_in_python(base: np.ndarray, exponent: float) -> np.ndarray:
    return np.array(power_floats(base.ravel().tolist(), float(exponent))).reshape(base.shape)


def exp_into(values: np.ndarray) -> np.ndarray:
    """Replace every element of the C-contiguous float array ``values`` by its ``exp``
    (the C library's); returns ``values``.
    """
    if _libm is None:
        return _exp_into_in_python(values)
    _libm.exp_into(values)  # TypeError unless C-contiguous float64
    return values


def _exp_into_in_python(values: np.ndarray) -> np.ndarray:
    if not (isinstance(values, np.ndarray) and values.dtype == np.float64
            and values.flags.c_contiguous and values.flags.writeable):
        raise TypeError("expected a C-contiguous float64 array")  # as _libm.c's
    flat = values.reshape(-1)  # a view: the caller's buffer is filled
    arguments = flat.tolist()
    try:
        flat[:] = list(map(math.exp, arguments))
    except OverflowError:
        flat[:] = list(map(_special_exp, arguments))
    return values


def exp(values: np.ndarray) -> np.ndarray:
    """``exp`` element-wise (the C library's), a new array of the shape of ``values``
    (a scalar for a scalar).
    """
    result = exp_into(np.array(values, dtype=float, order="C"))
    return result[()] if result.ndim == 0 else result


def tanh(values: np.ndarray) -> np.ndarray:
    """``tanh`` element-wise (the C library's), a new array of the shape of ``values``
    (a scalar for a scalar).
    """
    values = np.asarray(values, dtype=float)
    result = np.array(list(map(math.tanh, values.ravel().tolist()))).reshape(values.shape)
    return result[()] if result.ndim == 0 else result


def matvec(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``matrix @ vector`` without BLAS, each sum in index order: (m, n) by (n,) is (m,)."""
    if _libm is None:
        vector = np.ascontiguousarray(vector, dtype=float)
        return np.array([_ordered_dot(row, vector) for row in np.asarray(matrix).tolist()])
    result = np.empty(len(matrix))
    _into(_libm.matvec_into, matrix, vector, result)
    return result


def vecmat(vector: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``vector @ matrix`` without BLAS, each sum in index order: (m,) by (m, n) is (n,)."""
    if _libm is None:
        vector = np.ascontiguousarray(vector, dtype=float)
        return np.array([_ordered_dot(column, vector)
                         for column in np.asarray(matrix).T.tolist()])
    result = np.empty(np.shape(matrix)[1])
    _into(_libm.vecmat_into, matrix, vector, result)
    return result


def _into(product, matrix: np.ndarray, vector: np.ndarray, result: np.ndarray) -> None:
    try:  # the laws' own arrays are C-contiguous float64 already: no copies
        product(matrix, vector, result)
    except (BufferError, TypeError, ValueError):  # a view, ints: once more, converted
        product(np.ascontiguousarray(matrix, dtype=float),
                np.ascontiguousarray(vector, dtype=float), result)


def _ordered_dot(left: Sequence[float], right: np.ndarray) -> float:
    if len(left) != right.size:
        raise ValueError("expected a C-contiguous float64 matrix and vectors of its sizes")
    total = 0.0
    for a, b in zip(left, right.tolist(), strict=True):
        total += a * b
    return total


def row_dots(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The dot product of each row of two (m, n) arrays, shape (m,), without BLAS."""
    return _einsum("ij,ij->i", left, right)
