"""plant_node over ROS 2: rate, command mapping, bad commands, timeout, the exclusive
claim of the command topic, lockstep.

Each test starts ``plant_node`` as ``ros2 run`` would (the installed executable) in
this run's ROS domain and talks to it from an in-process probe node. Waits poll
with deadlines; the plant is stopped (SIGINT, then SIGKILL) in ``finally``.
"""

from __future__ import annotations

import math
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from arm_sim.node_processes import resolve_executable
from arm_sim.nodes.plant_node import DIVERGED_EXIT_CODE
from arm_sim.plant.config import build_plant, plant_settings

from ros_processes import ros_env, session_domain_id

pytestmark = pytest.mark.ros

STARTUP_S = 30.0
"""Deadline for a node to come up (Python + Pinocchio start-up on a busy machine)."""


class State(NamedTuple):
    received: float  # time.monotonic()
    stamp_ns: int
    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class Probe:
    """An in-process node: records /joint_states, publishes commands, spins with deadlines."""

    def __init__(self, on_state: Callable[[Probe, State], None] | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=session_domain_id(),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("plant_probe", context=self.context)
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.states: list[State] = []
        self._on_state = on_state
        self.commands = self.node.create_publisher(Float64MultiArray,
                                                   "/effort_controller/commands", reliable)
        self.subscription = self.node.create_subscription(JointState, "/joint_states",
                                                          self._record, reliable)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _record(self, msg: JointState) -> None:
        state = State(time.monotonic(), msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                      tuple(msg.name), np.array(msg.position), np.array(msg.velocity),
                      np.array(msg.effort))
        self.states.append(state)
        if self._on_state is not None:
            self._on_state(self, state)

    def send(self, *values: float) -> None:
        self.commands.publish(Float64MultiArray(data=[float(v) for v in values]))

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Plant:
    """plant_node as a child process, its output in a log file."""

    def __init__(self, log_path: Path, **parameters: object) -> None:
        arguments = []
        for name, value in parameters.items():
            text = str(value).lower() if isinstance(value, bool) else repr(value) \
                if not isinstance(value, str) else value
            arguments += ["-p", f"{name}:={text}"]
        self.log_path = log_path
        self._log = open(log_path, "wb")
        env = ros_env({"RCUTILS_COLORIZED_OUTPUT": "0"})
        self.process = subprocess.Popen(
            [str(resolve_executable("arm_sim", "plant_node")), "--ros-args", *arguments],
            stdout=self._log, stderr=subprocess.STDOUT, env=env)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait(self, timeout: float) -> int | None:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            if self.wait(10.0) is None:
                self.process.kill()
                self.process.wait()
        self._log.close()
        return self.process.returncode


@pytest.fixture
def probe():
    node = Probe()
    try:
        yield node
    finally:
        node.close()


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_joint_states_flow_in_order_at_the_configured_rate(probe, tmp_path, rate):
    # Behaviour only: the stream flows, in order, with the arm's joints and no torque.
    # How close to ``rate`` it keeps is a benchmark figure, not a test (a busy machine
    # skips ticks: 93 Hz for 100 once, 584 for 1000): benchmarks/full_stack.py and
    # docs/benchmarks.md.
    plant = Plant(tmp_path / "plant.log", rate=rate)
    try:
        assert probe.spin_until(lambda: probe.states, STARTUP_S), plant.log()
        start = len(probe.states)
        assert probe.spin_until(lambda: len(probe.states) >= start + 20, 30.0), plant.log()
        window = probe.states[start:]
    finally:
        assert plant.stop() == 0, plant.log()
    stamps = np.array([s.stamp_ns for s in window])
    assert (np.diff(stamps) > 0).all(), "stamps must advance"
    state = window[-1]
    assert state.name == ("joint1", "joint2")
    assert state.position.shape == state.velocity.shape == state.effort.shape == (2,)
    assert (state.effort == 0).all()  # no command: no torque


def model_prediction(steps: int, effort_model_order: np.ndarray, rate: float
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q, dq) of states 0..steps-1 with the effort held from state 0 on."""
    simulator = build_plant(plant_settings({"rate": rate}))
    states = []
    for _ in range(steps):
        measured = simulator.measure()
        states.append((measured.position, measured.velocity))
        simulator.step(effort_model_order, 1 / rate)
    return states


def test_lockstep_applies_commands_in_joint_order_as_the_model_predicts(tmp_path):
    # The plant's `joints` lists joint2 first, so data[0] drives joint2 (the model,
    # and /joint_states, keep URDF order joint1, joint2).
    torque = 3.0

    def answer(node: Probe, state: State) -> None:
        node.send(torque, 0.0)

    probe = Probe(on_state=answer)
    plant = Plant(tmp_path / "plant.log", joints=["joint2", "joint1"], lockstep=True,
                  stop_after=0.1, wait_for_subscribers=2)
    second: list[Node] = []
    try:
        # The plant subscribes commands; a stray command before state 0 must be
        # ignored, and no state may come while only one subscriber listens.
        assert probe.spin_until(lambda: probe.commands.get_subscription_count() > 0, STARTUP_S), \
            plant.log()
        probe.send(-50.0, 50.0)
        probe.spin_for(0.5)
        assert probe.states == [], "published before wait_for_subscribers were there"
        extra = Node("second_subscriber", context=probe.context)
        extra.create_subscription(JointState, "/joint_states", lambda msg: None, 10)
        probe.executor.add_node(extra)
        second.append(extra)
        assert probe.spin_until(lambda: plant.process.poll() is not None, STARTUP_S)
        assert plant.process.returncode == 0, plant.log()
    finally:
        plant.stop()
        for node in second:
            node.destroy_node()
        probe.close()
    stamps = [s.stamp_ns for s in probe.states]
    assert stamps == [k * 10_000_000 for k in range(10)]  # stop_after 0.1 s: states 0..9
    predicted = model_prediction(10, np.array([0.0, torque]), rate=100.0)
    for state, (q, dq) in zip(probe.states, predicted, strict=True):
        assert state.name == ("joint1", "joint2")
        np.testing.assert_array_equal(state.position, q)  # same code, same steps: exact
        np.testing.assert_array_equal(state.velocity, dq)
    np.testing.assert_array_equal(probe.states[-1].effort, [0.0, torque])
    # torque on joint2 accelerates joint2 forward (joint1 follows through the coupling)
    assert probe.states[-1].velocity[1] > 0
    swapped = model_prediction(10, np.array([torque, 0.0]), rate=100.0)
    assert not np.allclose(probe.states[-1].position, swapped[-1][0])


def test_bad_commands_are_dropped_and_the_previous_one_kept(probe, tmp_path):
    plant = Plant(tmp_path / "plant.log", command_timeout=30.0)
    good = np.array([0.5, -0.25])
    try:
        assert probe.spin_until(lambda: probe.states, STARTUP_S), plant.log()
        probe.send(*good)
        assert probe.spin_until(lambda: np.array_equal(probe.states[-1].effort, good), 5.0)
        probe.send(1.0, 2.0, 3.0)          # wrong length
        probe.send(math.nan, 0.0)          # non-finite
        probe.send(0.0, math.inf)
        before = len(probe.states)
        probe.spin_for(0.5)
        after = probe.states[before:]
    finally:
        assert plant.stop() == 0
    assert len(after) >= 5, "the plant stopped publishing"  # 50 at 100 Hz: a count, not a rate
    for state in after:
        np.testing.assert_array_equal(state.effort, good)
    log = plant.log()
    assert "command dropped: 3 values for 2 joints" in log
    assert "command dropped: non-finite values" in log


def test_command_timeout_applies_zero_effort_then_resumes(probe, tmp_path):
    plant = Plant(tmp_path / "plant.log", command_timeout=0.3)
    command = np.array([1.0, 0.5])
    try:
        assert probe.spin_until(lambda: probe.states, STARTUP_S), plant.log()
        probe.send(*command)
        assert probe.spin_until(lambda: np.array_equal(probe.states[-1].effort, command), 5.0)
        sent = time.monotonic()
        assert probe.spin_until(lambda: not probe.states[-1].effort.any(), 5.0)
        silent = time.monotonic() - sent
        probe.send(*command)
        assert probe.spin_until(lambda: np.array_equal(probe.states[-1].effort, command), 5.0)
    finally:
        assert plant.stop() == 0
    assert silent >= 0.25  # 0.3 s of command_timeout, measured from after the send
    assert "no command for" in plant.log() and "applying zero effort" in plant.log()


class Intruder:
    """A second node publishing on the command topic, from the probe's context."""

    def __init__(self, probe: Probe, *values: float) -> None:
        self._probe = probe
        self.node = Node("intruder", context=probe.context)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.commands = self.node.create_publisher(Float64MultiArray,
                                                   "/effort_controller/commands", reliable)
        message = Float64MultiArray(data=[float(v) for v in values])
        self.sent = 0

        def publish() -> None:
            self.commands.publish(message)
            self.sent += 1

        self.node.create_timer(0.02, publish)  # 50 Hz, whatever the plant answers
        probe.executor.add_node(self.node)

    def leave(self) -> None:
        self._probe.executor.remove_node(self.node)
        self.node.destroy_node()


def follow_a_command_then_meet_an_intruder(probe: Probe, plant: Plant, command: np.ndarray,
                                           foreign: np.ndarray) -> tuple[Intruder, list[State]]:
    """The probe's command applied, then an intruder publishing ``foreign`` until the plant
    has logged its name; the intruder (still there) and the states published meanwhile."""
    assert probe.spin_until(lambda: probe.states, STARTUP_S), plant.log()
    probe.send(*command)
    assert probe.spin_until(lambda: np.array_equal(probe.states[-1].effort, command), 5.0), \
        plant.log()
    intruder = Intruder(probe, *foreign)
    before = len(probe.states)
    # The refusal is logged with the publishing nodes (names reach the graph after the
    # publisher matches: the plant looks again once a second while it refuses).
    assert probe.spin_until(lambda: "/intruder" in plant.log() and intruder.sent >= 50, 10.0), \
        plant.log()
    return intruder, probe.states[before:]


def test_a_second_command_publisher_is_refused_then_commands_are_accepted_again(probe, tmp_path):
    plant = Plant(tmp_path / "plant.log", command_timeout=0.3)
    command, foreign, again = np.array([1.0, 0.5]), np.array([-9.0, 9.0]), np.array([0.25, 0.5])
    try:
        intruder, during = follow_a_command_then_meet_an_intruder(probe, plant, command, foreign)
        intruder.leave()

        def accepted() -> bool:  # sent on, as a controller does, until the plant unmatched it
            probe.send(*again)
            return np.array_equal(probe.states[-1].effort, again)

        assert probe.spin_until(accepted, 10.0), plant.log()
    finally:
        assert plant.stop() == 0, plant.log()
    assert len(during) >= 10, "the plant stopped publishing"  # >= 1 s at 100 Hz: not a rate
    assert not any(np.array_equal(state.effort, foreign) for state in during)
    # the probe's command until command_timeout, then zero effort: nothing else
    efforts = {tuple(state.effort) for state in during}
    assert efforts <= {tuple(command), (0.0, 0.0)}, efforts
    np.testing.assert_array_equal(during[-1].effort, [0.0, 0.0])
    log = plant.log()
    assert "refusing commands: 2 publishers on /effort_controller/commands" in log
    refused = [line for line in log.splitlines() if "command refused" in line]
    assert refused and any("/intruder" in line and "/plant_probe" in line for line in refused)
    assert "accepting commands again: 1 publisher(s) on /effort_controller/commands " \
           "(/plant_probe)" in log


def test_command_timeout_0_holds_the_last_command_the_intruder_refused(probe, tmp_path):
    plant = Plant(tmp_path / "plant.log", command_timeout=0.0)
    command, foreign = np.array([1.0, 0.5]), np.array([-9.0, 9.0])
    try:
        intruder, during = follow_a_command_then_meet_an_intruder(probe, plant, command, foreign)
        intruder.leave()
    finally:
        assert plant.stop() == 0, plant.log()
    assert len(during) >= 50, "the plant stopped publishing"  # longer than the 0.5 s default
    for state in during:  # no timeout: the last accepted command, as a JGEC would hold it
        np.testing.assert_array_equal(state.effort, command)
    log = plant.log()
    assert "command_timeout 0: the last command is held until a new one comes" in log
    assert "no command for" not in log


def test_lockstep_watchdog_republishes_an_unanswered_state(tmp_path):
    answered: set[int] = set()
    seen: list[int] = []

    def answer_from_the_second_copy(node: Probe, state: State) -> None:
        # Ignore the first copy of state 0 (as if lost); answer each stamp once,
        # skipping duplicates as the controller does.
        seen.append(state.stamp_ns)
        if (state.stamp_ns == 0 and seen.count(0) == 1) or state.stamp_ns in answered:
            return
        answered.add(state.stamp_ns)
        node.send(0.0, 0.0)

    probe = Probe(on_state=answer_from_the_second_copy)
    plant = Plant(tmp_path / "plant.log", lockstep=True, lockstep_watchdog=0.3, stop_after=0.05)
    try:
        assert probe.spin_until(lambda: plant.process.poll() is not None, STARTUP_S)
        assert plant.process.returncode == 0, plant.log()
    finally:
        plant.stop()
        probe.close()
    assert seen == [0, 0, 10_000_000, 20_000_000, 30_000_000, 40_000_000]
    assert "publishing it again" in plant.log()
    assert "stop_after reached: 5 states" in plant.log()


def test_a_diverged_arm_ends_the_node_with_exit_code_3(tmp_path):
    plant = Plant(tmp_path / "plant.log", initial_velocity=[1e200, 1e200], wait_for_subscribers=0)
    try:
        code = plant.wait(STARTUP_S)
    finally:
        plant.stop()
    assert code == DIVERGED_EXIT_CODE == 3, plant.log()
    assert "the arm diverged (non-finite state)" in plant.log()


def test_the_clock_source_does_not_follow_its_own_clock(tmp_path):
    # Launch files often set use_sim_time on every node: the plant publishing /clock
    # must not also subscribe to it (each subscriber costs the publish of every step).
    probe = Probe()
    plant = Plant(tmp_path / "plant.log", lockstep=True, publish_clock=True, use_sim_time=True)
    try:
        def clock_endpoints() -> tuple[list[str], list[str]] | None:
            node = probe.node
            writers = [i.node_name for i in node.get_publishers_info_by_topic("/clock")]
            readers = [i.node_name for i in node.get_subscriptions_info_by_topic("/clock")]
            return (writers, readers) if "plant_node" in writers else None
        assert probe.spin_until(lambda: clock_endpoints() is not None, STARTUP_S), plant.log()
        probe.spin_for(0.5)  # a subscription made at start-up would be on the graph by now
        writers, readers = clock_endpoints() or ([], [])
        assert "plant_node" in writers and "plant_node" not in readers, readers
        assert "use_sim_time ignored" in plant.log()
    finally:
        plant.stop()
        probe.close()
