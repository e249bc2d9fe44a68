"""The reference node's settings and the trajectory they describe, without ROS.

Shared by ``reference_node`` and the offline experiment, which reads the same
``reference_node`` section of an experiment YAML.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .errors import ParameterError
from .names import CONTROLLER_INTAKE_NODE, CONTROLLER_TRAJECTORY_TOPIC
from .parameters import ParameterSpec, parse_parameters
from .references.battery import battery_trajectory, is_battery_reference
from .trajectory import JointTrajectory, ended_at_rest, paper_trajectory
from .trajectory_file import load_trajectory_file

PAPER = "paper"

REFERENCE_SCHEMA: tuple[ParameterSpec, ...] = (
    ParameterSpec("trajectory", "string", PAPER,
                  "'paper' (eq. 33), 'battery:<robot>/<family>' (a family of the reference "
                  "battery, docs/battery.md; its own duration) or the path of a YAML "
                  "trajectory file"),
    ParameterSpec("joints", "string_array", (), "joints of the paper or battery trajectory",
                  unique=True),
    ParameterSpec("duration", "double", 10.0, "duration of the paper trajectory", unit="s", gt=0),
    ParameterSpec("segments", "integer", 10, "quintic segments of the paper trajectory", ge=1),
    ParameterSpec("end_at_rest", "bool", False,
                  "append a stop to the trajectory: the paper's ends moving (0.31 rad/s), which "
                  "joint_trajectory_controller's rules reject and the arm overshoots"),
    ParameterSpec("stop_time", "double", 1.0, "end_at_rest: how long the appended stop takes",
                  unit="s", gt=0),
    ParameterSpec("start_delay", "double", 0.0,
                  "start this long after publishing (0: header.stamp 0, start on receipt)",
                  unit="s", ge=0),
    ParameterSpec("topic", "string", CONTROLLER_TRAJECTORY_TOPIC,
                  "trajectory_msgs/JointTrajectory topic of the controller", read_only=True),
    ParameterSpec("exit_after_publish", "bool", True,
                  "exit once the trajectory is delivered; false: stay and republish on changes"),
    ParameterSpec("wait_for_node", "string", CONTROLLER_INTAKE_NODE,
                  "publish once this node subscribes to topic (a recorder listening is not "
                  "enough; the controller's trajectory topic is its intake's); empty: any "
                  "subscriber"),
    ParameterSpec("wait_for_subscribers", "integer", 1,
                  "and once this many subscriptions matched: 2 for the controller and a "
                  "recorder, which would miss the trajectory matched later", ge=1),
    ParameterSpec("match_timeout", "double", 0.0,
                  "give up when nobody subscribes within this time (0: wait forever)",
                  unit="s", ge=0),
)
TRAJECTORY_PARAMETERS = ("trajectory", "joints", "duration", "segments", "start_delay",
                         "end_at_rest", "stop_time")
"""Setting one of these at run time publishes the trajectory again."""


def reference_trajectory(settings: Mapping[str, Any]) -> JointTrajectory:
    """The trajectory the settings describe; raises ParameterError or TrajectoryError."""
    trajectory = settings["trajectory"]
    if trajectory == PAPER or is_battery_reference(trajectory):
        if not settings["joints"]:
            raise ParameterError(f"trajectory '{trajectory}' needs parameter 'joints'")
        if trajectory == PAPER:
            built = paper_trajectory(settings["joints"], settings["duration"],
                                     settings["segments"])
        else:
            built = battery_trajectory(trajectory, settings["joints"])
    else:
        built = load_trajectory_file(trajectory)
    return ended_at_rest(built, settings["stop_time"]) if settings["end_at_rest"] else built


def reference_settings(values: Mapping[str, Any]) -> dict[str, Any]:
    """Convert and check the reference node's flat parameters (defaults filled in)."""
    return parse_parameters(REFERENCE_SCHEMA, values, "reference_node")
