"""Plant settings: one schema for the plant node and the offline experiment.

They live in the ``plant_node`` section of the experiment's parameter YAML.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from rbfntsm_controller.params import ParameterSpec, parse_parameters

from ..errors import PlantError
from .model import ArmModel, load_arm
from .simulator import ArmSimulator, Disturbance, Friction

PLANT_NODE_NAME = "plant_node"

PLANT_SCHEMA: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot", "string", "paper_2dof",
                  "paper_2dof, an example-robot-data name (ur5, panda) or a URDF path"),
    ParameterSpec("joints", "string_array", [], "actuated joints (empty: all arm joints)"),
    ParameterSpec("initial_position", "double_array", [], "rad, per joint (empty: zeros)"),
    ParameterSpec("initial_velocity", "double_array", [], "rad/s, per joint (empty: zeros)"),
    ParameterSpec("rate", "double", 100.0, "joint state publication and control rate, Hz"),
    ParameterSpec("physics_substep", "double", 0.001, "integration step, s"),
    ParameterSpec("integrator", "string", "euler", "euler (semi-implicit) or rk4"),
    ParameterSpec("gravity_compensation", "bool", False,
                  "add G(q) to the command, as UR and Franka drivers do"),
    ParameterSpec("friction.viscous", "double_array", [], "N m s/rad per joint (empty: none)"),
    ParameterSpec("friction.coulomb", "double_array", [], "N m per joint (empty: none)"),
    ParameterSpec("disturbance.constant", "double_array", [], "N m per joint"),
    ParameterSpec("disturbance.amplitude", "double_array", [], "N m per joint"),
    ParameterSpec("disturbance.frequency", "double", 0.0, "Hz"),
    ParameterSpec("disturbance.noise_std", "double_array", [], "N m per joint"),
    ParameterSpec("noise.position_std", "double", 0.0, "measurement noise, rad"),
    ParameterSpec("noise.velocity_std", "double", 0.0, "measurement noise, rad/s"),
    ParameterSpec("seed", "integer", 0, "seed of noise and disturbance"),
    ParameterSpec("command_timeout", "double", 0.5,
                  "no command for this long: apply zero effort, s (0: never)"),
    ParameterSpec("lockstep", "bool", False,
                  "step only once the command for the last published state has arrived"),
    ParameterSpec("publish_clock", "bool", False, "publish /clock (sim time)"),
    ParameterSpec("wait_for_subscribers", "integer", 1,
                  "start (publish the first state, then run) once /joint_states has this "
                  "many subscribers (controller, recorder, ...), in both modes"),
    ParameterSpec("lockstep_watchdog", "double", 1.0,
                  "lockstep: republish the current state when no command arrived for this "
                  "long (wall clock), s"),
    ParameterSpec("stop_after", "double", 0.0,
                  "exit once the command for the last state before this much simulated time "
                  "is applied, s (0: never)"),
    ParameterSpec("start_time", "double", 0.0,
                  "lockstep / publish_clock: simulated time of the first state, s (states are "
                  "stamped start_time + k / rate)"),
)


def plant_settings(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Convert and check the plant's flat parameters (defaults filled in)."""
    values = parse_parameters(PLANT_SCHEMA, parameters, "plant")
    if not values["rate"] > 0:
        raise PlantError(f"'rate' must be > 0 Hz, got {values['rate']}")
    if not values["physics_substep"] > 0:
        raise PlantError(f"'physics_substep' must be > 0 s, got {values['physics_substep']}")
    if values["physics_substep"] > 1.0 / values["rate"] + 1e-12:
        raise PlantError("'physics_substep' must not exceed the control period 1/rate")
    if values["wait_for_subscribers"] < 0:
        raise PlantError(f"'wait_for_subscribers' must be >= 0, got {values['wait_for_subscribers']}")
    if not values["lockstep_watchdog"] > 0:
        raise PlantError(f"'lockstep_watchdog' must be > 0 s, got {values['lockstep_watchdog']}")
    if not values["stop_after"] >= 0:
        raise PlantError(f"'stop_after' must be >= 0 s (0: never), got {values['stop_after']}")
    if not values["start_time"] >= 0:
        raise PlantError(f"'start_time' must be >= 0 s, got {values['start_time']}")
    return values


def _per_joint(values: Mapping[str, Any], name: str, n: int) -> np.ndarray:
    value = values[name]
    if len(value) == 0:
        return np.zeros(n)
    if len(value) != n:
        raise PlantError(f"'{name}' must have {n} values (one per joint), got {len(value)}")
    return np.asarray(value, dtype=float)


def build_plant(values: Mapping[str, Any]) -> ArmSimulator:
    """The simulator described by :func:`plant_settings` values, at its initial state."""
    arm: ArmModel = load_arm(values["robot"], values["joints"] or None)
    n = arm.n_joints
    friction = None
    if values["friction.viscous"] or values["friction.coulomb"]:
        friction = Friction(_per_joint(values, "friction.viscous", n),
                            _per_joint(values, "friction.coulomb", n))
    disturbance = None
    if any(values[f"disturbance.{k}"] for k in ("constant", "amplitude", "noise_std")):
        disturbance = Disturbance(_per_joint(values, "disturbance.constant", n),
                                  _per_joint(values, "disturbance.amplitude", n),
                                  values["disturbance.frequency"],
                                  _per_joint(values, "disturbance.noise_std", n))
    simulator = ArmSimulator(
        arm, substep=values["physics_substep"], integrator=values["integrator"],
        gravity_compensation=values["gravity_compensation"], friction=friction,
        disturbance=disturbance, position_noise_std=values["noise.position_std"],
        velocity_noise_std=values["noise.velocity_std"], seed=values["seed"])
    simulator.reset(_per_joint(values, "initial_position", n),
                    _per_joint(values, "initial_velocity", n))
    return simulator
