"""What the offline studies share: run one case, describe the machine, format tables.

Used by tune_gains.py, compare_laws.py and noise_study.py (run them from the
repository root after ``source scripts/env.sh``) and by the tests.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from arm_sim.experiment import Experiment, load_experiment, run_offline
from rbfntsm_controller.analysis.runs import Run

REPO = Path(__file__).resolve().parents[1]
CONFIGS = {
    "paper_2dof_stable": REPO / "config" / "paper_2dof_stable.yaml",
    "ur5": REPO / "config" / "ur5.yaml",
    "panda": REPO / "config" / "panda.yaml",
}


def experiment_with(config: str | Path, controller: Mapping[str, Any] | None = None,
                    plant: Mapping[str, Any] | None = None) -> Experiment:
    """The experiment of ``config`` with controller and plant values overridden.

    Relative trajectory paths in the config are read from the repository root (where
    the tools are run), whatever the current directory.
    """
    experiment = load_experiment(config)
    reference = dict(experiment.reference)
    if reference["trajectory"] != "paper" and not Path(reference["trajectory"]).is_absolute():
        reference["trajectory"] = str(REPO / reference["trajectory"])
    experiment = experiment._replace(reference=reference)
    if controller:
        experiment = experiment._replace(
            controller=experiment.controller.with_values(dict(controller)))
    if plant:
        experiment = experiment._replace(plant={**experiment.plant, **plant})
    return experiment


def run_case(config: str | Path, law: str, controller: Mapping[str, Any] | None = None,
             plant: Mapping[str, Any] | None = None, duration: float | None = None) -> Run:
    """One offline closed-loop run of ``law``."""
    return run_offline(experiment_with(config, controller, plant), law=law, duration=duration)


def saturation_fraction(run: Run, limits: np.ndarray | None) -> float:
    """Fraction of the samples where some joint's command sits at its effort limit."""
    if limits is None or len(run.times) == 0:
        return 0.0
    at_limit = np.abs(run.effort) >= np.asarray(limits) * (1 - 1e-9)
    return float(at_limit.any(axis=1).mean())


def machine() -> str:
    """CPU model, cores, Python and OS, for the record of a measured table."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


def stamp() -> str:
    """Date (UTC) and the git commit of the tree the numbers come from."""
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{date}" + (f", commit {commit}" if commit else "")


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub-flavoured markdown table (numbers formatted by the caller)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def fmt(value: float, digits: int = 3) -> str:
    """A number for a table: ``digits`` significant digits, no trailing noise."""
    if value is None or not np.isfinite(value):
        return "-"
    return f"{value:.{digits}g}"
