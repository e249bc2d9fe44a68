"""What the laws' portable arithmetic costs and what NumPy's own would change.

    ./scripts/setup.sh && source scripts/env.sh && python benchmarks/portable_arithmetic.py
    NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" python benchmarks/portable_arithmetic.py
    OPENBLAS_CORETYPE=SkylakeX python benchmarks/portable_arithmetic.py

Prints this process's NumPy SIMD level and OpenBLAS kernel; how many of 10^6 arguments
``np.exp``, ``np.power`` and ``np.tanh`` give another last bit than the C library
(``rbfntsm_controller.laws.portable``'s functions); and the time of one call of each,
NumPy's and the portable one, for the sizes of a control step (2 and 7 joints; the RBF
nodes of a 2- and a 7-joint RBFNTSMSTW with the configs' 18 + 25 nodes per joint).
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import os
import platform
import timeit

import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

from rbfntsm_controller.laws import portable

SIZES = {"2 joints": (2,), "7 joints": (7,), "2 x 43 nodes": (2, 43), "7 x 43 nodes": (7, 43)}


def openblas_kernel() -> str:
    """The kernel OpenBLAS picked for this process (OPENBLAS_CORETYPE overrides it)."""
    libraries = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs",
                                       "*openblas*"))
    for path in libraries:
        library = ctypes.CDLL(path)
        for symbol in ("scipy_openblas_get_corename64_", "openblas_get_corename"):
            function = getattr(library, symbol, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return "unknown"


def simd_level() -> str:
    return " ".join(name for name in __cpu_dispatch__ if __cpu_features__.get(name)) or "baseline"


def differing(count: int) -> dict[str, int]:
    rng = np.random.default_rng(1)
    exponents = -rng.random(count) * 40.0
    magnitudes = rng.random(count) * 10.0
    gamma = 11.0 / 9.0
    return {
        "exp": int(np.count_nonzero(np.exp(exponents) != portable.exp(exponents))),
        "power": int(np.count_nonzero(np.power(magnitudes, gamma)
                                      != portable.power(magnitudes, gamma))),
        "tanh": int(np.count_nonzero(np.tanh(exponents / 10) != portable.tanh(exponents / 10))),
    }


def per_call_us(function, number: int) -> float:
    return min(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def timings(shape: tuple[int, ...], number: int) -> list[float]:
    """Us per call: np.exp, exp_into, np.power, power, .dot, matvec (n x n by n)."""
    gamma = 11.0 / 9.0
    values = -np.random.default_rng(2).random(shape)
    magnitudes = -values
    buffer = values.copy()
    n = shape[0]
    matrix, vector = np.eye(n) + 0.1, np.ones(n)
    return [per_call_us(lambda: np.exp(values, out=buffer), number),
            per_call_us(lambda: portable.exp_into(buffer), number),
            per_call_us(lambda: np.power(magnitudes, gamma), number),
            per_call_us(lambda: portable.power(magnitudes, gamma), number),
            per_call_us(lambda: matrix.dot(vector), number),
            per_call_us(lambda: portable.matvec(matrix, vector), number)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000,
                        help="arguments compared per function (default 10^6)")
    parser.add_argument("--number", type=int, default=20_000, help="calls per timing")
    args = parser.parse_args(argv)

    print(f"machine: {platform.machine()} {platform.processor() or ''}, NumPy "
          f"{np.__version__}, SIMD dispatch: {simd_level()}, OpenBLAS kernel: "
          f"{openblas_kernel()}")
    print(f"arguments whose last bit NumPy's function changes, of {args.count}:")
    for name, count in differing(args.count).items():
        print(f"  np.{name:<6} {count:>8}  ({100.0 * count / args.count:.2f} %)")
    print("one call, us (best of 5):")
    print(f"  {'size':<14} {'np.exp':>8} {'exp_into':>9} {'np.power':>9} {'power':>7} "
          f"{'.dot':>6} {'matvec':>7}")
    for label, shape in SIZES.items():
        row = timings(shape, args.number)
        print(f"  {label:<14} " + " ".join(f"{value:>{width}.2f}" for value, width
                                            in zip(row, (8, 9, 9, 7, 6, 7), strict=True)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
