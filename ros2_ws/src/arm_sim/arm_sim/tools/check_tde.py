"""``rbfntsm-check-tde``: will time delay estimation be stable with this Mbar?

    rbfntsm-check-tde --config config/paper_2dof_stable.yaml [--region trajectory|limits|both]
    rbfntsm-check-tde --config FILE --propose [diagonal|full]   # suggest a stable Mbar

Computes ``max rho(I - M(q)^-1 Mbar)`` along the configured trajectory (sampled at
the control rate) and over random samples of the joint limits, from the plant's
model (URDF). The verdict is over ``--region`` (default: the trajectory, where the
robot is commanded to go); both regions are always reported. Exit status 1 when
unstable, 2 for a bad config.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rbfntsm_controller.errors import RbfntsmError
from rbfntsm_controller.trajectory import TrajectorySampler, accept_trajectory

from ..experiment import Experiment, load_experiment
from ..plant.model import load_arm
from ..tde_check import check, limit_samples, propose_mbar


def trajectory_configurations(experiment: Experiment, initial: np.ndarray) -> np.ndarray:
    """The reference positions at every control sample of the configured trajectory."""
    joints = experiment.controller.joints
    accepted = accept_trajectory(experiment.trajectory, joints, now_ns=0)
    sampler = TrajectorySampler(accepted, initial, np.zeros_like(initial))
    end_ns = accepted.start_ns + round(accepted.points[-1].time * 1e9)
    stamps = range(0, end_ns + 1, experiment.period_ns)
    return np.array([sampler.sample(stamp).position for stamp in stamps])


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="rbfntsm-check-tde", description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, type=Path, help="experiment parameter YAML")
    parser.add_argument("--region", choices=("trajectory", "limits", "both"), default="trajectory",
                        help="where the verdict applies (default: trajectory)")
    parser.add_argument("--samples", type=int, default=2000, help="joint-limit samples")
    parser.add_argument("--propose", nargs="?", const="both", choices=("diagonal", "full", "both"),
                        help="propose a constant Mbar for --region")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        experiment = load_experiment(args.config)
        arm = load_arm(experiment.plant["robot"], experiment.plant["joints"] or None)
        initial = np.asarray(experiment.plant["initial_position"] or np.zeros(arm.n_joints))
        regions = {"trajectory": trajectory_configurations(experiment, initial),
                   "limits": limit_samples(arm, args.samples)}
    except (RbfntsmError, OSError) as exc:
        print(f"rbfntsm-check-tde: {exc}", file=sys.stderr)
        return 2
    if experiment.controller.n_joints != arm.n_joints:
        print("rbfntsm-check-tde: the controller must drive every plant joint", file=sys.stderr)
        return 2
    regions["both"] = np.vstack((regions["trajectory"], regions["limits"]))
    mbar = experiment.controller.mbar
    verdicts = {name: check(arm, mbar, regions[name]) for name in ("trajectory", "limits")}
    verdict = check(arm, mbar, regions[args.region]) if args.region == "both" \
        else verdicts[args.region]
    document = {
        "stable": verdict.stable,
        "max_spectral_radius": verdict.max_spectral_radius,
        "worst_q": verdict.worst_q.tolist(),
        "region": args.region,
        "robot": arm.name,
        "mbar": mbar.tolist(),
        "regions": {name: {"stable": v.stable, "max_spectral_radius": v.max_spectral_radius,
                           "worst_q": v.worst_q.tolist()} for name, v in verdicts.items()},
    }
    if args.propose:
        kinds = ("diagonal", "full") if args.propose == "both" else (args.propose,)
        document["proposals"] = {}
        for kind in kinds:
            proposal = propose_mbar(arm, regions[args.region], kind)
            document["proposals"][kind] = {
                "mbar": proposal.mbar.round(6).tolist(),
                "mbar_parameter": proposal.mbar.round(6).ravel().tolist() if kind == "full"
                else np.diag(proposal.mbar).round(6).tolist(),
                "scale": proposal.scale, "max_spectral_radius":
                    proposal.verdict.max_spectral_radius, "margin": proposal.margin,
                "stable": proposal.verdict.stable}
    if args.json:
        print(json.dumps(document))
    else:
        print(f"robot {arm.name}, Mbar = {np.array2string(mbar, precision=4)}")
        for name, v in verdicts.items():
            print(f"  {name:<10} max rho(I - M^-1 Mbar) = {v.max_spectral_radius:.4f} at q = "
                  f"{np.array2string(v.worst_q, precision=3)} -> "
                  f"{'stable' if v.stable else 'UNSTABLE'}")
        print(f"verdict over {args.region}: "
              + ("STABLE" if verdict.stable else
                 "UNSTABLE: time delay estimation diverges with this Mbar"))
        for kind, proposal in document.get("proposals", {}).items():
            print(f"proposed {kind} Mbar (mbar: {proposal['mbar_parameter']}): max rho "
                  f"{proposal['max_spectral_radius']:.4f}, margin {proposal['margin']:.4f}")
    return 0 if verdict.stable else 1


if __name__ == "__main__":
    sys.exit(main())
