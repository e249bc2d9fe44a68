"""Faults of a real cell at the node level: processes killed and restarted, foreign and
badly behaved nodes, hostile messages, bad files, lifecycle switches.

The controller runs as a process (tests/controller_probe.py: an effort PID on two joints,
efforts easy to predict), the test's probe node plays the driver: it publishes the
joint states (stamps it chooses, so what the controller does is counted in states, not
timed) and collects the commands. Where a real plant matters (kills and restarts of
either node, the strict command claim) ``plant_node`` runs with the paper arm's config.
The session-level faults (an arm that does not follow, glitches, restarts, retunes) are
in tests/test_fault_injection_session.py.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from controller_probe import (
    CONTROLLER,
    NS,
    STARTUP_S,
    WAIT_S,
    Probe,
    controller,
    joint_state,
    params_yaml,
    trajectory_msg,
    write_params,
)
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rbfntsm_msgs.msg import TrajectoryStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from paths import CONFIG_DIR
from ros_processes import RosTestNode, node_command, start_node, stop, wait_for

pytestmark = pytest.mark.ros

PLANT = node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node")
PAPER = CONFIG_DIR / "paper_2dof_stable.yaml"
HOLD = {"joint_a": 0.1, "joint_b": -0.2}


def call(ros: RosTestNode, srv_type, name: str, request):
    client = ros.node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=STARTUP_S), name
        future = client.call_async(request)
        wait_for(future.done, WAIT_S, message=f"the {name} response")
        return future.result()
    finally:
        ros.node.destroy_client(client)


def transition(ros: RosTestNode, node: str, transition_id: int) -> bool:
    request = ChangeState.Request()
    request.transition.id = transition_id
    return call(ros, ChangeState, f"/{node}/change_state", request).success


def lifecycle_state(ros: RosTestNode, node: str) -> str:
    return call(ros, GetState, f"/{node}/get_state", GetState.Request()).current_state.label


def states_until_command(probe: Probe, positions, *, limit: int = 50, **state) -> int:
    """Publish states until one is answered; how many it took."""
    count = len(probe.commands)
    for k in range(1, limit + 1):
        probe.publish_state(positions, **state)
        with contextlib.suppress(TimeoutError):
            wait_for(lambda: len(probe.commands) > count, 0.3)
            return k
    raise AssertionError(f"no command for {limit} states")


# -- what the driver sends -------------------------------------------------------------

def test_a_best_effort_joint_state_publisher_is_answered(tmp_path):
    """Before: a BEST_EFFORT publisher never matched the RELIABLE subscription."""
    with controller(tmp_path) as process, RosTestNode("best_effort_driver") as ros:
        probe = Probe(ros)
        probe.states = ros.node.create_publisher(
            JointState, "/joint_states", QoSProfile(depth=1,
                                                    reliability=ReliabilityPolicy.BEST_EFFORT))
        probe.wait_for_controller(process)
        np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0])
        np.testing.assert_allclose(probe.step({"joint_a": 0.11, "joint_b": -0.2}), [-0.1, 0.0],
                                   rtol=1e-9)


def test_hostile_joint_states_are_skipped_alone_and_named_in_the_log(tmp_path):
    with controller(tmp_path) as process, RosTestNode("hostile_driver") as ros:
        probe = Probe(ros)
        probe.stamp_ns = time.time_ns()  # a driver on the controller's (system) clock
        probe.wait_for_controller(process)
        probe.step(HOLD)
        count = len(probe.commands)
        duplicate = joint_state(probe.stamp_ns + 5_000_000, HOLD)
        duplicate.name = ["joint_a", "joint_a", "joint_b", "extra_2"]
        future = joint_state(probe.stamp_ns + 1000 * 10**9, HOLD)
        # one at a time: the controller keeps only the newest state
        for msg, reason in ((duplicate, "names joints more than once"),
                            (future, "ahead of the controller's clock")):
            def logged(msg=msg, reason=reason) -> bool:
                probe.states.publish(msg)
                return reason in process.stderr()
            wait_for(logged, WAIT_S, interval=0.3, message=reason)
        assert len(probe.commands) == count  # neither was answered
        # ... and neither poisoned the next state (the +1000 s stamp is not the last one)
        np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0])


def test_a_driver_that_does_not_stamp_is_answered_every_state_without_timeouts(tmp_path):
    """Before: timeout and resume 5 times in 3 s."""
    with controller(tmp_path, params_yaml(state_timeout=1.0)) as process, \
            RosTestNode("unstamped_driver") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        count = len(probe.commands)
        deadline = time.monotonic() + 2.0
        sent = 0
        while time.monotonic() < deadline:
            probe.states.publish(joint_state(0, HOLD))
            sent += 1
            time.sleep(0.02)  # a 50 Hz driver (pacing, not synchronisation)
        wait_for(lambda: len(probe.commands) >= count + sent // 2, WAIT_S,
                 message="commands for the unstamped states")
        assert "no valid joint state" not in process.stderr()
        assert not any(np.any(m.data) for m in probe.commands.messages[count:])


def test_a_restarted_driver_is_followed_within_three_states(tmp_path):
    """Before: 0.24-2.4 s unanswered; a new driver's stamps start over."""
    with controller(tmp_path) as process, RosTestNode("restarted_driver") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.step(HOLD)
        for _ in range(5):
            probe.step(HOLD)
        probe.stamp_ns = 10_000_000  # the new driver's clock starts again
        assert states_until_command(probe, HOLD) <= 3
        wait_for(lambda: "joint states restarted" in process.stderr(), WAIT_S,
                 message="the restart in the log")


# -- trajectories too big to take -------------------------------------------------------

@pytest.mark.parametrize(("points", "names", "reason"), [
    (100_000, 2, "100000 points: more than max_trajectory_points (10000)"),
    (1, 1_000_000, "1000000 joint names: more than max_trajectory_joints (64)"),
])
def test_an_oversized_trajectory_is_rejected_and_the_loop_keeps_answering(
        tmp_path, points, names, reason):
    """Before: a 3.8 s stall (no command), RSS 74 -> 333 MB, a 19 MB latched status."""
    with controller(tmp_path) as process, RosTestNode("flooder") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.step(HOLD)
        msg = JointTrajectoryMsg(joint_names=["joint_a", "joint_b",
                                              *(f"j{k}" for k in range(names - 2))])
        msg.points = [JointTrajectoryPoint(positions=[0.1, -0.2]) for _ in range(points)]
        count = len(probe.status)
        probe.trajectories.publish(msg)
        answered = 0
        deadline = time.monotonic() + WAIT_S
        while len(probe.status) == count and time.monotonic() < deadline:
            probe.step(HOLD)  # the loop answers while the big message is taken
            answered += 1
        [status] = probe.status.messages[count:count + 1]
        assert not status.accepted and reason in status.reason and len(status.reason) < 100
        # (past 64 names the controller does not read on to the points count)
        assert status.points == (points if names <= 64 else 0) and not status.trajectory.points
        np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0])
        assert reason in process.stderr() and len(process.stderr()) < 50_000


# -- kills and restarts ---------------------------------------------------------------------

@contextlib.contextmanager
def plant(tmp_path: Path, *args: str, name: str = "plant") -> Iterator:
    process = start_node([*PLANT, "--ros-args", "--params-file", str(PAPER),
                          "-p", "command_timeout:=0.2", *args], name=name, log_dir=tmp_path)
    try:
        yield process
    finally:
        stop(process, signal.SIGINT)


def paper_controller(tmp_path: Path, name: str = "controller", *args: str):
    return start_node([*CONTROLLER, "--ros-args", "--params-file", str(PAPER), *args],
                      name=name, log_dir=tmp_path)


def efforts_collector(ros: RosTestNode):
    return ros.subscribe(Float64MultiArray, "/effort_controller/commands")


def test_the_controller_killed_and_restarted_while_the_plant_runs(tmp_path):
    """SIGKILL sends no zero: the plant's command_timeout zeroes the effort; a new
    controller takes over from the measured position."""
    with plant(tmp_path) as arm, RosTestNode("cell_watch") as ros:
        states = ros.subscribe(JointState, "/joint_states")
        first = paper_controller(tmp_path, "controller1")
        try:
            wait_for(lambda: "active: holding" in first.stderr(), STARTUP_S,
                     message=lambda: first.output())
            wait_for(lambda: len(states) > 50, STARTUP_S, message="joint states")
            intake = intake_pid(first.pid)
            assert intake is not None
            first.process.kill()
            first.process.wait(timeout=10)
        finally:
            stop(first)
        # its intake process does not outlive it (the link's end, and PDEATHSIG)
        wait_for(lambda: not alive(intake), WAIT_S, message="the dead controller's intake")
        wait_for(lambda: "no command for" in arm.stderr(), WAIT_S,
                 message=lambda: f"the plant's timeout\n{arm.stderr()}")
        second = paper_controller(tmp_path, "controller2")
        try:
            wait_for(lambda: "active: holding" in second.stderr(), STARTUP_S,
                     message=lambda: second.output())
            count = len(states)
            wait_for(lambda: len(states) > count + 50, WAIT_S, message="more joint states")
            efforts = np.array([m.effort for m in states.messages[-30:]])
            assert np.isfinite(efforts).all() and (np.abs(efforts) <= [600, 400]).all()
        finally:
            result = stop(second)
        assert result.returncode == 0 and "stopped with zero effort" in result.stderr


def intake_pid(controller_pid: int) -> int | None:
    """The controller's intake process (its child running intake_node), None if none."""
    children = Path(f"/proc/{controller_pid}/task/{controller_pid}/children")
    for pid in children.read_text().split() if children.exists() else ():
        with contextlib.suppress(OSError):
            if b"intake_node" in Path(f"/proc/{pid}/cmdline").read_bytes():
                return int(pid)
    return None


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def fifo_threads(pid: int) -> list[int]:
    """The threads of process ``pid`` that run SCHED_FIFO."""
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(FileNotFoundError, ProcessLookupError):  # it ended meanwhile
            if os.sched_getscheduler(int(task.name)) == os.SCHED_FIFO:
                found.append(int(task.name))
    return found


def test_the_intake_killed_is_replaced_and_the_loop_never_stops_answering(tmp_path):
    """The intake (trajectory topic, action server) is a process of the controller's:
    killed, it is started again within a second or so; the control loop answers
    every state meanwhile, and trajectories are taken again; /diagnostics counts it."""
    text = params_yaml().replace("    joints:", "    diagnostics_period: 0.2\n    joints:", 1)
    with controller(tmp_path, text) as process, RosTestNode("intake_watch") as ros:
        diagnostics = ros.subscribe(DiagnosticArray, "/diagnostics")
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.step(HOLD)
        first = wait_for(lambda: intake_pid(process.pid), WAIT_S, message="the intake process")
        os.kill(first, signal.SIGKILL)
        for _ in range(20):  # answered one by one while the intake is down
            np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0], atol=1e-9)
        wait_for(lambda: "the intake process (trajectories, goals) exited" in process.stderr(),
                 WAIT_S, message=lambda: process.output())
        second = wait_for(lambda: intake_pid(process.pid), WAIT_S, message="a new intake")
        assert second != first and not alive(first)
        # started by the main thread, which runs SCHED_FIFO: it still decodes at ordinary
        # scheduling, never before a joint state
        assert fifo_threads(second) == [], fifo_threads(second)
        status = probe.send(trajectory_msg(["joint_a", "joint_b"], [(0.5, [0.2, -0.1])]))
        assert status["accepted"], status

        def intake_report():
            for array in reversed(diagnostics.messages):
                for item in array.status:
                    values = {v.key: v.value for v in item.values}
                    if item.name == "rbfntsm_controller: intake" and values["restarts"] == "1":
                        return item, values
            return None
        item, values = wait_for(intake_report, WAIT_S, message="the intake's diagnostics")
        assert item.level == b"\x00" and values["pid"] == str(second)
    assert not alive(second)  # the controller's stop ended it


def test_the_goal_being_executed_is_canceled_when_its_intake_dies(tmp_path):
    """Its action server went with the intake, so nobody could cancel it any more: the
    controller holds the measured position instead of finishing the motion blind."""
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient

    with controller(tmp_path) as process, RosTestNode("goal_watch") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.step(HOLD)
        client = ActionClient(ros.node, FollowJointTrajectory, f"{NS}/follow_joint_trajectory")
        wait_for(client.server_is_ready, STARTUP_S, message="the action server")
        goal = FollowJointTrajectory.Goal(
            trajectory=trajectory_msg(["joint_a", "joint_b"], [(30.0, [0.5, -0.5])]))
        future = ros.in_spin_thread(lambda: client.send_goal_async(goal))
        handle = wait_for(lambda: future.result() if future.done() else None, WAIT_S,
                          message="the goal response")
        assert handle.accepted
        wait_for(lambda: "goal accepted" in process.stderr(), WAIT_S)
        os.kill(wait_for(lambda: intake_pid(process.pid), WAIT_S), signal.SIGKILL)
        wait_for(lambda: "canceled, holding the measured position: its action server went "
                 "with the intake" in process.stderr(), WAIT_S, message=lambda: process.output())
        # holding the position measured now: the reference stops moving toward 0.5 rad
        probe.step(HOLD)
        held = probe.last_state()["reference_position"]
        for _ in range(5):
            probe.step(HOLD)
        np.testing.assert_allclose(probe.last_state()["reference_position"], held)


def test_the_plant_killed_and_restarted_while_the_controller_runs(tmp_path):
    """The controller times out to zero effort once, then follows the new plant."""
    with RosTestNode("cell_watch") as ros:
        commands = efforts_collector(ros)
        ctl = paper_controller(tmp_path, "controller", "-p", "state_timeout:=0.3")
        try:
            first = start_node([*PLANT, "--ros-args", "--params-file", str(PAPER)],
                               name="plant_killed", log_dir=tmp_path)
            try:
                wait_for(lambda: len(commands) > 50, STARTUP_S, message=lambda: ctl.output())
                first.process.kill()
                first.process.wait(timeout=10)
            finally:
                stop(first)
            wait_for(lambda: "no valid joint state" in ctl.stderr(), WAIT_S,
                     message="the controller's state timeout")
            assert not np.any(commands.messages[-1].data)  # zero effort, once
            count = len(commands)
            with plant(tmp_path, name="plant_restarted"):
                wait_for(lambda: len(commands) > count + 50, STARTUP_S,
                         message="commands to the restarted plant")
            efforts = np.array([m.data for m in commands.messages])
            assert np.isfinite(efforts).all() and (np.abs(efforts) <= [600, 400]).all()
        finally:
            stop(ctl)


def test_a_foreign_command_publisher_is_refused_by_the_strict_plant(tmp_path):
    """Before: a second node drove the simulated arm in 170 of 196 states, no warning."""
    with plant(tmp_path) as arm, RosTestNode("intruder") as ros:
        ctl = paper_controller(tmp_path)
        try:
            wait_for(lambda: "active: holding" in ctl.stderr(), STARTUP_S,
                     message=lambda: ctl.output())
            intruder = ros.publisher(Float64MultiArray, "/effort_controller/commands")
            for _ in range(100):
                intruder.publish(Float64MultiArray(data=[100.0, 100.0]))
                if "refusing commands" in arm.stderr():
                    break
                time.sleep(0.05)
            wait_for(lambda: "refusing commands: 2 publishers" in arm.stderr(), WAIT_S,
                     message=lambda: arm.stderr())
        finally:
            stop(ctl)


# -- lifecycle ----------------------------------------------------------------------------

@pytest.fixture
def two_controllers(tmp_path):
    text = PAPER.read_text()
    files = {}
    for name, autostart in (("controller_a", "true"), ("controller_b", "false")):
        path = tmp_path / f"{name}.yaml"
        section = text.replace("rbfntsm_controller:", f"{name}:", 1)
        path.write_text(section.replace("    law: rbfntsmstw",
                                        f"    law: rbfntsmstw\n    autostart: {autostart}", 1))
        files[name] = path
    return files


def test_lifecycle_switch_between_two_controllers(tmp_path, two_controllers):
    with plant(tmp_path) as arm, RosTestNode("controller_manager") as ros:
        commands = efforts_collector(ros)
        processes = {name: start_node([*CONTROLLER, "--ros-args", "-r", f"__node:={name}",
                                       "--params-file", str(path)], name=name, log_dir=tmp_path)
                     for name, path in two_controllers.items()}
        try:
            wait_for(lambda: lifecycle_state(ros, "controller_a") == "active", STARTUP_S)
            assert lifecycle_state(ros, "controller_b") == "unconfigured"
            assert transition(ros, "controller_b", Transition.TRANSITION_CONFIGURE)
            wait_for(lambda: len(commands) > 20, STARTUP_S, message="A's commands")
            # A gives the arm back with zero effort, then B takes it
            assert transition(ros, "controller_a", Transition.TRANSITION_DEACTIVATE)
            wait_for(lambda: "deactivated with zero effort" in processes["controller_a"].stderr(),
                     WAIT_S)
            assert lifecycle_state(ros, "controller_a") == "inactive"
            assert transition(ros, "controller_b", Transition.TRANSITION_ACTIVATE)
            count = len(commands)
            wait_for(lambda: len(commands) > count + 20, WAIT_S, message="B's commands")
            assert "refusing commands" not in arm.stderr()
            assert "command refused" not in arm.stderr()
        finally:
            for process in processes.values():
                stop(process)


def test_an_unconfigured_controller_commands_nothing(tmp_path):
    text = params_yaml().replace("    joints:", "    autostart: false\n    joints:", 1)
    with controller(tmp_path, text) as process, RosTestNode("lifecycle_probe") as ros:
        probe = Probe(ros)
        wait_for(lambda: "waiting for configure" in process.stderr(), STARTUP_S)
        assert probe.states.get_subscription_count() == 0  # nothing listens yet
        assert transition(ros, "rbfntsm_controller", Transition.TRANSITION_CONFIGURE)
        wait_for(lambda: probe.states.get_subscription_count() > 0, WAIT_S)
        for _ in range(5):
            probe.publish_state(HOLD)
        assert len(probe.commands) == 0  # inactive: no command publisher, nothing sent
        assert transition(ros, "rbfntsm_controller", Transition.TRANSITION_ACTIVATE)
        probe.wait_for_controller(process)
        np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0])
        assert transition(ros, "rbfntsm_controller", Transition.TRANSITION_DEACTIVATE)
        wait_for(lambda: "deactivated with zero effort" in process.stderr(), WAIT_S)
        assert not np.any(probe.commands.messages[-1].data)


# -- files and operators -----------------------------------------------------------------

@pytest.mark.parametrize(("text", "named"), [
    ("rbfntsm_controller:\n  ros__parameters:\n    joints: [a, b\n", "controller.yaml"),
    (params_yaml() + "    watchdog: {stall_tme: 1.0}\n", "watchdog.stall_tme"),
    (params_yaml() + "    robot_description: '<robot name=\"x\"><joint name=\"joint_a\"/>'\n",
     "robot_description"),
], ids=["broken YAML", "typo in a watchdog key", "broken URDF"])
def test_a_bad_params_file_refuses_to_start_naming_the_problem(tmp_path, text, named):
    process = start_node([*CONTROLLER, "--ros-args", "--params-file",
                          str(write_params(tmp_path, text))], name="controller_node",
                         log_dir=tmp_path)
    try:
        wait_for(lambda: not process.running(), STARTUP_S, message="the controller to exit")
    finally:
        result = stop(process)
    assert result.returncode != 0
    assert named in result.output, result.output


def test_allow_unlimited_effort_starts_with_no_limits(tmp_path):
    text = params_yaml().replace("effort_limits: [1.0e6, 1.0e6]",
                                 "effort_limits: []\n    allow_unlimited_effort: true")
    with controller(tmp_path, text) as process, RosTestNode("unlimited_probe") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        np.testing.assert_allclose(probe.step(HOLD), [0.0, 0.0])
        assert "effort limits [inf, inf]" in process.stderr()


def test_diagnostics_report_health_skips_and_the_lifecycle_state(tmp_path):
    text = params_yaml().replace("    joints:", "    diagnostics_period: 0.2\n    joints:", 1)
    with controller(tmp_path, text) as process, RosTestNode("operator") as ros:
        probe = Probe(ros)
        diagnostics = ros.subscribe(DiagnosticArray, "/diagnostics")
        probe.wait_for_controller(process)
        probe.step(HOLD)

        def status(predicate):
            def find():
                for array in reversed(diagnostics.messages):
                    for item in array.status:
                        values = {v.key: v.value for v in item.values}
                        if item.name.startswith("rbfntsm_controller") and predicate(item, values):
                            return item, values
                return None
            return wait_for(find, WAIT_S, message="a matching /diagnostics status")

        item, values = status(lambda item, values: values.get("control steps", "0") != "0")
        assert item.level == b"\x00" and item.message == "controlling"
        assert values["lifecycle state"] == "active" and float(values["state age [s]"]) >= 0
        glitch = joint_state(probe.stamp_ns + 5_000_000, {"joint_a": float("nan"),
                                                         "joint_b": 0.0})
        probe.states.publish(glitch)
        item, values = status(lambda item, values: values.get("skipped states") == "1")
        assert item.level == b"\x01" and "non-finite" in values["last skip"]


def test_a_status_of_an_oversized_trajectory_is_small(tmp_path):
    """The latched status of a rejected 10001-point trajectory carries no points."""
    with controller(tmp_path) as process, RosTestNode("status_probe") as ros:
        probe = Probe(ros)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        statuses = ros.subscribe(TrajectoryStatus, f"{NS}/trajectory_status", latched)
        probe.wait_for_controller(process)
        probe.step(HOLD)
        msg = JointTrajectoryMsg(joint_names=["joint_a", "joint_b"])
        msg.points = [JointTrajectoryPoint(positions=[0.1, -0.2]) for _ in range(10_001)]
        probe.trajectories.publish(msg)
        [status] = statuses.wait_for_count(1, WAIT_S)[-1:]
        assert not status.accepted and status.points == 10_001
        assert not status.trajectory.points
