"""The closed loop over ROS 2 against the offline loop, and the report on its bags.

- Without middleware: a bag written from an offline run gives back that run
  (``run_from_bag``) and ``rbfntsm-report`` prints the document of
  ``rbfntsm-experiment``; paths that are not bags, or bags without controller
  state, are clear errors.
- Over ROS (``rbfntsm-run``, controller + recorder + reference + plant processes):
  lockstep equals ``run_offline`` exactly; wall clock stays close to it; the bag
  is readable by rosbags and ``rbfntsm-report`` gives the same numbers; the plant
  applies zero effort once the controller is stopped; Ctrl-C stops everything.

2 s of the paper trajectory keep this file to about a minute.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from state_messages import controller_state

from arm_sim.closed_loop import LoopStep
from arm_sim.experiment import load_experiment, offline_loop, run_offline
from arm_sim.node_processes import resolve_executable
from rbfntsm_controller.analysis.bag_runs import (
    CONTROLLER_STATE_TOPIC,
    DIVERGENCE_ERROR,
    run_from_bag,
)
from rbfntsm_controller.bags import BagRecorder, jazzy_typestore, read_bag

from paths import CONFIG_DIR
from ros_processes import ros_env, wait_for

CONFIG = CONFIG_DIR / "paper_2dof_stable.yaml"
DURATION = 2.0
CRITERIA = ("iae", "iatorque", "tv", "max_abs_error", "final_abs_error")
RUN_TIMEOUT = 240.0


@pytest.fixture(scope="module")
def experiment():
    return load_experiment(CONFIG)


def offline_summary(experiment, law: str, duration: float = DURATION) -> dict:
    return run_offline(experiment, law=law, duration=duration).summary()


def tool(package: str, name: str) -> list[str]:
    return [sys.executable, str(resolve_executable(package, name))]


def rbfntsm_run(out: Path, *args: str, timeout: float = RUN_TIMEOUT
                ) -> subprocess.CompletedProcess:
    return subprocess.run([*tool("arm_sim", "rbfntsm-run"), "--config", str(CONFIG),
                           "--duration", str(DURATION), "--out", str(out), "--json", *args],
                          capture_output=True, text=True, timeout=timeout, env=ros_env())


def report(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*tool("rbfntsm_controller", "rbfntsm-report"), *args],
                          capture_output=True, text=True, timeout=120, env=ros_env())


def assert_document_shape(document: dict, laws: list[str]) -> None:
    assert list(document) == ["results"]
    assert sorted(document["results"]) == sorted(laws)
    for result in document["results"].values():
        for key in CRITERIA:
            assert len(result[key]) == 2 and all(np.isfinite(result[key]))
        assert result["diverged"] is False
        assert result["joints"] == ["joint1", "joint2"]


# -- bag -> Run, without middleware ---------------------------------------------------

def write_offline_bag(path: Path, experiment, law: str, steps: int) -> None:
    """The controller states an offline loop of ``law`` produces, as the node publishes them."""
    loop = offline_loop(experiment, law=law)
    params = loop.core.params
    types = jazzy_typestore().types
    with BagRecorder(path, custom_data={"law": law, "controller_params": params.to_yaml()}) as bag:
        bag.add_topic(CONTROLLER_STATE_TOPIC, "control_msgs/msg/JointTrajectoryControllerState")

        def publish(step: LoopStep) -> None:
            bag.write(CONTROLLER_STATE_TOPIC, step.stamp_ns + 1,
                      controller_state(types, step.output, params.joints))

        end = loop.run(steps, publish)
    assert end.stopped_at is None, end.reason


def test_run_from_bag_gives_back_the_offline_run(tmp_path, experiment):
    write_offline_bag(tmp_path / "bag", experiment, "ntsmc", steps=200)
    run = run_from_bag(tmp_path / "bag")
    offline = run_offline(experiment, law="ntsmc", duration=DURATION)
    assert run.law == "ntsmc" and run.joints == ("joint1", "joint2")
    np.testing.assert_array_equal(run.times, offline.times)
    np.testing.assert_array_equal(run.reference, offline.reference)
    np.testing.assert_array_equal(run.effort, offline.effort)
    # position is rebuilt as reference - error: at most an ulp off the measured one
    np.testing.assert_allclose(run.position, offline.position, rtol=0, atol=1e-15)
    for key in CRITERIA:
        np.testing.assert_allclose(run.summary()[key], offline.summary()[key], rtol=1e-12)


def test_report_prints_the_experiment_document(tmp_path, experiment):
    for law in ("ntsmc", "rbfntsmstw"):
        write_offline_bag(tmp_path / law / "bag", experiment, law, steps=200)
    result = report(str(tmp_path / "ntsmc" / "bag"), str(tmp_path / "rbfntsmstw" / "bag"),
                    "--json", "--out", str(tmp_path / "figures"))
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert_document_shape(document, ["ntsmc", "rbfntsmstw"])
    for law in ("ntsmc", "rbfntsmstw"):
        expected = offline_summary(experiment, law)
        for key in CRITERIA:
            np.testing.assert_allclose(document["results"][law][key], expected[key], rtol=1e-12)
    assert json.loads((tmp_path / "figures" / "results.json").read_text()) == document
    assert (tmp_path / "figures" / "time_histories.png").stat().st_size > 0
    assert (tmp_path / "figures" / "criteria.png").stat().st_size > 0
    table = report(str(tmp_path / "ntsmc" / "bag"))
    assert table.returncode == 0 and table.stdout.splitlines()[0].startswith("law")


def test_report_errors_are_clear(tmp_path):
    missing = report(str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    (tmp_path / "plain").mkdir()
    not_a_bag = report(str(tmp_path / "plain"))
    assert not_a_bag.returncode == 2 and "not a rosbag2 bag" in not_a_bag.stderr
    with BagRecorder(tmp_path / "other") as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    no_state = report(str(tmp_path / "other"))
    assert no_state.returncode == 2
    assert f"no {CONTROLLER_STATE_TOPIC} topic" in no_state.stderr
    assert "Traceback" not in missing.stderr + not_a_bag.stderr + no_state.stderr


def test_divergence_rule_is_the_offline_one():
    from arm_sim.experiment import DIVERGENCE_ERROR as OFFLINE_RULE
    assert DIVERGENCE_ERROR == OFFLINE_RULE


# -- over ROS 2 -----------------------------------------------------------------------

@pytest.mark.ros
def test_lockstep_over_ros_equals_the_offline_loop(tmp_path, experiment):
    laws = ["ntsmc", "rbfntsmstw"]
    result = rbfntsm_run(tmp_path, "--law", ",".join(laws), "--mode", "lockstep")
    assert result.returncode == 0, result.stderr[-4000:]
    document = json.loads(result.stdout)
    assert_document_shape(document, laws)
    for law in laws:
        got, expected = document["results"][law], offline_summary(experiment, law)
        assert got["samples"] == expected["samples"] == 200
        # Same code, same integer-ns stamps, float64 carried losslessly by CDR: the
        # deviation is exactly zero (measured). rtol 1e-12 only allows an ulp of the
        # position rebuilt as reference - error.
        for key in CRITERIA:
            np.testing.assert_allclose(got[key], expected[key], rtol=1e-12, atol=0)
        # the bag itself, as rosbags reads it, and the report on it
        bag = tmp_path / law / "bag"
        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts[CONTROLLER_STATE_TOPIC] == 200
        assert counts["/joint_states"] == 200
        replayed = report(str(bag), "--json")
        assert replayed.returncode == 0, replayed.stderr
        assert json.loads(replayed.stdout)["results"][law] == got
    assert json.loads((tmp_path / "results.json").read_text()) == document
    assert (tmp_path / "time_histories.png").is_file() and (tmp_path / "criteria.png").is_file()
    for law in laws:
        for name in ("controller", "recorder", "reference", "plant"):
            assert (tmp_path / law / "logs" / f"{name}.log").is_file()


GAP_HOLD = "joint states resumed after a gap"
"""The controller's log line when the gap watch held the arm."""


@pytest.mark.ros
def test_wallclock_over_ros_stays_close_to_offline(tmp_path, experiment):
    law = "rbfntsmstw"
    for attempt in (1, 2):
        out = tmp_path / f"attempt{attempt}"
        result = rbfntsm_run(out, "--law", law, "--mode", "wallclock")
        assert result.returncode == 0, result.stderr[-4000:]
        # Under LOCALHOST discovery (the tests') Fast DDS's shared memory can stall a
        # writer 333 ms (docs/real-robot.md, section 9): the gap watch then holds the
        # arm, which is its job, not what this test checks. Once, that run is repeated.
        controller_log = (out / law / "logs" / "controller.log").read_text()
        if GAP_HOLD not in controller_log:
            break
    got = json.loads(result.stdout)["results"][law]
    expected = offline_summary(experiment, law)
    # The plant steps exactly 10 ms per tick but stamps states with the wall clock,
    # so the controller's period L (from stamps) carries the timer's jitter (std
    # 0.4-1.1 ms measured at 100 Hz, p1-p99 7-13 ms), and a state the controller is
    # too busy for is skipped. The torque the trajectory needs barely changes
    # (IATorque within 0.5 % on a quiet machine, 13 % at load 3, measured); the
    # errors grow from a very small base (0.3 mrad offline, 0.5-4 mrad measured),
    # so the bound is absolute: the arm still tracks, max |e| < 10 mrad.
    # on a failure, the run's own log says what happened (a stall, a resent trajectory)
    context = (f"run: {json.dumps(got)}\noffline: {json.dumps(expected, default=str)}\n"
               f"rbfntsm-run's log:\n{result.stderr[-3000:]}\ncontroller's log:\n"
               f"{controller_log[-3000:]}")
    assert not got["diverged"], context
    np.testing.assert_allclose(got["iatorque"], expected["iatorque"], rtol=0.25,
                               err_msg=context)
    assert max(got["max_abs_error"]) < 0.01, context
    # the loop answers (how many it answers is a benchmark figure: full_stack.py)
    assert got["samples"] >= 0.5 * expected["samples"], context
    # zero effort after the controller is stopped: its last command is zero and the
    # plant applies it (the recorder, stopped last, saw both)
    bag = out / law / "bag"
    commands = [np.asarray(m.data) for _, _, m in read_bag(bag, ["/effort_controller/commands"])]
    assert commands and not commands[-1].any() and commands[-2].any()
    efforts = [np.asarray(m.effort) for _, _, m in read_bag(bag, ["/joint_states"])]
    assert not efforts[-1].any()
    assert any(effort.any() for effort in efforts)
    replayed = report(str(bag), "--json")
    assert replayed.returncode == 0, replayed.stderr
    assert_document_shape(json.loads(replayed.stdout), [law])


@pytest.mark.ros
def test_ctrl_c_stops_the_nodes_and_closes_the_bag(tmp_path):
    process = subprocess.Popen(
        [*tool("arm_sim", "rbfntsm-run"), "--config", str(CONFIG), "--duration", "60",
         "--law", "tdc", "--out", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env())
    plant_log = tmp_path / "tdc" / "logs" / "plant.log"
    try:
        wait_for(lambda: plant_log.is_file() and "lockstep start" in plant_log.read_text(),
                 timeout=90, message="the lockstep run to start")
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr
    with Reader(tmp_path / "tdc" / "bag") as reader:  # metadata.yaml written: closed
        assert reader.message_count > 0
    # every node stopped by SIGINT and exited cleanly (the recorder closed the bag)
    assert "tdc: nodes stopped, exit codes reference 0, controller 0, plant 0, recorder 0" \
        in stderr, stderr
    assert "closed bag" in (tmp_path / "tdc" / "logs" / "recorder.log").read_text()
