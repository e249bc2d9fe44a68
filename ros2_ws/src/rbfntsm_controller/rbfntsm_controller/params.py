"""Controller parameters: one schema, read from a ROS 2 parameter YAML or a node.

The YAML is the one the controller node reads (``--ros-args --params-file``)::

    rbfntsm_controller:
      ros__parameters:
        law: rbfntsmstw
        joints: [joint1, joint2]
        lambda: [1.1, 2.0]
        mbar: [6.7, 0.2]          # diagonal (n values) or full row-major (n*n)
        ntsmc: {k_sw: [10.5, 21.5]}
        ...

Nested maps are ROS parameter namespaces: ``ntsmc: {k_sw: ...}`` is the parameter
``ntsmc.k_sw``. :data:`SCHEMA` lists every parameter with its type, default and
description; the node declares exactly these.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import yaml

from .errors import ParameterError

LAW_NAMES = ("ntsmc", "stw", "rbfntsmstw", "tdc", "ctc", "pid")
"""Every law :func:`rbfntsm_controller.laws.make_law` builds."""

DEFAULT_NODE_NAME = "rbfntsm_controller"

PARAMETERS_TOPIC = "parameters"
"""``~/parameters`` (std_msgs/String, transient local): a node's parameters in effect,
as the parameter YAML :func:`parameters_yaml` writes (the controller's and the plant's)."""


class ParameterSpec(NamedTuple):
    """One parameter: name (dotted), kind, default (None: required where used), text."""

    name: str
    kind: str  # "bool", "double", "integer", "string", "double_array", "integer_array", "string_array"
    default: Any
    description: str


SCHEMA: tuple[ParameterSpec, ...] = (
    ParameterSpec("law", "string", "rbfntsmstw", f"control law, one of {', '.join(LAW_NAMES)}"),
    ParameterSpec("joints", "string_array", None,
                  "controlled joints, in the order of the command's data[]"),
    ParameterSpec("period", "double", 0.01,
                  "nominal control period, s (the first step's L; the offline sample time)"),
    ParameterSpec("gamma_p", "integer", 11, "gamma = gamma_p / gamma_q, odd integers, 1 < gamma < 2"),
    ParameterSpec("gamma_q", "integer", 9, "gamma = gamma_p / gamma_q"),
    ParameterSpec("lambda", "double_array", None, "diagonal of Lambda in S = e + Lambda^-1 sig(de, gamma)"),
    ParameterSpec("mbar", "double_array", None,
                  "constant inertia estimate, kg m^2: n values (diagonal) or n*n (full, row-major)"),
    ParameterSpec("acceleration_filter", "double", 0.0,
                  "time constant of the low-pass filter on the TDE acceleration estimate, s (0: raw)"),
    ParameterSpec("effort_limits", "double_array", [],
                  "|tau| limit per joint, N m (empty: no limit)"),
    ParameterSpec("ntsmc.k_sw", "double_array", None, "NTSMC switching gain per joint, rad/s^2"),
    ParameterSpec("stw.alpha", "double_array", None, "super-twisting integral gain per joint"),
    ParameterSpec("stw.beta", "double_array", None, "super-twisting proportional gain per joint"),
    ParameterSpec("rbfntsmstw.nodes1", "integer_array", None, "nodes of RBF network 1 per joint"),
    ParameterSpec("rbfntsmstw.nodes2", "integer_array", None, "nodes of RBF network 2 per joint"),
    ParameterSpec("rbfntsmstw.sigma1", "double_array", None, "Gaussian spread of network 1 per joint"),
    ParameterSpec("rbfntsmstw.sigma2", "double_array", None, "Gaussian spread of network 2 per joint"),
    ParameterSpec("rbfntsmstw.delta1", "double_array", None, "adaptation gain of network 1 per joint"),
    ParameterSpec("rbfntsmstw.delta2", "double_array", None, "adaptation gain of network 2 per joint"),
    ParameterSpec("rbfntsmstw.centre_range", "double_array", [-1.0, 1.0],
                  "[low, high] of the RBF centres"),
    ParameterSpec("rbfntsmstw.centre_layout", "string", "diagonal",
                  "how 2-D centres fill the square: diagonal or grid"),
    ParameterSpec("rbfntsmstw.input_pairing", "string", "wrap",
                  "network input of the last joint: wrap (S_n, S_1) or self (S_n, S_n)"),
    ParameterSpec("rbfntsmstw.leakage", "double", 0.0, "weight leakage rate, 1/s (0: off, as the paper)"),
    ParameterSpec("rbfntsmstw.weight_limit", "double", 0.0,
                  "bound on each weight vector's norm (0: none, as the paper)"),
    ParameterSpec("tdc.kp", "double_array", None, "TDC stiffness per joint, 1/s^2"),
    ParameterSpec("tdc.kd", "double_array", None, "TDC damping per joint, 1/s"),
    ParameterSpec("ctc.kp", "double_array", None, "computed-torque stiffness per joint, 1/s^2"),
    ParameterSpec("ctc.kd", "double_array", None, "computed-torque damping per joint, 1/s"),
    ParameterSpec("pid.kp", "double_array", None, "effort PID proportional gain, N m/rad"),
    ParameterSpec("pid.ki", "double_array", None, "effort PID integral gain, N m/(rad s)"),
    ParameterSpec("pid.kd", "double_array", None, "effort PID derivative gain, N m s/rad"),
    ParameterSpec("pid.k_ff", "double_array", None, "effort PID velocity feed-forward, N m s/rad"),
    ParameterSpec("pid.i_clamp", "double_array", [], "bound on the PID integral term, N m (empty: none)"),
    # Settings of the controller node; the offline tools ignore them.
    ParameterSpec("state_timeout", "double", 0.5,
                  "joint states older than this stop the controller: zero effort once, then wait, s"),
    ParameterSpec("command_topic", "string", "/effort_controller/commands",
                  "std_msgs/Float64MultiArray effort command topic"),
    ParameterSpec("joint_states_topic", "string", "/joint_states", "sensor_msgs/JointState feedback topic"),
)

SPECS = {spec.name: spec for spec in SCHEMA}

LAW_SECTIONS = {
    "ntsmc": ("ntsmc.k_sw",),
    "stw": ("stw.alpha", "stw.beta"),
    "rbfntsmstw": ("rbfntsmstw.nodes1", "rbfntsmstw.nodes2", "rbfntsmstw.sigma1",
                   "rbfntsmstw.sigma2", "rbfntsmstw.delta1", "rbfntsmstw.delta2"),
    "tdc": ("tdc.kp", "tdc.kd"),
    "ctc": ("ctc.kp", "ctc.kd"),
    "pid": ("pid.kp", "pid.ki", "pid.kd", "pid.k_ff"),
}
"""The parameters each law requires, beyond the common ones."""

TDE_LAWS = ("ntsmc", "stw", "rbfntsmstw", "tdc")
SLIDING_LAWS = ("ntsmc", "stw", "rbfntsmstw")


def convert_parameter(spec: ParameterSpec, value: Any) -> Any:
    """Coerce a YAML/ROS value to the spec's kind or raise ParameterError."""
    kind = spec.kind
    try:
        if kind == "double":
            if isinstance(value, bool):
                raise TypeError("a boolean")
            return float(value)
        if kind == "integer":
            if isinstance(value, bool) or float(value) != int(value):
                raise TypeError("not an integer")
            return int(value)
        if kind == "bool":
            if not isinstance(value, bool):
                raise TypeError("not true/false")
            return value
        if kind == "string":
            if not isinstance(value, str):
                raise TypeError("not a string")
            return value
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise TypeError("not a list")
        items = list(value)
        if kind == "double_array":
            if any(isinstance(v, bool) for v in items):
                raise TypeError("booleans in the list")
            return tuple(float(v) for v in items)
        if kind == "integer_array":
            if any(isinstance(v, bool) or float(v) != int(v) for v in items):
                raise TypeError("non-integers in the list")
            return tuple(int(v) for v in items)
        if kind == "string_array":
            if not all(isinstance(v, str) for v in items):
                raise TypeError("non-strings in the list")
            return tuple(items)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"parameter '{spec.name}' must be of type {kind}, "
                             f"got {value!r} ({exc})") from None
    raise ParameterError(f"unknown parameter kind {kind}")  # pragma: no cover


def parse_parameters(schema: Sequence[ParameterSpec], parameters: Mapping[str, Any],
                     what: str) -> dict[str, Any]:
    """Convert flat parameters by ``schema``; defaults filled, unknown names rejected
    (a typo must not silently keep a default). Required parameters left out are None."""
    names = {spec.name for spec in schema}
    unknown = sorted(set(parameters) - names)
    if unknown:
        raise ParameterError(f"unknown {what} parameter(s): {', '.join(unknown)}")
    values: dict[str, Any] = {}
    for spec in schema:
        raw = parameters.get(spec.name, spec.default)
        values[spec.name] = None if raw is None else convert_parameter(spec, raw)
    return values


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (ROS parameter namespaces)."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def load_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 parameter YAML: ``{node_name: {flat parameter name: value}}``.

    Raises ParameterError for a missing file, bad YAML or a section without
    ``ros__parameters``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}") from None
    return parameter_sections(text, str(path))


def node_parameters(path: str | Path, node_name: str) -> dict[str, Any]:
    """The flat parameters of ``node_name`` in a parameter file (``/**`` merged under it)."""
    return node_section(load_parameter_file(path), node_name, str(path))


def node_section(nodes: Mapping[str, Mapping[str, Any]], node_name: str,
                 what: str) -> dict[str, Any]:
    """``node_name``'s flat parameters among parsed sections, ``/**`` merged under them."""
    merged = dict(nodes.get("**", {}))
    if node_name not in nodes and not merged:
        raise ParameterError(f"{what} has no section '{node_name}' "
                             f"(sections: {', '.join(sorted(nodes)) or 'none'})")
    merged.update(nodes.get(node_name, {}))
    return merged


@dataclasses.dataclass(frozen=True)
class ControllerParams:
    """Every controller parameter, converted and checked for shape.

    ``values`` maps each parameter of :data:`SCHEMA` (dotted name) to its value:
    floats, ints, strings, or tuples. Access by name: ``params["ntsmc.k_sw"]``.
    """

    values: Mapping[str, Any]

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    @property
    def law(self) -> str:
        return self.values["law"]

    @property
    def joints(self) -> tuple[str, ...]:
        return self.values["joints"]

    @property
    def n_joints(self) -> int:
        return len(self.values["joints"])

    @property
    def gamma(self) -> float:
        return self.values["gamma_p"] / self.values["gamma_q"]

    @property
    def mbar(self) -> np.ndarray:
        """Mbar as an (n, n) matrix (ParameterError if the parameter is not set)."""
        if self.values["mbar"] is None:
            raise ParameterError("parameter 'mbar' is not set")
        values = np.asarray(self.values["mbar"], dtype=float)
        n = self.n_joints
        return np.diag(values) if values.size == n else values.reshape(n, n)

    def with_values(self, changes: Mapping[str, Any]) -> "ControllerParams":
        """A copy with ``changes`` (dotted names) applied and checked."""
        return from_parameters({**self.values, **changes})

    def to_yaml(self, node_name: str = DEFAULT_NODE_NAME) -> str:
        """A parameter YAML reproducing these parameters (for bags and logs)."""
        return parameters_yaml(node_name, self.values)


def parameters_yaml(node_name: str, values: Mapping[str, Any]) -> str:
    """Flat parameters (dotted names) -> ``<node_name>: ros__parameters: {...}`` YAML.

    Namespaces become nested maps, tuples lists; None (unset) values are left out.
    Floats are written with ``repr``, so the YAML reads back to the same doubles.
    """
    tree: dict[str, Any] = {}
    for name, value in values.items():
        if value is None:
            continue
        *namespaces, leaf = name.split(".")
        branch = tree
        for namespace in namespaces:
            branch = branch.setdefault(namespace, {})
        branch[leaf] = list(value) if isinstance(value, tuple) else value
    return yaml.safe_dump({node_name: {"ros__parameters": tree}}, sort_keys=False)


def parameter_sections(text: str, what: str = "parameter YAML") -> dict[str, dict[str, Any]]:
    """A ROS 2 parameter YAML's text -> ``{node_name: {flat parameter name: value}}``.

    Raises ParameterError for bad YAML or a section without ``ros__parameters``;
    ``what`` names the text in the message (a path, a bag's custom data entry).
    """
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(f"{what} is not valid YAML: {exc}") from None
    if not isinstance(document, Mapping):
        raise ParameterError(f"{what}: expected '<node_name>: ros__parameters: {{...}}'")
    nodes: dict[str, dict[str, Any]] = {}
    for node, section in document.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterError(f"{what}: section '{node}' has no 'ros__parameters'")
        nodes[str(node).lstrip("/")] = flatten(section["ros__parameters"] or {})
    return nodes


def _check_lengths(values: Mapping[str, Any]) -> None:
    n = len(values["joints"])
    law = values["law"]
    needed = (["mbar"] if law in TDE_LAWS else []) + (["lambda"] if law in SLIDING_LAWS else [])
    for name in needed + list(LAW_SECTIONS[law]):
        if values.get(name) is None:
            raise ParameterError(f"law '{law}' needs parameter '{name}'")
    for name, value in values.items():
        if value is None or not SPECS[name].kind.endswith("array") or name == "joints":
            continue
        if name == "mbar":
            if len(value) not in (n, n * n):
                raise ParameterError(
                    f"'mbar' must have {n} (diagonal) or {n * n} (full) values, got {len(value)}")
        elif name == "rbfntsmstw.centre_range":
            if len(value) != 2 or not value[0] < value[1]:
                raise ParameterError(f"'{name}' must be [low, high] with low < high, got {list(value)}")
        elif name in ("effort_limits", "pid.i_clamp"):
            if len(value) not in (0, n):
                raise ParameterError(f"'{name}' must be empty or have {n} values, got {len(value)}")
        elif len(value) != n:
            raise ParameterError(
                f"'{name}' must have {n} values (one per joint), got {len(value)}")


def from_parameters(parameters: Mapping[str, Any]) -> ControllerParams:
    """Build ControllerParams from flat parameters (a YAML section or a node's values)."""
    values = parse_parameters(SCHEMA, parameters, "controller")
    if values["law"] not in LAW_NAMES:
        raise ParameterError(f"'law' must be one of {', '.join(LAW_NAMES)}, got {values['law']!r}")
    if not values["joints"]:
        raise ParameterError("'joints' must name at least one joint")
    if len(set(values["joints"])) != len(values["joints"]):
        raise ParameterError(f"'joints' has duplicates: {list(values['joints'])}")
    if not values["period"] > 0:
        raise ParameterError(f"'period' must be > 0 s, got {values['period']}")
    p, q = values["gamma_p"], values["gamma_q"]
    if p <= 0 or q <= 0 or p % 2 == 0 or q % 2 == 0 or not 1 < p / q < 2:
        raise ParameterError(f"gamma_p / gamma_q must be odd positive integers with "
                             f"1 < gamma < 2, got {p} / {q}")
    _check_lengths(values)
    return ControllerParams(values)


def load_controller_params(path: str | Path, node_name: str = DEFAULT_NODE_NAME,
                           **overrides: Any) -> ControllerParams:
    """Read the controller's section of a parameter YAML; keyword overrides win."""
    parameters = node_parameters(path, node_name)
    parameters.pop("use_sim_time", None)  # rclpy's own parameter
    parameters.update(overrides)
    return from_parameters(parameters)


def controller_params_from_yaml(text: str, what: str,
                                node_name: str = DEFAULT_NODE_NAME) -> ControllerParams:
    """The controller's section of a parameter YAML given as text (a bag's custom data,
    a ``~/parameters`` message); ``what`` names it in errors (ParameterError)."""
    parameters = node_section(parameter_sections(text, what), node_name, what)
    parameters.pop("use_sim_time", None)
    return from_parameters(parameters)
