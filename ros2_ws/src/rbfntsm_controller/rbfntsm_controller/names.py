"""Every node name, topic name and bag custom-data key of the rbfntsm stack, once.

Topics follow ros2_control's conventions, so the simulated plant and a real driver
are interchangeable: ``/joint_states`` from the joint_state_broadcaster, the effort
command of a JointGroupEffortController named ``effort_controller``, and the
controller's own topics under its node name (``~/joint_trajectory`` as
joint_trajectory_controller's).
"""

from __future__ import annotations

from typing import Final

# -- nodes -------------------------------------------------------------------------------
CONTROLLER_NODE: Final = "rbfntsm_controller"
CONTROLLER_LOOP_NODE: Final = f"{CONTROLLER_NODE}_loop"
"""The controller's control path, a second node in its process (joint states in, efforts
out): ``<controller node name>_loop``."""
CONTROLLER_INTAKE_NODE: Final = f"{CONTROLLER_NODE}_intake"
"""The controller's trajectory topic, action server and verdicts, a process of its own
(``<controller node name>_intake``)."""
PLANT_NODE: Final = "plant_node"
REFERENCE_NODE: Final = "reference_node"
RECORDER_NODE: Final = "recorder"
BAG_PLAYER_NODE: Final = "bag_player"

# -- topics the controller and a ros2_control driver share ------------------------------------
JOINT_STATES_TOPIC: Final = "/joint_states"
"""sensor_msgs/JointState, from the driver (joint_state_broadcaster) or the plant."""
COMMAND_TOPIC: Final = "/effort_controller/commands"
"""std_msgs/Float64MultiArray, a JointGroupEffortController's command topic."""
CLOCK_TOPIC: Final = "/clock"
"""rosgraph_msgs/Clock, sim time (the lockstep plant publishes it)."""

# -- a node's private topics (``~/<name>``) -------------------------------------------------
TRAJECTORY: Final = "joint_trajectory"
"""``~/joint_trajectory``: trajectory_msgs/JointTrajectory, the controller's reference."""
TRAJECTORY_STATUS: Final = "trajectory_status"
"""``~/trajectory_status``: rbfntsm_msgs/TrajectoryStatus, the verdict on each trajectory
and goal (latched)."""
CONTROLLER_STATE: Final = "controller_state"
"""``~/controller_state``: control_msgs/JointTrajectoryControllerState, as JTC's."""
LAW_STATE: Final = "law_state"
"""``~/law_state``: rbfntsm_msgs/LawState, the law's internals by name."""
FOLLOW_JOINT_TRAJECTORY: Final = "follow_joint_trajectory"
"""``~/follow_joint_trajectory``: control_msgs/action/FollowJointTrajectory (MoveIt's)."""
QUERY_STATE: Final = "query_state"
"""``~/query_state``: control_msgs/srv/QueryTrajectoryState."""
PARAMETERS: Final = "parameters"
"""``~/parameters`` (std_msgs/String, latched): a node's parameters in effect, as a
parameter YAML (the controller's and the plant's)."""


def node_topic(node: str, topic: str) -> str:
    """The absolute name of ``node``'s private topic ``~/<topic>``."""
    return f"/{node}/{topic}"


CONTROLLER_TRAJECTORY_TOPIC: Final = node_topic(CONTROLLER_NODE, TRAJECTORY)
CONTROLLER_STATUS_TOPIC: Final = node_topic(CONTROLLER_NODE, TRAJECTORY_STATUS)
CONTROLLER_STATE_TOPIC: Final = node_topic(CONTROLLER_NODE, CONTROLLER_STATE)
CONTROLLER_LAW_STATE_TOPIC: Final = node_topic(CONTROLLER_NODE, LAW_STATE)
CONTROLLER_PARAMETERS_TOPIC: Final = node_topic(CONTROLLER_NODE, PARAMETERS)
PLANT_PARAMETERS_TOPIC: Final = node_topic(PLANT_NODE, PARAMETERS)

# -- custom_data keys of the bags the recorder writes ------------------------------------------
KEY_CONTROLLER_PARAMS: Final = "controller_params"
"""The controller's parameter YAML (``ControllerParams.to_yaml()``)."""
KEY_CONTROLLER_PARAMS_FILE: Final = "controller_params_file"
KEY_CONTROLLER_PARAMS_SOURCE: Final = "controller_params_source"
KEY_PLANT_PARAMS: Final = "plant_params"
"""The plant's parameter YAML."""
KEY_LAW: Final = "law"
KEY_PACKAGE_VERSION: Final = "package_version"
KEY_RECORDER: Final = "recorder"
KEY_RECORDING_STARTED: Final = "recording_started"
KEY_STORAGE: Final = "storage"
KEY_TIMESTAMP_SOURCE: Final = "timestamp_source"
KEY_USE_SIM_TIME: Final = "use_sim_time"
