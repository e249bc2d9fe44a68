"""controller_node over ROS 2, with reference_node and send_trajectory against it.

Each test starts the controller process with a 2-joint parameter file (an effort
PID, so every effort is ``kp * (q_d - q)`` and easy to predict) and talks to it from
an in-process node on this session's ROS domain. Waits poll with deadlines; every
process is stopped in ``finally``.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from controller_probe import (
    CONTROLLER,
    JOINTS,
    NS,
    PID,
    REFERENCE,
    SEND,
    STARTUP_S,
    WAIT_S,
    Probe,
    controller,
    joint_state,
    params_yaml,
    status_fields,
    trajectory_msg,
    write_params,
)
from rbfntsm_msgs.msg import LawState
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from rbfntsm_controller.conversions import stamp_to_ns
from rbfntsm_controller.nodes.controller_messages import StatePublishRate
from rbfntsm_controller.params import controller_params_from_yaml, load_controller_params

from ros_processes import RosTestNode, ros_env, start_node, stop, wait_for

pytestmark = pytest.mark.ros

def test_commands_in_joints_order_hold_and_live_retune(tmp_path):
    with controller(tmp_path) as process, RosTestNode("controller_probe") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        first = {"joint_a": 0.1, "joint_b": -0.2}
        np.testing.assert_allclose(probe.step(first), [0.0, 0.0])  # holds where it is
        moved = {"joint_a": 0.11, "joint_b": -0.22}
        effort = probe.step(moved)
        assert effort.shape == (2,)
        # joints order, not the message's: kp = (10, 1000), error = hold - q
        np.testing.assert_allclose(effort, [10.0 * -0.01, 1000.0 * 0.02], rtol=1e-9)
        state = probe.last_state()
        np.testing.assert_allclose(state["reference_position"], [0.1, -0.2])
        np.testing.assert_allclose(state["error"], [-0.01, 0.02], rtol=1e-9)
        np.testing.assert_allclose(state["effort"], effort)
        assert state["joints"] == list(JOINTS) and state["speed_scaling_factor"] == 1.0

        # the parameters in effect, latched on ~/parameters (what a recorder stores)
        [initial] = probe.parameters.wait_for_count(1)
        assert controller_params_from_yaml(initial.data, "~/parameters") == \
            load_controller_params(tmp_path / "controller.yaml")

        # live retune: accepted gains act on the next step, and are published
        assert probe.set_parameters(pid__kp=[20.0, 1000.0]) == [(True, "")]
        np.testing.assert_allclose(probe.step(moved), [20.0 * -0.01, 1000.0 * 0.02], rtol=1e-9)
        retuned = probe.parameters.wait_for_count(2)[-1]
        assert controller_params_from_yaml(retuned.data, "~/parameters")["pid.kp"] == \
            (20.0, 1000.0)
        # refused with the reason; the running gains stay
        for values, reason in [
            ({"pid__kp": [1.0]}, "'pid.kp' must have 2 values"),
            ({"pid__kp": [-1.0, 1.0]}, "'pid.kp' values must be > 0"),
            ({"pid__kp": "high"}, "Wrong parameter type"),
            ({"law": "ctc"}, "law 'ctc' needs parameter 'ctc.kp'"),
            ({"state_timeout": 1e9}, "read-only parameter: state_timeout"),
            ({"effort_limits": [1e12, 1e12]}, "read-only parameter: effort_limits"),
            ({"joints": ["joint_a"]}, "read-only parameter: joints"),
            ({"command_topic": "/elsewhere"}, "read-only parameter: command_topic"),
        ]:
            [(successful, why)] = probe.set_parameters(**values)
            assert not successful and reason in why, (values, why)
        np.testing.assert_allclose(probe.step(moved), [20.0 * -0.01, 1000.0 * 0.02], rtol=1e-9)

        # a non-finite torque: zero effort, then the next state is held
        assert probe.set_parameters(pid__kp=[1e308, 1e308]) == [(True, "")]
        np.testing.assert_array_equal(probe.step({"joint_a": 10.0, "joint_b": -10.0}), [0, 0])
        np.testing.assert_array_equal(probe.step({"joint_a": 1.0, "joint_b": 2.0}), [0, 0])
        np.testing.assert_allclose(probe.last_state()["reference_position"], [1.0, 2.0])

        # bad joint states are skipped with the reason (one at a time: the controller
        # keeps only the newest state)
        count, last_stamp = len(probe.commands), probe.stamp_ns
        for publish, reason in [
            (lambda: probe.publish_state({"joint_a": 0.1}), "lacks joints ['joint_b']"),
            (lambda: probe.publish_state({"joint_a": float("nan"), "joint_b": 0.0}),
             "non-finite positions or velocities"),
            (lambda: probe.states.publish(joint_state(last_stamp, {"joint_a": 1.0,
                                                                   "joint_b": 2.0})),
             "does not advance"),
        ]:
            publish()
            wait_for(lambda reason=reason: reason in process.stderr(), WAIT_S, message=reason)
        probe.step({"joint_a": 1.0, "joint_b": 2.0})
        assert len(probe.commands) == count + 1
        probe.last_state()  # of the good state
    assert "non-finite torque" in process.output()


def test_controller_state_at_state_publish_rate_and_a_law_state_every_step(tmp_path):
    """50 Hz of the probe's 100 Hz stamps (period 0.01 s): every other controller state;
    a law state, stamped, for every command (what replay reads to know the steps)."""
    with controller(tmp_path, params_yaml(state_publish_rate=50.0)) as process, \
            RosTestNode("controller_probe") as ros:
        probe = Probe(ros)
        law_states = probe._subscribe(LawState, f"{NS}/law_state")
        probe.wait_for_controller(process)
        for k in range(20):
            probe.step({"joint_a": 0.1 + 0.001 * k, "joint_b": -0.2})
        wait_for(lambda: len(law_states) == len(probe.commands), WAIT_S,
                 message="a law state for every command")
        stamps = [stamp_to_ns(msg.header.stamp) for msg in law_states.messages]
        publish_rate = StatePublishRate(50.0, 0.01)
        expected = [stamp for stamp in stamps if publish_rate.due(stamp)]
        assert 10 <= len(expected) <= len(stamps) // 2 + 1
        wait_for(lambda: len(probe.controller_state) >= len(expected), WAIT_S,
                 message="the controller states")
        assert [stamp_to_ns(msg.header.stamp) for msg in probe.controller_state.messages] == \
            expected


def test_trajectory_status_and_the_tools(tmp_path):
    with controller(tmp_path) as process, RosTestNode("trajectory_probe") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        status = probe.send(trajectory_msg(["joint_b", "joint_a"],
                                           [(0.5, [0.1, 0.2]), (1.0, [0.3, 0.4])]))
        assert status["accepted"] and status["reason"] == ""
        assert status["joints"] == list(JOINTS) and status["points"] == 2
        assert status["duration"] == 1.0 and status["start_ns"] == status["stamp_ns"]
        for msg, reason in [
            (trajectory_msg(["joint_a", "joint_c"], [(1.0, [0.0, 0.0])]),
             "unknown joints ['joint_c']"),
            (trajectory_msg(JOINTS, [(1.0, [0.0, 0.0]), (1.0, [0.1, 0.1])]), "strictly increasing"),
            # stamped 1 s after the epoch: long over
            (trajectory_msg(JOINTS, [(1.0, [0.0, 0.0])], stamp_ns=10**9), "in the past"),
        ]:
            status = probe.send(msg)
            assert not status["accepted"] and reason in status["reason"], status

        # send_trajectory: a file, the command line, a rejection, a bad file
        good = tmp_path / "good.yaml"
        good.write_text("joint_names: [joint_a, joint_b]\n"
                        "points: [{time_from_start: 1.0, positions: [0.5, 0.5]}]\n")
        runs = {
            "file": [str(good), "--topic"],
            "points": ["--topic", "--joints", "joint_a", "joint_b", "--point", "0.5", "0.1",
                       "-0.2", "--velocities", "0", "0", "--point", "1.0", "0.2", "-0.3"],
            "rejected": ["--topic", "--joints", "joint_a", "joint_z", "--point", "1.0", "0.1",
                         "0.2"],
            "bad file": [str(tmp_path / "missing.yaml")],
        }
        # all at once on the topic (goals would preempt each other), with reference_node
        # (the paper trajectory, then exit): each sender must tell its own verdict from
        # the others'
        count = len(probe.status)
        reference = start_node([*REFERENCE, "--ros-args", "-p", "joints:=[joint_a, joint_b]",
                                "-p", "duration:=2.0", "-p", "end_at_rest:=true"],
                               name="reference_node", log_dir=tmp_path)
        started = {name: subprocess.Popen(SEND + argv + ["--timeout", str(WAIT_S)],
                                          env=ros_env(), stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True)
                   for name, argv in runs.items()}
        done = {}
        try:
            for name, sender in started.items():
                stdout, stderr = sender.communicate(timeout=STARTUP_S + WAIT_S)
                done[name] = subprocess.CompletedProcess(sender.args, sender.returncode,
                                                         stdout, stderr)
            wait_for(lambda: not reference.running(), STARTUP_S,
                     message=lambda: f"reference_node to exit\n{reference.output()}")
        finally:
            for sender in started.values():
                sender.kill()
                sender.wait()
            result = stop(reference)
        assert done["file"].returncode == 0, done["file"]
        assert "accepted: 1 points over 1.0 s" in done["file"].stdout
        assert done["points"].returncode == 0, done["points"]
        assert "accepted: 2 points" in done["points"].stdout
        assert done["rejected"].returncode == 1, done["rejected"]
        assert "rejected: unknown joints ['joint_z']" in done["rejected"].stderr
        assert done["bad file"].returncode == 2
        assert "cannot read trajectory file" in done["bad file"].stderr
        assert result.returncode == 0, result.output
        statuses = [status_fields(m) for m in probe.status.wait_for_count(count + 4)[count:]]
        [paper] = [s for s in statuses if s["points"] == 12]  # 11 and the stop
        assert paper["accepted"] and paper["duration"] == 3.0  # 2 s, then the 1 s stop
    assert "trajectory accepted: 12 points over 3.000 s" in process.output()


def test_trajectories_start_on_sim_time(tmp_path):
    process = start_node([*CONTROLLER, "--ros-args", "--params-file",
                          str(write_params(tmp_path, params_yaml())),
                          "-p", "use_sim_time:=true"],
                         name="controller_node", log_dir=tmp_path)
    try:
        with RosTestNode("clock_probe") as ros:
            probe = Probe(ros)
            probe.wait_for_controller(process)
            msg = trajectory_msg(JOINTS, [(1.0, [0.0, 0.0])])
            status = probe.send(msg)  # no /clock yet: the start is unknown
            assert not status["accepted"] and "clock has not started" in status["reason"]
            clock = ros.publisher(Clock, "/clock")
            ros.wait_for_subscribers(clock)

            def stamped_on_sim_time() -> bool:
                # /clock is best effort for rclpy's time source: publish until it is heard
                clock.publish(Clock(clock=Time(sec=100)))
                return probe.send(msg)["stamp_ns"] == 100 * 10**9

            wait_for(stamped_on_sim_time, WAIT_S, message="a status stamped with the sim time")
            assert status_fields(probe.status.messages[-1])["start_ns"] == 100 * 10**9
    finally:
        stop(process)


def test_state_timeout_publishes_zero_once_and_resumes(tmp_path):
    with controller(tmp_path, params_yaml(state_timeout=0.3)) as process, \
            RosTestNode("timeout_probe") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.stream_until_effort()
        count = len(probe.commands)
        # no more states: after state_timeout (0.3 s), one zero command
        wait_for(lambda: len(probe.commands) > count, WAIT_S, message="the timeout's command")
        np.testing.assert_array_equal(probe.commands.messages[-1].data, [0.0, 0.0])
        with contextlib.suppress(TimeoutError):  # and only one, however long it waits
            wait_for(lambda: len(probe.commands) > count + 1, 1.0)
        assert len(probe.commands) == count + 1
        # states again: the trajectory and TDE memory were reset, it holds the new position
        np.testing.assert_allclose(probe.step({"joint_a": 0.5, "joint_b": -0.5}), [0.0, 0.0])
        np.testing.assert_allclose(probe.last_state()["reference_position"], [0.5, -0.5])
    assert "state_timeout 0.3 s" in process.output()
    assert "joint states are back" in process.output()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_publishes_zero_effort_then_exits(tmp_path, sig):
    with controller(tmp_path) as process, RosTestNode("stop_probe") as ros:
        probe = Probe(ros)
        probe.wait_for_controller(process)
        probe.stream_until_effort()
        count = len(probe.commands)
        result = stop(process, sig)
        assert result.returncode == 0 and not result.killed, result.output
        probe.commands.wait_for_count(count + 1)
        np.testing.assert_array_equal(probe.commands.messages[-1].data, [0.0, 0.0])
    assert "stopped with zero effort" in result.stderr


NTSMC = """
    law: ntsmc
    lambda: [1.0, 1.0]
    mbar: [1.0, 1.0]
    ntsmc: {k_sw: [1.0, 1.0]}
"""


@pytest.mark.parametrize("text, named", [
    (params_yaml(NTSMC.replace("lambda: [1.0, 1.0]", "lambda: [1.1]")),
     "'lambda' must have 2 values"),
    (params_yaml(PID + "    period: 1\n"), "'period'"),
    (params_yaml(NTSMC.replace("    ntsmc: {k_sw: [1.0, 1.0]}\n", "")),
     "needs parameter 'ntsmc.k_sw'"),
    (params_yaml(NTSMC + "    acceleration_filter: -1.0\n"), "acceleration_filter"),
    (params_yaml(PID, state_timeout=0.0), "'state_timeout' must be > 0"),
    (params_yaml(PID + "    effort_limit: [50.0, 50.0]\n"), "unknown parameter(s) for node "
     "'rbfntsm_controller': effort_limit"),
    (params_yaml(PID + "    gains: {joint_a: {p: 1.0}}\n"), "gains.joint_a.p"),
    (params_yaml(PID).replace("effort_limits: [1.0e6, 1.0e6]", "effort_limits: []"),
     "no effort limit for joint(s) ['joint_a', 'joint_b']"),
], ids=["length", "type", "missing", "law check", "node setting", "typo", "a JTC key",
        "no effort limits"])
def test_invalid_parameters_exit_non_zero_naming_the_parameter(tmp_path, text, named):
    process = start_node([*CONTROLLER, "--ros-args", "--params-file",
                          str(write_params(tmp_path, text))],
                         name="controller_node", log_dir=tmp_path)
    try:
        wait_for(lambda: not process.running(), STARTUP_S, message="the controller to exit")
    finally:
        result = stop(process)
    assert result.returncode == 1, result.output
    assert named in result.stderr, result.stderr
    assert "Traceback" not in result.output


def test_reference_node_waits_for_every_subscription_it_is_told_of(tmp_path):
    """wait_for_subscribers: 2 (the controller and a recorder): with one subscription it
    does not publish (and gives up after match_timeout), with two both get the message."""
    topic = "/reference_test/joint_trajectory"
    args = ["--ros-args", "-p", "joints:=[joint_a]", "-p", f"topic:={topic}",
            "-p", "wait_for_node:=''", "-p", "wait_for_subscribers:=2"]
    with RosTestNode("reference_subscribers") as ros:
        first = ros.subscribe(JointTrajectoryMsg, topic)
        lonely = start_node([*REFERENCE, *args, "-p", "match_timeout:=3.0"],
                            name="reference_node", log_dir=tmp_path / "one")
        try:
            wait_for(lambda: not lonely.running(), STARTUP_S + 3.0,
                     message="reference_node to give up")
        finally:
            result = stop(lonely)
        assert result.returncode == 1, result.output
        assert ("a subscriber (2 subscriptions in all, 1 matched) did not subscribe to "
                f"{topic} within 3.0 s") in result.stderr
        assert len(first) == 0
        second = ros.subscribe(JointTrajectoryMsg, topic)
        reference = start_node([*REFERENCE, *args], name="reference_node",
                               log_dir=tmp_path / "two")
        try:
            first.wait_for_count(1)
            second.wait_for_count(1)
            wait_for(lambda: not reference.running(), STARTUP_S,
                     message="reference_node to exit")
        finally:
            result = stop(reference)
        assert result.returncode == 0, result.output
        assert list(first.messages[0].joint_names) == ["joint_a"]


@pytest.mark.parametrize("args, logged", [
    (["-p", "trajectory:=/nowhere/trajectory.yaml"], "cannot publish a reference: "),
    (["-p", "joints:=[joint_a]", "-p", "topic:=/nobody/joint_trajectory",
      "-p", "match_timeout:=0.5"],
     "rbfntsm_controller_intake did not subscribe to /nobody/joint_trajectory within 0.5 s"),
], ids=["bad trajectory", "nobody subscribed"])
def test_reference_node_failures_exit_1(tmp_path, args, logged):
    process = start_node([*REFERENCE, "--ros-args", *args], name="reference_node",
                         log_dir=tmp_path)
    try:
        wait_for(lambda: not process.running(), STARTUP_S, message="reference_node to exit")
    finally:
        result = stop(process)
    assert result.returncode == 1, result.output
    assert logged in result.stderr and "Traceback" not in result.output
