"""recorder_node killed or out of disk in the middle of a 1 kHz run of the whole stack.

The stack is the Panda of ``config/panda.yaml`` (7 joints, plant at 1 kHz wall clock,
controller, every default topic recorded) tracking the demo trajectory. A witness in
the test process takes the header stamp of every joint state the plant publishes;
the bag is compared with it. ``kill -9`` gives the recorder no chance to close the
bag: what was on disk must be read (and reindexed) as it is, at most the last second
missing, and replay through a fresh controller must give the recorded efforts to
the last bit. A full disk is a file size limit (``RLIMIT_FSIZE``) on the recorder
process: the kernel refuses its writes (EFBIG; a full disk gives ENOSPC, the same
OSError path) without root or a tmpfs; the recorder must say so and exit, the control
loop must go on.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from rbfntsm_controller.bags import bag_info, read_bag, read_bag_raw
from rbfntsm_controller.cli import rbfntsm_bag_reindex, rbfntsm_replay, rbfntsm_report

from ros_processes import (
    REPO,
    NodeProcess,
    RosTestNode,
    node_command,
    start_node,
    stop,
    wait_for,
)

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg  # noqa: E402

from rbfntsm_controller.nodes.trajectory_messages import trajectory_to_msg  # noqa: E402
from rbfntsm_controller.trajectory_file import load_trajectory_file  # noqa: E402

CONFIG = REPO / "config" / "panda.yaml"
TRAJECTORY = REPO / "config" / "trajectories" / "panda_demo.yaml"
RUN_S = 4.0
"""Joint states (by their stamps) before the recorder is killed."""
MAX_LOSS_NS = 1_000_000_000
STORAGES = ["mcap", "sqlite3"]
RELIABLE_1000 = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp_ns(data: bytes) -> int:
    """Header stamp of a CDR message that starts with a std_msgs/Header."""
    return (int.from_bytes(data[4:8], "little", signed=True) * 1_000_000_000
            + int.from_bytes(data[8:12], "little"))


class Stack:
    """The running stack and the witness's view of it."""

    def __init__(self, ros: RosTestNode, recorder: NodeProcess, controller: NodeProcess,
                 plant: NodeProcess, states: object, commands: object) -> None:
        self.ros, self.recorder, self.controller, self.plant = ros, recorder, controller, plant
        self.states, self.commands = states, commands

    def state_stamps(self) -> list[int]:
        return [stamp_ns(data) for data in self.states.messages]  # type: ignore[attr-defined]

    def stamped_span_s(self) -> float:
        stamps = self.state_stamps()
        return (stamps[-1] - stamps[0]) * 1e-9 if stamps else 0.0


@contextmanager
def panda_stack(tmp_path: Path, *recorder_params: str,
                recorder_limit: Callable[[], None] | None = None) -> Iterator[Stack]:
    """Recorder and controller, then (once both listen) the plant; the trajectory sent."""
    params = ["--ros-args", "--params-file", str(CONFIG)]
    recorder_cmd = node_command("rbfntsm_controller", "recorder_node",
                                "rbfntsm_controller.nodes.recorder_node")
    recorder = start_node(
        [*recorder_cmd, "--ros-args", "-p", f"output:={tmp_path / 'bag'}",
         *(arg for p in recorder_params for arg in ("-p", p))],
        name="recorder", log_dir=tmp_path, preexec_fn=recorder_limit)
    nodes = [recorder]
    try:
        controller = start_node(node_command("rbfntsm_controller", "controller_node",
                                             "rbfntsm_controller.nodes.controller_node")
                                + params, name="controller", log_dir=tmp_path)
        nodes.append(controller)
        with RosTestNode("crash_witness") as ros:
            states = ros.subscribe(JointState, "/joint_states", RELIABLE_1000, raw=True)
            commands = ros.subscribe(Float64MultiArray, "/effort_controller/commands",
                                     RELIABLE_1000, raw=True)
            reference = ros.publisher(JointTrajectoryMsg, "/rbfntsm_controller/joint_trajectory",
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))

            def listening(topic: str, node: str) -> bool:
                return any(info.node_name == node
                           for info in ros.node.get_subscriptions_info_by_topic(topic))

            # Every command must be recorded with the state it answers, from the first:
            # the recorder has the controller's latched parameters (its endpoints are
            # matched), and the plant starts only once the controller, the recorder and
            # this witness subscribe to its states (else, on a busy machine, the
            # controller answered a second of states the recorder never got).
            wait_for(lambda: listening("/rbfntsm_controller/joint_trajectory",
                                       "rbfntsm_controller_intake")
                     and listening("/joint_states", "recorder")
                     and "stored the parameters from /rbfntsm_controller/parameters"
                     in recorder.output(), 60.0,
                     message=lambda: f"controller and recorder\n{recorder.output()}")
            plant = start_node([*node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node"),
                                *params, "-p", "wait_for_subscribers:=3"],
                               name="plant", log_dir=tmp_path)
            nodes.append(plant)
            states.wait_for_count(1, timeout=60.0)
            ros.wait_for_subscribers(reference, count=2, timeout=20.0)
            reference.publish(trajectory_to_msg(load_trajectory_file(TRAJECTORY), 0))
            yield Stack(ros, recorder, controller, plant, states, commands)
    finally:
        for node in reversed(nodes):
            stop(node, signal.SIGINT, timeout=20.0)


@pytest.mark.parametrize("storage", STORAGES)
def test_sigkill_loses_at_most_a_second_and_the_rest_replays_exactly(
        tmp_path: Path, storage: str, capsys: pytest.CaptureFixture[str]) -> None:
    with panda_stack(tmp_path, f"storage:={storage}") as stack:
        wait_for(lambda: stack.stamped_span_s() >= RUN_S, 120.0,
                 message=lambda: f"{RUN_S} s of joint states ({stack.stamped_span_s():.2f})")
        killed_ns = time.time_ns()
        os.killpg(stack.recorder.pid, signal.SIGKILL)
        result = stop(stack.recorder)
        witnessed = stack.state_stamps()
    assert result.returncode == -signal.SIGKILL, result.output

    bag = tmp_path / "bag"
    assert not (bag / "metadata.yaml").exists()            # it never closed
    info = bag_info(bag)
    assert info.recovery is not None and info.storage == storage
    recorded = [stamp_ns(m.data) for m in read_bag_raw(bag, ["/joint_states"])]
    assert len(recorded) > 1000
    # every state published up to a second before the kill is in the bag, none twice
    kept = set(recorded)
    assert len(kept) == len(recorded)
    due = [s for s in witnessed if recorded[0] <= s <= killed_ns - MAX_LOSS_NS]
    missing = [s for s in due if s not in kept]
    lost_s = (killed_ns - max(m.timestamp_ns for m in read_bag(bag, ["/joint_states"]))) * 1e-9
    with capsys.disabled():  # the figure, for docs/benchmarks.md (-s shows it)
        print(f"\n{storage}: {len(recorded)} states kept, the last {lost_s:.3f} s before the "
              f"kill lost, {len(due)} due all kept; {info.recovery.describe()}")
    assert not missing, f"{len(missing)} states older than 1 s before the kill are missing"

    capsys.readouterr()
    assert rbfntsm_replay.main([str(bag), "--json"]) == 0
    replay = json.loads(capsys.readouterr().out)
    assert replay["within_tolerance"] and replay["max_abs"] == [0.0] * 7, replay
    assert replay["paired"] > 100      # how many: the load of the machine (not a rate check)
    assert any("was not closed" in note for note in replay["notes"])

    assert rbfntsm_report.main([str(bag), "--json"]) == 0
    assert "was not closed" in capsys.readouterr().err

    assert rbfntsm_bag_reindex.main([str(bag)]) == 0
    assert "reindexed" in capsys.readouterr().out
    with Reader(bag) as reader:                              # any rosbag2 reader now
        assert reader.message_count == info.message_count


@pytest.mark.parametrize("storage", STORAGES)
def test_a_full_disk_stops_the_recorder_not_the_control_loop(tmp_path: Path,
                                                             storage: str) -> None:
    limit = 4_000_000   # about 2 s of this stack's topics

    def file_size_limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    with panda_stack(tmp_path, f"storage:={storage}", recorder_limit=file_size_limit) as stack:
        wait_for(lambda: not stack.recorder.running(), 120.0,
                 message=lambda: f"the recorder to stop\n{stack.recorder.output()}")
        result = stop(stack.recorder)
        answered = len(stack.commands)   # type: ignore[arg-type]
        # the controller goes on answering the plant without its recorder
        wait_for(lambda: len(stack.commands) > answered + 500, 60.0,  # type: ignore[arg-type]
                 message="commands after the recorder stopped")
        assert stack.controller.running() and stack.plant.running()
    assert result.returncode == 1, result.output
    assert "recording stopped" in result.output and "cannot write bag" in result.output
    assert "Traceback" not in result.output
    kept = list(read_bag_raw(tmp_path / "bag"))    # closed or not, what it wrote reads
    assert len(kept) > 1000
