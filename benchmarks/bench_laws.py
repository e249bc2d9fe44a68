"""Per-step time of each law and the offline experiment's real-time factor.

    ./scripts/setup.sh && source scripts/env.sh && python benchmarks/bench_laws.py

Prints the median and 99th percentile of one ``law.step`` for 2, 6 and 7 joints
(the best of three runs of ``--steps`` steps: a neighbour on the other core only
ever slows a run down)
(with inputs that keep the state moving), one ``ControllerCore.update`` (law +
trajectory sampling, what the node's callback does) and the time of the 10 s paper
experiment for each law. RBFNTSMSTW's step is also timed against its unfused step
(the code before issue 11, the same results to the last bit), alternately step by step,
so that a busy machine slows both alike. Aims
(issue 11): RBFNTSMSTW step <= 15 us median for 2 joints and <= 25 us for 7; the
experiment >= 100x faster than real time.
"""

from __future__ import annotations

import argparse
import itertools
import platform
import time
from pathlib import Path

import numpy as np

from arm_sim.experiment import load_experiment, run_offline
from rbfntsm_controller.core import ControllerCore
from rbfntsm_controller.laws import law_names
from rbfntsm_controller.params import from_parameters
from rbfntsm_controller.trajectory import paper_trajectory

LAW_NAMES = law_names()
CONFIG = Path(__file__).resolve().parents[1] / "config" / "paper_2dof_stable.yaml"
OFFLINE_LAWS = LAW_NAMES


class UnitModel:
    """A constant-inertia model so that ctc can be timed without Pinocchio."""

    def __init__(self, n):
        self.inertia = np.eye(n)
        self.zeros = np.zeros(n)

    def mass_matrix(self, q):
        return self.inertia

    def nonlinear_effects(self, q, dq):
        return self.zeros


def parameters(n: int, law: str):
    ones = [1.0] * n
    return from_parameters({
        "law": law, "joints": [f"j{i}" for i in range(n)], "lambda": [1.5] * n,
        "mbar": [2.0] * n, "ntsmc.k_sw": [3.0] * n, "stw.alpha": ones, "stw.beta": [2.0] * n,
        "rbfntsmstw.nodes1": [18] * n, "rbfntsmstw.nodes2": [25] * n,
        "rbfntsmstw.sigma1": [0.2] * n, "rbfntsmstw.sigma2": [0.2] * n,
        "rbfntsmstw.delta1": [40.0] * n, "rbfntsmstw.delta2": [15.0] * n,
        "tdc.kp": [100.0] * n, "tdc.kd": [20.0] * n, "ctc.kp": [100.0] * n, "ctc.kd": [20.0] * n,
        "pid.kp": [100.0] * n, "pid.ki": ones, "pid.kd": [10.0] * n, "pid.k_ff": ones,
        # paper_trajectory ends moving; the core must take it to be timed
        "allow_nonzero_velocity_at_trajectory_end": True})


def time_steps(call, steps: int, runs: int = 3) -> np.ndarray:
    """Per-call times in us of the run (of ``runs``) with the lowest median."""
    clock = time.perf_counter_ns
    best = None
    for _ in range(runs):
        durations = np.empty(steps)
        for k in range(steps):
            start = clock()
            call(k)
            durations[k] = clock() - start
        if best is None or np.median(durations) < np.median(best):
            best = durations
    return best * 1e-3


def bench_law(law_name: str, n: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    params = parameters(n, law_name)
    core = ControllerCore(params, model=UnitModel(n))
    law = core.law
    rng = np.random.default_rng(0)
    inputs = rng.normal(scale=0.1, size=(steps, 5, n))

    def law_step(k):
        q, dq, q_d, dq_d, ddq_d = inputs[k]
        law.step(q, dq, q_d, dq_d, ddq_d, 0.01)

    law_times = time_steps(law_step, steps)
    core.set_trajectory(paper_trajectory(params.joints), now_ns=0)

    stamps = itertools.count(0, 10_000_000)  # stamps must advance across the runs

    def core_update(k):
        core.update(next(stamps), inputs[k, 0], inputs[k, 1])

    return law_times, time_steps(core_update, steps)


def ab_rbfntsmstw(n: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-step times, us, of rbfntsmstw's fused and unfused step, taken alternately."""
    params = parameters(n, "rbfntsmstw")
    laws = [ControllerCore(params).law, ControllerCore(params).law]
    laws[1]._fused = False  # type: ignore[attr-defined]
    inputs = np.random.default_rng(0).normal(scale=0.1, size=(steps, 5, n))
    clock = time.perf_counter_ns
    times = np.empty((2, steps))
    for k in range(steps):
        q, dq, q_d, dq_d, ddq_d = inputs[k]
        for j in (0, 1) if k % 2 else (1, 0):
            start = clock()
            laws[j].step(q, dq, q_d, dq_d, ddq_d, 0.01)
            times[j, k] = clock() - start
    return times[0] * 1e-3, times[1] * 1e-3


def ab_checks(n: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-step times, us, of rbfntsmstw's ``step`` (input checks) and ``step_checked``
    (the core's path: no checks), taken alternately, on two laws fed the same inputs.
    """
    params = parameters(n, "rbfntsmstw")
    laws = [ControllerCore(params).law, ControllerCore(params).law]
    steps_of = [laws[0].step, laws[1].step_checked]
    inputs = np.random.default_rng(0).normal(scale=0.1, size=(steps, 5, n))
    clock = time.perf_counter_ns
    times = np.empty((2, steps))
    for k in range(steps):
        q, dq, q_d, dq_d, ddq_d = (np.ascontiguousarray(row) for row in inputs[k])
        for j in (0, 1) if k % 2 else (1, 0):
            start = clock()
            steps_of[j](q, dq, q_d, dq_d, ddq_d, 0.01)
            times[j, k] = clock() - start
    return times[0] * 1e-3, times[1] * 1e-3


def print_ab(n: int, first: tuple[str, np.ndarray], second: tuple[str, np.ndarray], *,
             ratio: tuple[np.ndarray, np.ndarray]) -> None:
    """One row of an alternating comparison: each side's median / p99, and the ratio of
    the medians of ``ratio`` (numerator, denominator), us.
    """
    sides = "   ".join(f"{label} {np.median(times):>6.1f} /{np.percentile(times, 99):>6.1f}"
                       for label, times in (first, second))
    print(f"{'':<22} {n:>2} {sides}   ratio {np.median(ratio[0]) / np.median(ratio[1]):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--laws", default=",".join(LAW_NAMES), help="comma list")
    parser.add_argument("--no-offline", action="store_true", help="skip the offline runs")
    args = parser.parse_args()
    laws = [law for law in args.laws.split(",") if law]
    print(f"machine: {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, NumPy {np.__version__}, {platform.system()}")
    print(f"\nper-step time, us (median / p99 over {args.steps} steps)")
    print(f"{'law':<22} {'n':>2} {'law.step':>18} {'core.update':>18}")
    for law_name in laws:
        for n in (2, 6, 7):
            law_times, core_times = bench_law(law_name, n, args.steps)
            print(f"{law_name:<22} {n:>2} {np.median(law_times):>9.1f} "
                  f"/{np.percentile(law_times, 99):>7.1f}"
                  f" {np.median(core_times):>9.1f} /{np.percentile(core_times, 99):>7.1f}")
    if "rbfntsmstw" in laws:
        print("\nrbfntsmstw law.step, fused (now) and unfused (before issue 11) alternately, "
              "step by step; us, median / p99")
        for n in (2, 6, 7):
            fused, unfused = ab_rbfntsmstw(n, args.steps)
            print_ab(n, ("fused", fused), ("unfused", unfused), ratio=(fused, unfused))
        if hasattr(ControllerCore(parameters(2, "rbfntsmstw")).law, "step_checked"):
            print("\nrbfntsmstw law.step (input checks) and law.step_checked (the core's "
                  "path, issue 11) alternately; us, median / p99")
            for n in (2, 6, 7):
                checking, checked = ab_checks(n, args.steps)
                print_ab(n, ("step", checking), ("step_checked", checked),
                         ratio=(checked, checking))
    if args.no_offline:
        return
    experiment = load_experiment(CONFIG)
    print(f"\noffline paper experiment ({CONFIG.name}, 10 s at 100 Hz, physics substep "
          f"{experiment.plant['physics_substep'] * 1e3:g} ms, {experiment.plant['integrator']})")
    print(f"{'law':<11} {'wall s':>8} {'x real time':>12}")
    for law_name in OFFLINE_LAWS:
        run_offline(experiment, law=law_name, duration=0.5)  # warm up
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            run = run_offline(experiment, law=law_name)
            best = min(best, time.perf_counter() - start)
        simulated = len(run.times) * experiment.period_ns * 1e-9
        print(f"{law_name:<11} {best:>8.3f} {simulated / best:>12.0f}")


if __name__ == "__main__":
    main()
