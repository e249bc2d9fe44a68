"""Real-time scheduling (nodes/realtime.py): ``SCHED_FIFO`` at ``thread_priority`` for
the control loop, the middleware's threads and the wall-clock plant.

First :mod:`realtime` in this process (every test resets what it set, in ``finally``),
then controller_node and plant_node as processes, each thread's policy read with
``os.sched_getscheduler(tid)``. Whether this machine lets a thread run ``SCHED_FIFO``
(root, CAP_SYS_NICE, an rtprio limit) is tried once on a throwaway thread: where it
does not, the tests expect the refusal instead (a warning, ordinary scheduling).
Python 3.11 does not name OS threads (every Python thread's comm is the process's,
``python``): the control loop's thread is found by its Python name in-process, and in
a controller process only the middleware's threads (comm ``dds.*``) are told apart.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import queue
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from controller_probe import CONTROLLER, STARTUP_S, Probe
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rbfntsm_controller.nodes import realtime
from rbfntsm_controller.nodes.control_loop import ControlLoop, LoopTopics
from rbfntsm_controller.params import load_controller_params
from rbfntsm_controller.session import ControllerSession

from paths import CONFIG_DIR
from ros_processes import (
    NodeProcess,
    RosTestNode,
    node_command,
    session_domain_id,
    start_node,
    stop,
    wait_for,
)

pytestmark = pytest.mark.ros

PLANT = node_command("arm_sim", "plant_node", "arm_sim.nodes.plant_node")
RECORDER = node_command("rbfntsm_controller", "recorder_node",
                        "rbfntsm_controller.nodes.recorder_node")
WITHOUT_SYS_NICE = ["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice"]
"""A command prefix: what follows runs without CAP_SYS_NICE (as root: no SCHED_FIFO,
where this machine's rtprio limit is 0, as by default)."""
PAPER = CONFIG_DIR / "paper_2dof_stable.yaml"
ORDINARY = (os.SCHED_OTHER, 0)
FIFO_10 = (os.SCHED_FIFO, 10)
FIFO_50 = (os.SCHED_FIFO, 50)


def in_thread(call: Callable[[], object]) -> object:
    """``call()`` in a new thread (whose scheduling ends with it); its result."""
    result: list[object] = []
    thread = threading.Thread(target=lambda: result.append(call()))
    thread.start()
    thread.join()
    return result[0]


@functools.cache
def fifo_permitted() -> bool:
    """May a thread of this process run SCHED_FIFO? Tried on a thread that then ends."""
    return in_thread(lambda: realtime.set_fifo(1)) is None


@pytest.fixture
def context():
    """An rclpy context on the session domain; its threads' scheduling reset at the end."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=session_domain_id(),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        realtime.set_middleware_threads(0)
        rclpy.try_shutdown(context=ctx)


# -- realtime, in this process ---------------------------------------------------------

@pytest.mark.parametrize("priority", [-1, 100])
def test_a_priority_outside_0_99_is_refused(priority):
    with pytest.raises(ValueError, match=rf"thread_priority {priority} is not in \[0, 99\]"):
        realtime.set_fifo(priority)


def test_priority_0_is_ordinary_scheduling():
    assert realtime.set_fifo(0) is None
    assert realtime.thread_policy(0) == ORDINARY


def test_a_refusal_is_returned_not_raised(monkeypatch):
    def refuse(*args: object) -> None:
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    assert realtime.set_fifo(10) == "Operation not permitted"
    assert realtime.thread_policy(0) == ORDINARY


def test_a_thread_set_fifo_10_reports_it():
    reason, policy = in_thread(lambda: (realtime.set_fifo(10), realtime.thread_policy(0)))
    if fifo_permitted():
        assert (reason, policy) == (None, FIFO_10)
    else:  # refused: the reason, and the thread as it was
        assert isinstance(reason, str) and reason and policy == ORDINARY


@pytest.mark.parametrize(("priority", "below"), [(50, 49), (2, 1), (1, 1), (0, 0)])
def test_the_interpreter_threads_run_one_below_the_control_path(priority, below):
    assert realtime.interpreter_priority(priority) == below


def test_a_process_started_by_a_fifo_thread_in_ordinary_scheduling_is_ordinary():
    def start() -> tuple:
        assert realtime.set_fifo(10) is None
        with realtime.ordinary_scheduling():
            meanwhile = realtime.thread_policy(0)
            child = subprocess.run(
                [sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                capture_output=True, text=True, check=True)
        return meanwhile, int(child.stdout), realtime.thread_policy(0)

    if not fifo_permitted():
        pytest.skip("this machine refuses SCHED_FIFO (the nodes' tests check the warning)")
    meanwhile, child_policy, after = in_thread(start)
    assert meanwhile == ORDINARY and child_policy == os.SCHED_OTHER
    assert after == FIFO_10  # as it was


def test_middleware_threads_are_set_and_other_threads_left_alone(context):
    node = rclpy.create_node("realtime_probe", context=context)  # DDS threads start
    parked = threading.Event()
    python_thread = threading.Thread(target=parked.wait, name="a_python_thread")
    python_thread.start()
    try:
        names = {int(task.name): (task / "comm").read_text()
                 for task in Path("/proc/self/task").iterdir()}
        middleware = {tid for tid, name in names.items() if name.startswith("dds.")}
        assert middleware, "an rclpy node and no Fast DDS thread"
        assert set(realtime.middleware_threads()) == middleware
        reason = realtime.set_middleware_threads(10)
        expected = FIFO_10 if fifo_permitted() else ORDINARY
        assert (reason is None) == fifo_permitted(), reason
        for tid in names:  # Python's threads, OpenBLAS's workers: as they were
            with contextlib.suppress(ProcessLookupError):  # ended meanwhile
                policy = realtime.thread_policy(tid)
                assert policy == (expected if tid in middleware else ORDINARY), names[tid]
    finally:
        parked.set()
        python_thread.join()
        node.destroy_node()


def test_the_control_loop_thread_runs_fifo_and_the_calling_thread_does_not(context):
    """ControlLoop, as controller_node configures it: its thread (a Python thread named
    after the loop node) is SCHED_FIFO at thread_priority."""
    session = ControllerSession(load_controller_params(PAPER, thread_priority=10))
    session.require_effort_limits()
    topics = LoopTopics(joint_states="/realtime/joint_states", command="/realtime/commands",
                        controller_state="/realtime/state", law_state="/realtime/law_state")
    switch_interval = sys.getswitchinterval()
    loop = ControlLoop(context, "realtime_test_loop", "/", session, topics,
                       use_sim_time=False, events=queue.SimpleQueue())
    try:
        [thread] = [t for t in threading.enumerate() if t.name == "realtime_test_loop"]
        expected = FIFO_10 if fifo_permitted() else ORDINARY
        assert realtime.thread_policy(thread.native_id) == expected
        assert realtime.thread_policy(0) == ORDINARY
    finally:
        loop.shutdown()
        sys.setswitchinterval(switch_interval)


# -- the nodes, as processes -------------------------------------------------------------

def thread_policies(pid: int) -> dict[int, tuple[str, int, int]]:
    """tid -> (comm, policy, priority) of every thread of process ``pid``."""
    threads = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        tid = int(task.name)
        try:
            threads[tid] = ((task / "comm").read_text().strip(), os.sched_getscheduler(tid),
                            os.sched_getparam(tid).sched_priority)
        except (FileNotFoundError, ProcessLookupError):
            continue  # the thread ended meanwhile
    return threads


def children(pid: int) -> list[int]:
    """The pids of the child processes of process ``pid``."""
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(FileNotFoundError):
            found += [int(child) for child in (task / "children").read_text().split()]
    return found


def fifo(threads: dict[int, tuple[str, int, int]]) -> dict[int, tuple[str, int, int]]:
    return {tid: t for tid, t in threads.items() if t[1] == os.SCHED_FIFO}


def controller_threads(tmp_path: Path, priority: int | None,
                       prefix: tuple[str, ...] = ()) -> tuple[NodeProcess, dict]:
    """controller_node with the stable config at ``priority`` (None: its default), run
    after ``prefix``: its threads once active."""
    override = [] if priority is None else ["-p", f"thread_priority:={priority}"]
    process = start_node([*prefix, *CONTROLLER, "--ros-args", "--params-file", str(PAPER),
                          *override], name="controller_node", log_dir=tmp_path)
    try:
        wait_for(lambda: "active: holding" in process.stderr() or not process.running(),
                 STARTUP_S, message=lambda: f"the controller to activate\n{process.output()}")
        assert process.running(), process.output()
        threads = thread_policies(process.pid)
        for child in children(process.pid):  # the intake decodes goals: never first
            threads.update({-tid: t for tid, t in thread_policies(child).items()})
        if priority:
            with RosTestNode("realtime_probe") as ros:  # read-only, as the other settings
                [(successful, why)] = Probe(ros).set_parameters(thread_priority=0)
                assert not successful and "read-only parameter: thread_priority" in why, why
    finally:
        result = stop(process)
    assert result.returncode == 0 and not result.killed, result.output
    return process, threads


def test_controller_node_runs_its_loop_and_middleware_fifo_its_main_thread_one_below(tmp_path):
    process, threads = controller_threads(tmp_path, 10)
    if not fifo_permitted():
        assert not fifo(threads)
        assert "control loop and middleware threads: cannot run SCHED_FIFO (" in process.stderr()
        assert "main and intake link threads: cannot run SCHED_FIFO (" in process.stderr()
        return
    # the main thread takes the interpreter the loop needs: it waits only for the loop
    assert threads[process.pid][1:] == (os.SCHED_FIFO, 9)
    own = {tid: t for tid, t in threads.items() if tid > 0}
    assert {t[2] for t in fifo(own).values()} == {10, 9}
    running_first = {tid: t for tid, t in own.items() if t[1:] == FIFO_10}
    assert any(comm.startswith("dds.") for comm, _, _ in running_first.values()), threads
    # the loop's thread is one of these (Python threads are all named like the process)
    assert any(not comm.startswith("dds.") for comm, _, _ in running_first.values()), threads
    # the intake link's reader, besides the main thread (and what the main thread
    # started since, with its policy)
    assert sum(t[1:] == (os.SCHED_FIFO, 9) for t in own.values()) >= 2, threads
    assert "control loop and middleware threads: SCHED_FIFO priority 10" in process.stderr()
    assert "main and intake link threads: SCHED_FIFO priority 9" in process.stderr()


def test_by_default_the_controller_loop_and_middleware_run_fifo_50_as_ros2_control(tmp_path):
    process, threads = controller_threads(tmp_path, None)
    intake = {tid: t for tid, t in threads.items() if tid < 0}
    assert intake and not fifo(intake), threads  # it decodes goals: never before a state
    if fifo_permitted():
        assert {t[1:] for t in fifo(threads).values()} == {FIFO_50, (os.SCHED_FIFO, 49)}
        assert threads[process.pid][1:] == (os.SCHED_FIFO, 49)
        assert "control loop and middleware threads: SCHED_FIFO priority 50" in process.stderr()
    else:
        assert not fifo(threads)
        assert "control loop and middleware threads: cannot run SCHED_FIFO (" in process.stderr()


def test_without_permission_the_default_warns_once_and_the_controller_runs(tmp_path):
    process, threads = controller_threads(tmp_path, None, prefix=tuple(WITHOUT_SYS_NICE))
    assert not fifo(threads), threads
    warning = ("control loop and middleware threads: cannot run SCHED_FIFO (Operation not "
               "permitted), ordinary scheduling; allow it with an rtprio limit")
    assert process.stderr().count(warning) == 1, process.stderr()
    assert "active: holding" in process.stderr()


def test_controller_node_at_thread_priority_0_has_no_fifo_thread(tmp_path):
    process, threads = controller_threads(tmp_path, 0)
    assert not fifo(threads), threads
    assert "SCHED_FIFO" not in process.output()


@pytest.mark.parametrize("lockstep", [False, True], ids=["wall clock", "lockstep"])
def test_a_wall_clock_plant_runs_fifo_and_a_lockstep_plant_does_not(tmp_path, lockstep):
    process = start_node([*PLANT, "--ros-args", "-p", "thread_priority:=10",
                          "-p", f"lockstep:={str(lockstep).lower()}"],
                         name="plant_node", log_dir=tmp_path)
    try:
        with RosTestNode("realtime_plant_probe") as ros:  # its first state: running
            ros.publisher(Float64MultiArray, "/effort_controller/commands")  # lockstep waits
            ros.subscribe(JointState, "/joint_states").wait_for_count(1, STARTUP_S)
        threads = thread_policies(process.pid)
    finally:
        result = stop(process)
    assert result.returncode == 0 and not result.killed, result.output
    if lockstep:
        assert not fifo(threads), threads
        assert "SCHED_FIFO" not in result.output
    elif fifo_permitted():
        assert threads[process.pid][1:] == FIFO_10  # the plant's timer runs in it
        middleware = {tid: t for tid, t in threads.items() if t[0].startswith("dds.")}
        assert middleware and fifo(middleware) == middleware  # and Fast DDS's threads
        assert "main and middleware threads: SCHED_FIFO priority 10" in result.stderr
    else:
        assert not fifo(threads)
        assert "main and middleware threads: cannot run SCHED_FIFO (" in result.stderr


@pytest.mark.parametrize("prefix", [(), tuple(WITHOUT_SYS_NICE)],
                         ids=["default", "without permission"])
def test_the_recorder_runs_fifo_40_by_default_below_the_control_path(tmp_path, prefix):
    process = start_node([*prefix, *RECORDER, "--ros-args", "-p",
                          f"output:={tmp_path / 'bag'}"], name="recorder_node", log_dir=tmp_path)
    try:
        wait_for(lambda: "SCHED_FIFO" in process.stderr() or not process.running(), STARTUP_S,
                 message=lambda: f"the recorder to set its scheduling\n{process.output()}")
        assert process.running(), process.output()
        threads = thread_policies(process.pid)
    finally:
        result = stop(process)
    assert result.returncode == 0 and not result.killed, result.output
    if prefix or not fifo_permitted():
        assert not fifo(threads), threads
        assert "main and middleware threads: cannot run SCHED_FIFO (" in result.stderr
        return
    assert threads[process.pid][1:] == (os.SCHED_FIFO, 40)  # it spins in its main thread
    middleware = {tid: t for tid, t in threads.items() if t[0].startswith("dds.")}
    assert middleware and fifo(middleware) == middleware
    assert "main and middleware threads: SCHED_FIFO priority 40" in result.stderr


@pytest.mark.parametrize("command", [[*CONTROLLER, "--ros-args", "--params-file", str(PAPER)],
                                     [*PLANT, "--ros-args"], [*RECORDER, "--ros-args"]],
                         ids=["controller", "plant", "recorder"])
def test_thread_priority_100_refuses_to_start_naming_it(tmp_path, command):
    process = start_node([*command, "-p", "thread_priority:=100"], log_dir=tmp_path)
    try:
        wait_for(lambda: not process.running(), STARTUP_S, message="the node to exit")
    finally:
        result = stop(process)
    assert result.returncode == 1, result.output
    assert "thread_priority" in result.stderr, result.stderr
    assert "Traceback" not in result.output
