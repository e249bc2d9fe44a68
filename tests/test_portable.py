"""The laws' arithmetic gives the same bits on every CPU: the golden bags replay exactly
under every OpenBLAS kernel and NumPy SIMD level this machine can run, and the portable
functions are the C library's, with IEEE's special values instead of errors.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rbfntsm_controller.laws import portable, sig

from golden import GOLDEN_BAGS, check_golden

TESTS = Path(__file__).resolve().parent
CPU_FLAGS = set(Path("/proc/cpuinfo").read_text().split()) if Path("/proc/cpuinfo").exists() \
    else set()
NUMPY_ABOVE_AVX2 = "X86_V4 AVX512_ICL AVX512_SPR"

# (id, OpenBLAS kernel, NumPy dispatch features disabled, CPU flags the kernel needs):
# the kernel two VMs of one kind were given (Haswell, SkylakeX), an AVX2-only CPU's NumPy,
# and an SSE-only machine's NumPy and OpenBLAS.
MACHINES = (
    ("haswell-kernels", "Haswell", "", {"avx2", "fma"}),
    ("skylakex-kernels", "SkylakeX", "", {"avx512f", "avx512bw", "avx512dq", "avx512vl"}),
    ("avx2-numpy", "Haswell", NUMPY_ABOVE_AVX2, {"avx2", "fma"}),
    ("sse-only", "Nehalem", f"X86_V3 {NUMPY_ABOVE_AVX2}", set()),
)

REPLAY_ALL = """
import ctypes, glob, json, os, sys
import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
from arm_sim.replay_plant import replay_plant, stored_plant_settings
from golden import GOLDEN_BAGS, check_golden

library = ctypes.CDLL(glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir,
                                             "numpy.libs", "*openblas*"))[0])
corename = library.scipy_openblas_get_corename64_
corename.restype = ctypes.c_char_p
print(json.dumps({"kernel": corename().decode(),
                  "simd": [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]}))
for bag in GOLDEN_BAGS:
    replay = check_golden(bag)  # AssertionError with rbfntsm-replay's report
    plant = replay_plant(replay, stored_plant_settings(bag)[0])
    assert (plant.deviation.max_abs == 0.0).all(), f"{bag.name}: plant {plant.deviation}"
    print(f"{bag.name}: {replay.paired} efforts, {plant.deviation.count} states exact")
"""


@pytest.mark.parametrize(("kernel", "disabled", "needs"),
                         [machine[1:] for machine in MACHINES],
                         ids=[machine[0] for machine in MACHINES])
def test_golden_bags_replay_exactly_whatever_the_cpu_picks(kernel, disabled, needs):
    if not needs <= CPU_FLAGS:
        pytest.skip(f"this CPU cannot run OpenBLAS's {kernel} kernels (no {sorted(needs)})")
    environment = {**os.environ, "OPENBLAS_CORETYPE": kernel,
                   "NPY_DISABLE_CPU_FEATURES": disabled,
                   "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run([sys.executable, "-c", REPLAY_ALL], env=environment, cwd=TESTS,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    machine = json.loads(lines[0])
    # the variant ran as asked: otherwise this test would compare the machine with itself
    assert machine["kernel"] == kernel
    assert not set(disabled.split()) & set(machine["simd"])
    assert len(lines) == 1 + len(list((TESTS / "data" / "golden").glob("*/metadata.yaml")))


POWER_DIGEST = ("import hashlib, numpy as np; x = np.random.default_rng(1).random(100000) * 10;"
                " print(hashlib.sha256(np.power(x, 11 / 9).tobytes()).hexdigest())")


def test_the_portable_power_is_numpys_baseline_loop_not_its_avx512_one():
    """What the portable functions avoid, seen on this machine: NumPy's AVX-512 power
    gives other bits than its baseline loop, which is the C library's pow."""
    digests = {flags: subprocess.run(
        [sys.executable, "-c", POWER_DIGEST], capture_output=True, text=True, check=True,
        env={**os.environ, "NPY_DISABLE_CPU_FEATURES": flags}).stdout.strip()
        for flags in ("", f"X86_V3 {NUMPY_ABOVE_AVX2}")}
    x = np.random.default_rng(1).random(100000) * 10
    assert hashlib.sha256(portable.power(x, 11 / 9).tobytes()).hexdigest() == digests[
        f"X86_V3 {NUMPY_ABOVE_AVX2}"]
    if {"avx512f", "avx512dq", "avx512vl", "avx512bw"} <= CPU_FLAGS:
        assert digests[""] != digests[f"X86_V3 {NUMPY_ABOVE_AVX2}"]


@pytest.mark.parametrize("exponent", [11 / 9, 2 - 11 / 9, 11 / 9 - 1, 0.5, 2.0, 3])
def test_power_is_the_c_librarys_pow(exponent):
    base = np.array([[0.0, 1e-300, 0.3, 1.0], [2.5, 7.0, 1e10, 123.456]])
    expected = np.array([[math.pow(value, exponent) for value in row] for row in base])
    result = portable.power(base, exponent)
    assert result.shape == base.shape
    np.testing.assert_array_equal(result, expected)
    assert portable.power_floats(base.ravel().tolist(), exponent) == expected.ravel().tolist()


@pytest.mark.parametrize("compiled", [True, False], ids=["C loops", "Python loops"])
def test_a_scalar_gives_a_scalar_and_an_array_its_shape(monkeypatch, compiled):
    """As NumPy's ufuncs: sig(-2.0, 1.5) is a number, not a 1-element array."""
    if not compiled:
        monkeypatch.setattr(portable, "_libm", None)
    for function, argument in ((lambda x: portable.power(x, 1.5), 2.0),
                               (portable.exp, -1.0), (portable.tanh, 0.5)):
        value = function(argument)
        assert np.ndim(value) == 0 and isinstance(value, np.floating)
        assert function(np.float64(argument)) == value
        assert function([[argument, argument]]).shape == (1, 2)
        assert function(np.full((3, 2), argument)[:, 0]).shape == (3,)  # a strided view
    assert sig(-2.0, 1.5) == -(2.0 ** 1.5)
    assert sig(np.array([-4.0, 0.0, 9.0]), 0.5).tolist() == [-2.0, 0.0, 3.0]


def test_power_gives_ieee_special_values_not_errors():
    result = portable.power(np.array([1e300, math.inf, math.nan, -1.0, 0.0]), 1.9)
    np.testing.assert_array_equal(result, [math.inf, math.inf, math.nan, math.nan, 0.0])
    assert portable.power_floats([0.0, 2.0], [-1.0, 0.5]) == [math.inf, math.sqrt(2.0)]


def test_exp_and_tanh_are_the_c_librarys_with_overflow_to_inf():
    values = np.array([[-745.2, -50.0, -1e-9, 0.0], [1.0, 700.0, 710.0, math.nan]])
    expected = np.array([[math.exp(v) if v < 709.8 or math.isnan(v) else math.inf
                          for v in row] for row in values])
    np.testing.assert_array_equal(portable.exp(values), expected)
    buffer = values.copy()
    assert portable.exp_into(buffer) is buffer
    np.testing.assert_array_equal(buffer, expected)
    np.testing.assert_array_equal(portable.tanh(values), np.vectorize(math.tanh)(values))


@pytest.mark.parametrize("n", [1, 2, 6, 9])
def test_products_are_the_matrix_products(n):
    """Equal to BLAS's to rounding (the sums' order differs), any shape in the law."""
    rng = np.random.default_rng(n)
    matrix, vector, other = rng.normal(size=(n, n)), rng.normal(size=n), rng.normal(size=(n, n))
    np.testing.assert_allclose(portable.matvec(matrix, vector), matrix @ vector, rtol=1e-13)
    np.testing.assert_allclose(portable.vecmat(vector, matrix), vector @ matrix, rtol=1e-13)
    wide = rng.normal(size=(6, n))  # the trajectory's coefficients: (6, n)
    np.testing.assert_allclose(portable.vecmat(np.arange(6.0), wide), np.arange(6.0) @ wide,
                               rtol=1e-13)
    np.testing.assert_allclose(portable.matvec(wide, vector), wide @ vector, rtol=1e-13)
    np.testing.assert_allclose(portable.row_dots(matrix, other), (matrix * other).sum(axis=1),
                               rtol=1e-13)


def test_the_compiled_loops_give_the_python_loops_bits():
    """_libm.c is built here (setup.py), and its loops call the same libm functions."""
    assert portable.COMPILED
    rng = np.random.default_rng(3)
    arguments = np.concatenate([-rng.random(5000) * 745, rng.random(495) * 720,
                                [0.0, -0.0, math.inf, -math.inf, math.nan]]).reshape(55, 100)
    np.testing.assert_array_equal(portable.exp(arguments),
                                  portable._exp_into_in_python(arguments.copy()))
    bases = np.concatenate([rng.random(5000) * 1e3, [0.0, 1e300, math.inf, math.nan, -2.0]])
    for exponent in (11 / 9, 2 - 11 / 9, 11 / 9 - 1, 1.9, -1.5):
        np.testing.assert_array_equal(portable.power(bases, exponent),
                                      portable._power_in_python(bases, exponent))
    for n in (1, 2, 7, 30):
        matrix, vector = rng.normal(size=(n, n)) * 100, rng.normal(size=n)
        np.testing.assert_array_equal(portable.matvec(matrix, vector),
                                      [portable._ordered_dot(row, vector) for row in matrix])
        np.testing.assert_array_equal(portable.vecmat(vector, matrix),
                                      [portable._ordered_dot(col, vector) for col in matrix.T])


@pytest.mark.parametrize("compiled", [True, False], ids=["C loops", "Python loops"])
def test_exp_into_needs_a_contiguous_float64_buffer(monkeypatch, compiled):
    """It fills the caller's buffer: never a copy of it."""
    if not compiled:
        monkeypatch.setattr(portable, "_libm", None)
    with pytest.raises(TypeError, match="C-contiguous float64"):
        portable.exp_into(np.zeros(4, dtype=np.float32))
    with pytest.raises((TypeError, ValueError)):
        portable.exp_into(np.zeros((4, 4))[:, 0])
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    with pytest.raises((TypeError, ValueError)):
        portable.exp_into(frozen)
    with pytest.raises(ValueError, match="vectors of its sizes"):
        portable.matvec(np.eye(3), np.ones(2))
    with pytest.raises(ValueError, match="vectors of its sizes"):
        portable.vecmat(np.ones(2), np.eye(3))


def test_without_the_compiled_loops_the_golden_bags_replay_exactly(monkeypatch):
    """A source tree used without colcon (no _libm): the Python loops, the same bits."""
    monkeypatch.setattr(portable, "_libm", None)
    for bag in GOLDEN_BAGS:
        check_golden(bag)  # AssertionError with rbfntsm-replay's report
