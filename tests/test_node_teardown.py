"""A stopped node leaves no DDS participant behind (nodes.runner.destroy_node_fully).

In this rclpy an action server, an action client or a lifecycle node's state machine
holds the rcl node after ``destroy_node()``: the process's DDS participant and rmw's
graph thread then live until exit, where Fast DDS's exit handler deleted the
participant under that thread (heap corruption, SIGABRT, after a clean stop). Each case
builds the node in a process of its own, checks that Fast DDS's threads run, destroys
the node as every executable does, and lists the Fast DDS threads left.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from paths import CONFIG_DIR
from ros_processes import ros_env

pytestmark = pytest.mark.ros

SCRIPT = """
import json, sys
import rclpy
from rbfntsm_controller.nodes.realtime import middleware_threads
from rbfntsm_controller.nodes.runner import destroy_node_fully

def fast_dds_threads():
    names = (open(f"/proc/self/task/{task}/comm").read().strip()
             for task in middleware_threads())
    # the shared-memory watchdog is Fast DDS's one process-wide thread
    return sorted(name for name in names if name != "dds.shm.wdog")

kind = sys.argv[1]
rclpy.init(args=sys.argv[2:])
if kind == "controller":
    from rbfntsm_controller.nodes.controller_node import ControllerNode
    node = ControllerNode()
    stop = node.stop
else:
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient, ActionServer
    node = rclpy.create_node("teardown_probe")
    ActionServer(node, FollowJointTrajectory, "follow", execute_callback=lambda goal: None)
    ActionClient(node, FollowJointTrajectory, "follow")
    stop = lambda: None
running = fast_dds_threads()
stop()
destroy_node_fully(node)
print(json.dumps({"running": running, "left": fast_dds_threads()}))
rclpy.try_shutdown()
"""


@pytest.mark.parametrize("kind, args", [
    ("controller", ["--ros-args", "--params-file", str(CONFIG_DIR / "paper_2dof_stable.yaml"),
                    "-p", "thread_priority:=0"]),
    ("actions", []),
], ids=["lifecycle controller", "action server and client"])
def test_destroying_the_node_ends_the_participant(kind, args):
    done = subprocess.run([sys.executable, "-c", SCRIPT, kind, *args], env=ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    threads = json.loads(done.stdout.strip().splitlines()[-1])
    assert threads["running"], "Fast DDS threads while the node lives"
    assert threads["left"] == [], done.stderr
