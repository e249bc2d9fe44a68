"""Declare and read a node's parameters from a schema of :class:`ParameterSpec`.

Every parameter is statically typed by its spec's kind, so a wrong type in a
parameter file or from ``ros2 param set`` is refused by rclpy with the name and
both types. A parameter without a default is declared uninitialised: reading it
gives nothing, and the library's check (``from_parameters``) says it is required.
"""

from __future__ import annotations

from typing import Any, Collection, Iterable, Mapping

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..params import ParameterSpec

KIND_TYPES = {
    "bool": Parameter.Type.BOOL,
    "double": Parameter.Type.DOUBLE,
    "integer": Parameter.Type.INTEGER,
    "string": Parameter.Type.STRING,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "integer_array": Parameter.Type.INTEGER_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}


def ros_value(spec: ParameterSpec, value: Any) -> Any:
    """A schema value as rclpy wants it for the spec's type (lists, floats for doubles)."""
    if spec.kind == "double":
        return float(value)
    if spec.kind == "double_array":
        return [float(item) for item in value]
    if spec.kind.endswith("_array"):
        return list(value)
    return value


def declare_schema_parameters(node: Node, schema: Iterable[ParameterSpec],
                              read_only: Collection[str] = ()) -> None:
    """Declare each spec with its description; ``read_only`` ones cannot change later.

    rclpy cannot infer a type from an empty list, so parameters with no default
    or an empty one are declared by type alone (see :func:`schema_values`).
    """
    for spec in schema:
        descriptor = ParameterDescriptor(description=spec.description,
                                         read_only=spec.name in read_only)
        if spec.default is None or (spec.kind.endswith("_array") and not spec.default):
            node.declare_parameter(spec.name, KIND_TYPES[spec.kind], descriptor)
        else:
            node.declare_parameter(spec.name, ros_value(spec, spec.default), descriptor)


def schema_values(node: Node, schema: Iterable[ParameterSpec]) -> dict[str, Any]:
    """The flat {name: value} of the declared parameters that have a value.

    An array parameter that reads as unset but has a default was set to ``[]``:
    a parameter file's empty list reaches rclpy as "not set".
    """
    values: dict[str, Any] = {}
    for spec in schema:
        parameter = node.get_parameter_or(spec.name)
        if parameter.type_ != Parameter.Type.NOT_SET:
            values[spec.name] = parameter.value
        elif spec.kind.endswith("_array") and spec.default is not None:
            values[spec.name] = []
    return values


def fill_unset_parameters(node: Node, schema: Iterable[ParameterSpec],
                          values: Mapping[str, Any]) -> None:
    """Give declared-by-type parameters the value in use (``ros2 param get`` shows it)."""
    unset = [Parameter(spec.name, KIND_TYPES[spec.kind], ros_value(spec, values[spec.name]))
             for spec in schema
             if values.get(spec.name) is not None
             and node.get_parameter_or(spec.name).type_ == Parameter.Type.NOT_SET]
    if unset:
        node.set_parameters(unset)
