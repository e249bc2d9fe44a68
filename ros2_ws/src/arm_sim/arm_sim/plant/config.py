"""Plant settings: one schema for the plant node and the offline experiment.

They live in the ``plant_node`` section of the experiment's parameter YAML.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from rbfntsm_controller.parameters import (
    ParameterSpec,
    PerJoint,
    check_joint_length,
    parse_parameters,
)

from ..errors import PlantError
from .model import ArmModel, load_arm
from .payload import scale_last_link
from .simulator import ArmSimulator, Disturbance, Friction


def _joint_values(name: str, description: str, unit: str) -> ParameterSpec:
    return ParameterSpec(name, "double_array", (), f"{description} (empty: zeros)", unit=unit,
                         per_joint=PerJoint.OPTIONAL)


PLANT_SCHEMA: tuple[ParameterSpec, ...] = tuple(
    dataclasses.replace(spec, read_only=True) for spec in (
    # All read once, at start-up: a plant's build cannot change under a running node.
    ParameterSpec("robot", "string", "paper_2dof",
                  "paper_2dof, an example-robot-data name (ur5, panda) or a URDF path"),
    ParameterSpec("joints", "string_array", (), "actuated joints (empty: all arm joints)",
                  unique=True),
    _joint_values("initial_position", "initial joint positions", "rad"),
    _joint_values("initial_velocity", "initial joint velocities", "rad/s"),
    ParameterSpec("rate", "double", 100.0, "joint state publication and control rate",
                  unit="Hz", gt=0),
    ParameterSpec("physics_substep", "double", 0.001, "integration step", unit="s", gt=0),
    ParameterSpec("integrator", "string", "euler", "euler (semi-implicit) or rk4",
                  one_of=("euler", "rk4")),
    ParameterSpec("payload_mass_scale", "double", 1.0,
                  "mass and inertia of the last link times this (a payload the controller "
                  "does not know of; 1: the model as it is)", gt=0),
    ParameterSpec("gravity_compensation", "bool", False,
                  "add G(q) to the command, as UR and Franka drivers do"),
    _joint_values("friction.viscous", "viscous friction per joint", "N m s/rad"),
    _joint_values("friction.coulomb", "Coulomb friction per joint", "N m"),
    _joint_values("disturbance.constant", "constant disturbance torque per joint", "N m"),
    _joint_values("disturbance.amplitude", "sinusoidal disturbance amplitude per joint", "N m"),
    ParameterSpec("disturbance.frequency", "double", 0.0, "sinusoidal disturbance frequency",
                  unit="Hz", ge=0),
    _joint_values("disturbance.noise_std", "random disturbance torque std per joint", "N m"),
    ParameterSpec("noise.position_std", "double", 0.0, "measurement noise", unit="rad", ge=0),
    ParameterSpec("noise.velocity_std", "double", 0.0, "measurement noise", unit="rad/s", ge=0),
    ParameterSpec("seed", "integer", 0, "seed of noise and disturbance"),
    ParameterSpec("command_timeout", "double", 0.5,
                  "wall clock: no command for this long: apply zero effort (0: never, the "
                  "last command is held forever, as a JointGroupEffortController holds it)",
                  unit="s", ge=0),
    ParameterSpec("exclusive_command", "bool", True,
                  "refuse commands while more than one publisher is matched on the command "
                  "topic (as ros2_control lets one controller claim a command interface)"),
    ParameterSpec("lockstep", "bool", False,
                  "step only once the command for the last published state has arrived"),
    ParameterSpec("publish_clock", "bool", False, "publish /clock (sim time)"),
    ParameterSpec("thread_priority", "integer", 50,
                  "wall clock: SCHED_FIFO priority of the plant's main and Fast DDS threads, "
                  "as a real driver's control thread (ros2_control's 50); 0: ordinary "
                  "scheduling. Needs an rtprio limit or root, else a warning. Lockstep runs "
                  "are not real-time and ignore it", ge=0, le=99),
    ParameterSpec("wait_for_subscribers", "integer", 1,
                  "start (publish the first state, then run) once /joint_states has this "
                  "many subscribers (controller, recorder, ...), in both modes", ge=0),
    ParameterSpec("lockstep_watchdog", "double", 1.0,
                  "lockstep: republish the current state when no command arrived for this "
                  "long (wall clock)", unit="s", gt=0),
    ParameterSpec("stop_after", "double", 0.0,
                  "exit once the command for the last state before this much simulated time "
                  "is applied (0: never)", unit="s", ge=0),
    ParameterSpec("start_time", "double", 0.0,
                  "lockstep / publish_clock: simulated time of the first state (states are "
                  "stamped start_time + k / rate)", unit="s", ge=0),
))


def plant_settings(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Convert and check the plant's flat parameters (defaults filled in); per-joint
    lengths are checked by :func:`build_plant`, once the model says how many joints.
    """
    values = parse_parameters(PLANT_SCHEMA, parameters, "plant")
    if values["physics_substep"] > 1.0 / values["rate"] + 1e-12:
        raise PlantError("'physics_substep' must not exceed the control period 1/rate")
    return values


_SPECS = {spec.name: spec for spec in PLANT_SCHEMA}


def _per_joint(values: Mapping[str, Any], name: str, n: int) -> np.ndarray:
    value = values[name]
    check_joint_length(_SPECS[name], len(value), n)
    return np.asarray(value, dtype=float) if len(value) else np.zeros(n)


def plant_arm(values: Mapping[str, Any]) -> ArmModel:
    """The arm of :func:`plant_settings` values: its robot, joints and payload."""
    return scale_last_link(load_arm(values["robot"], values["joints"] or None),
                           values["payload_mass_scale"])


def build_plant(values: Mapping[str, Any], *, arm: ArmModel | None = None) -> ArmSimulator:
    """The simulator described by :func:`plant_settings` values, at its initial state.

    ``arm``: the model :func:`plant_arm` gives for these values, built before (loading
    a URDF costs more than a short run: a tuner builds it once for all its trials).
    """
    arm = plant_arm(values) if arm is None else arm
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
