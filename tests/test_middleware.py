"""Fast DDS over UDP only by default for controller_node and plant_node
(nodes/middleware.py): the environment's choice first, LOCALHOST discovery said as is.

First the rule on plain dictionaries, then the nodes as processes: whether a process
maps a Fast DDS shared-memory port (``/dev/shm/fastrtps_port*`` in /proc/<pid>/maps) is
what tells a user which transport it runs.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from controller_probe import CONTROLLER, STARTUP_S

from rbfntsm_controller.nodes.middleware import prefer_udp_transport

from paths import CONFIG_DIR
from ros_processes import node_command, start_node, stop, wait_for

PLANT = node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node")
PAPER = CONFIG_DIR / "paper_2dof_stable.yaml"


# -- the rule ---------------------------------------------------------------------------

@pytest.mark.parametrize("environ", [{}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
                                     {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}],
                         ids=["nothing set", "subnet", "fast dds named"])
def test_udp_only_unless_the_environment_chooses(environ):
    line = prefer_udp_transport(environ)
    assert environ["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert line is not None and "Fast DDS over UDP only" in line


@pytest.mark.parametrize("environ", [{"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"},
                                     {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/fastdds.xml"},
                                     {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}],
                         ids=["transports set", "profiles file", "another middleware"])
def test_the_environments_choice_stands(environ):
    before = dict(environ)
    assert prefer_udp_transport(environ) is None
    assert environ == before


@pytest.mark.parametrize("environ", [{"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                                     {"ROS_LOCALHOST_ONLY": "1"}], ids=["range", "legacy"])
def test_localhost_discovery_is_said_not_changed(environ):
    """rmw_fastrtps sets shared memory and UDP itself then: setting the variable would
    only pretend."""
    line = prefer_udp_transport(environ)
    assert "FASTDDS_BUILTIN_TRANSPORTS" not in environ
    assert line is not None and "uses shared memory here" in line


# -- the nodes, as processes -------------------------------------------------------------

def maps_shared_memory_port(pid: int) -> bool:
    return any("/dev/shm/fastrtps_port" in line
               for line in Path(f"/proc/{pid}/maps").read_text().splitlines())


@pytest.mark.ros
@pytest.mark.parametrize("transports, shared_memory", [(None, False), ("DEFAULT", True)],
                         ids=["default: udp only", "DEFAULT: shared memory"])
@pytest.mark.parametrize("command, started", [
    ([*CONTROLLER, "--ros-args", "--params-file", str(PAPER)], "active: holding"),
    ([*PLANT, "--ros-args", "--params-file", str(PAPER)], "commands for")],
    ids=["controller", "plant"])
def test_the_nodes_run_udp_only_unless_told(tmp_path, command, started, transports,
                                             shared_memory):
    # SUBNET discovery: the transports are the environment's (LOCALHOST: rmw's)
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if transports is not None:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = transports
    process = start_node(command, env, log_dir=tmp_path)
    try:
        wait_for(lambda: started in process.stderr() or not process.running(), STARTUP_S,
                 message=lambda: f"the node to start\n{process.output()}")
        assert process.running(), process.output()
        assert maps_shared_memory_port(process.pid) == shared_memory
    finally:
        result = stop(process)
    assert result.returncode == 0 and not result.killed, result.output
    assert ("Fast DDS over UDP only" in result.stderr) == (transports is None)
