"""The controller's parameters: a schema derived from the law registry.

The YAML is the one the controller node reads (``--ros-args --params-file``)::

    rbfntsm_controller:
      ros__parameters:
        law: rbfntsmstw
        joints: [joint1, joint2]
        lambda: [1.1, 2.0]
        mbar: [6.7, 0.2]          # diagonal (n values) or full row-major (n*n)
        ntsmc: {k_sw: [10.5, 21.5]}
        ...

:func:`controller_schema` lists every parameter: the core ones here (law, joints,
period), the ones the registered laws share (``mbar``, ``lambda``, ...,
:mod:`rbfntsm_controller.laws.specs`), each law's section (``ntsmc.k_sw``,
declared by the law class) and the node's settings. The node declares exactly
these; :func:`from_parameters` checks a set of values against them.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from .errors import ParameterError
from .laws.base import ControlLaw, check_mbar
from .laws.registry import check_required, law_class, registered_laws, section_specs
from .laws.specs import SHARED_SPECS
from .names import COMMAND_TOPIC, CONTROLLER_NODE, JOINT_STATES_TOPIC
from .parameters import (
    JOINT_PLACEHOLDER,
    ParameterSpec,
    PerJoint,
    check_joint_length,
    check_value,
    convert_value,
    expand_joint_maps,
    load_parameter_file,
    node_parameters,
    parameter_sections,
    parameters_yaml,
    parse_parameters,
)

DEFAULT_LAW = "rbfntsmstw"

JOINTS = ParameterSpec("joints", "string_array", None,
                       "controlled joints, in the order of the command's data[]",
                       not_empty=True, unique=True, read_only=True)
PERIOD = ParameterSpec("period", "double", 0.01,
                       "nominal control period (the first step's L; the offline sample time)",
                       unit="s", gt=0)

TRAJECTORY_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("allow_partial_joints_goal", "bool", False,
                  "accept trajectories for some of the joints; the others hold the position "
                  "measured at receipt (joint_trajectory_controller's name and default)"),
    ParameterSpec("allow_nonzero_velocity_at_trajectory_end", "bool", False,
                  "accept a trajectory whose last point has a non-zero velocity (false: "
                  "rejected, as joint_trajectory_controller)"),
    ParameterSpec("action_monitor_rate", "double", 20.0,
                  "rate of the FollowJointTrajectory feedback", unit="Hz", ge=0.1,
                  read_only=True),
    ParameterSpec("constraints.stopped_velocity_tolerance", "double", 0.01,
                  "at the goal, a joint slower than this is stopped", unit="rad/s", ge=0),
    ParameterSpec("constraints.goal_time", "double", 0.0,
                  "time allowed after the trajectory's end to reach the goal tolerances "
                  "(0: no limit)", unit="s", ge=0),
    ParameterSpec(f"constraints.{JOINT_PLACEHOLDER}.trajectory", "double", 0.0,
                  "path tolerance of the joint's position while the trajectory runs "
                  "(0: not checked)", unit="rad", ge=0, per_joint=PerJoint.MAP),
    ParameterSpec(f"constraints.{JOINT_PLACEHOLDER}.goal", "double", 0.0,
                  "goal tolerance of the joint's position (0: not checked)", unit="rad", ge=0,
                  per_joint=PerJoint.MAP),
)
"""joint_trajectory_controller's trajectory rules and tolerances, with its names and defaults."""

SAFE_STATES = ("hold", "zero_effort")

SAFETY_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot_description", "string", "",
                  "URDF of the arm (as ros2_control takes it): only the <limit> of each "
                  "controlled joint is read; the law stays model-free", read_only=True),
    ParameterSpec("allow_unlimited_effort", "bool", False,
                  "start without effort limits (neither effort_limits nor a URDF limit): "
                  "never on a real arm", read_only=True),
    ParameterSpec("position_limits.lower", "double_array", (),
                  "lower position limit per joint (empty: the URDF's, or none)", unit="rad",
                  per_joint=PerJoint.OPTIONAL, read_only=True),
    ParameterSpec("position_limits.upper", "double_array", (),
                  "upper position limit per joint (empty: the URDF's, or none)", unit="rad",
                  per_joint=PerJoint.OPTIONAL, read_only=True),
    ParameterSpec("velocity_limits", "double_array", (),
                  "|velocity| limit per joint (empty: the URDF's, or none)", unit="rad/s",
                  per_joint=PerJoint.OPTIONAL, gt=0, read_only=True),
    ParameterSpec("safe_state", "string", "hold",
                  "after a path or goal tolerance violation: hold the measured position (as "
                  "joint_trajectory_controller) or zero_effort (as a deactivated "
                  "JointGroupEffortController); a wind-up trip always commands zero effort",
                  one_of=SAFE_STATES, read_only=True),
    ParameterSpec("plausibility.position_margin", "double", 0.1,
                  "a measured position beyond its limits by more than this is skipped; also "
                  "the slack of the jump check", unit="rad", ge=0, read_only=True),
    ParameterSpec("plausibility.velocity_margin", "double", 0.5,
                  "a measured |velocity| above (1 + this) x its limit is skipped", ge=0,
                  read_only=True),
    ParameterSpec("plausibility.max_position", "double", 1000.0,
                  "a measured |position| above this is skipped, limits or not (a continuous "
                  "joint may turn many times; 1e300 is a glitch)", unit="rad", gt=0,
                  read_only=True),
    ParameterSpec("plausibility.max_speed", "double", 20.0,
                  "a joint without a velocity limit is never faster than this: a state that "
                  "jumped further since the last one is skipped", unit="rad/s", gt=0,
                  read_only=True),
    ParameterSpec("plausibility.future_stamp_tolerance", "double", 0.5,
                  "a joint state stamped further ahead of the controller's clock is skipped",
                  unit="s", gt=0, read_only=True),
    ParameterSpec("watchdog.still_position", "double", 0.002,
                  "a joint that moved less than this is still, for the wind-up watch",
                  unit="rad", gt=0, read_only=True),
    ParameterSpec("watchdog.windup_effort", "double", 0.2,
                  "trip when a still joint's torque changes by more than this fraction of its "
                  "effort limit", gt=0, read_only=True),
    ParameterSpec("watchdog.stall_time", "double", 0.3,
                  "trip when a still joint stays saturated this long", unit="s", gt=0,
                  read_only=True),
    ParameterSpec("max_trajectory_points", "integer", 10000,
                  "trajectories and goals with more points are rejected", gt=0,
                  read_only=True),
    ParameterSpec("max_trajectory_joints", "integer", 64,
                  "trajectories and goals naming more joints are rejected", gt=0,
                  read_only=True),
)
"""Limits, plausibility margins and watchdog bounds: read-only once the node runs."""

NODE_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("state_timeout", "double", 0.5,
                  "joint states older than this stop the controller: zero effort once, then wait",
                  unit="s", gt=0, read_only=True),
    ParameterSpec("autostart", "bool", True,
                  "configure and activate at start-up (false: wait for the lifecycle "
                  "transitions, as a ros2_control controller spawned inactive)", read_only=True),
    ParameterSpec("state_publish_rate", "double", 50.0,
                  "rate of ~/controller_state, on the joint states' stamps "
                  "(joint_trajectory_controller's name and default); 0, or at least the "
                  "joint-state rate 1/period: every control step. ~/law_state is published "
                  "every step", unit="Hz", ge=0, read_only=True),
    ParameterSpec("thread_priority", "integer", 50,
                  "SCHED_FIFO priority of the control loop's and Fast DDS's threads "
                  "(ros2_control's controller manager's 50); 0: ordinary scheduling. "
                  "Needs an rtprio limit or root, else a warning and ordinary scheduling "
                  "(docs/real-robot.md: what it gains, what else must run first)", ge=0,
                  le=99, read_only=True),
    ParameterSpec("diagnostics_period", "double", 1.0,
                  "period of the controller's /diagnostics status", unit="s", gt=0,
                  read_only=True),
    ParameterSpec("command_topic", "string", COMMAND_TOPIC,
                  "std_msgs/Float64MultiArray effort command topic", read_only=True),
    ParameterSpec("joint_states_topic", "string", JOINT_STATES_TOPIC,
                  "sensor_msgs/JointState feedback topic", read_only=True),
)
"""Settings of the controller node; the offline tools ignore them."""


def controller_schema(joints: Sequence[str] | None = None) -> tuple[ParameterSpec, ...]:
    """Every controller parameter, for the laws registered now; with ``joints``, the
    per-joint maps (``constraints.{joint}.goal``) expanded for them.
    """
    schema = _schema(registered_laws())
    return schema if joints is None else expand_joint_maps(schema, joints)


def controller_specs(joints: Sequence[str] | None = None) -> dict[str, ParameterSpec]:
    """:func:`controller_schema` by dotted name."""
    return {spec.name: spec for spec in controller_schema(joints)}


@functools.lru_cache(maxsize=8)
def _schema(laws: tuple[type[ControlLaw], ...]) -> tuple[ParameterSpec, ...]:
    law = ParameterSpec("law", "string", DEFAULT_LAW, "the control law",
                        one_of=tuple(cls.name for cls in laws))
    shared: list[ParameterSpec] = []
    for requirement, specs in SHARED_SPECS.items():
        if requirement is None or any(requirement in cls.requires for cls in laws):
            shared += specs
    sections = [spec for cls in laws for spec in section_specs(cls)]
    return (law, JOINTS, PERIOD, *shared, *sections, *TRAJECTORY_SPECS, *SAFETY_SPECS,
            *NODE_SPECS)


@dataclasses.dataclass(frozen=True)
class ControllerParams(Mapping[str, Any]):
    """Every controller parameter, converted and checked.

    A read-only mapping of each parameter of :func:`controller_schema` (dotted name)
    to its value: floats, ints, strings, or tuples; ``params["ntsmc.k_sw"]``.
    """

    # The field shadows Mapping.values() (an API older than the check): read the
    # mapping as ``params.values``, its values as ``params.values.values()``.
    values: Mapping[str, Any]  # type: ignore[assignment]

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.values)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def law(self) -> str:
        """The law's registered name."""
        return self.values["law"]

    @property
    def joints(self) -> tuple[str, ...]:
        """The controlled joints, in command order."""
        return self.values["joints"]

    @property
    def n_joints(self) -> int:
        """The number of controlled joints, n."""
        return len(self.values["joints"])

    @property
    def gamma(self) -> float:
        """The fractional power p/q (``gamma_p / gamma_q``)."""
        return self.values["gamma_p"] / self.values["gamma_q"]

    @property
    def mbar(self) -> np.ndarray:
        """Mbar as an (n, n) matrix, as the laws take it (ParameterError if not set)."""
        if self.values.get("mbar") is None:
            raise ParameterError("parameter 'mbar' is not set")
        return check_mbar(self.values["mbar"], self.n_joints)

    def with_values(self, changes: Mapping[str, Any]) -> ControllerParams:
        """A copy with ``changes`` (dotted names) applied and checked."""
        return from_parameters({**self.values, **changes})

    def to_yaml(self, node_name: str = CONTROLLER_NODE) -> str:
        """A parameter YAML reproducing these parameters (for bags and logs)."""
        return parameters_yaml(node_name, self.values)


def _check_gamma(values: Mapping[str, Any]) -> None:
    p, q = values["gamma_p"], values["gamma_q"]
    if p % 2 == 0 or q % 2 == 0 or not 1 < p / q < 2:
        raise ParameterError(f"gamma_p / gamma_q must be odd positive integers with "
                             f"1 < gamma < 2, got {p} / {q}")


def from_parameters(parameters: Mapping[str, Any]) -> ControllerParams:
    """Build ControllerParams from flat parameters (a YAML section or a node's values).

    Every value is checked by its spec (type, bounds, choices, one value per joint),
    the parameters the chosen law requires must be set. Raises ParameterError.
    """
    if parameters.get("joints") is None:
        raise ParameterError("parameter 'joints' is required")
    joints = convert_value(JOINTS, parameters["joints"])
    check_value(JOINTS, joints)
    schema = controller_schema(joints)
    values = parse_parameters(schema, parameters, "controller")
    n = len(joints)
    for spec in schema:
        if spec.is_array and values[spec.name] is not None:
            check_joint_length(spec, len(values[spec.name]), n)
    if "gamma_p" in values:
        _check_gamma(values)
    check_required(law_class(values["law"]), values)
    return ControllerParams(values)


def load_controller_params(path: str | os.PathLike[str], node_name: str = CONTROLLER_NODE,
                           **overrides: Any) -> ControllerParams:
    """Read the controller's section of a parameter YAML; keyword overrides win."""
    parameters = node_parameters(load_parameter_file(path), node_name, str(path))
    parameters.update(overrides)
    return from_parameters(parameters)


def controller_params_from_yaml(text: str, what: str,
                                node_name: str = CONTROLLER_NODE) -> ControllerParams:
    """The controller's section of a parameter YAML given as text (a bag's custom data,
    a ``~/parameters`` message); ``what`` names it in errors (ParameterError).
    """
    return from_parameters(node_parameters(parameter_sections(text, what), node_name, what))
