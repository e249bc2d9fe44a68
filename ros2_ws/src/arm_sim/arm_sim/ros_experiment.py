"""The experiment in closed loop over ROS 2, one law after another: ``rbfntsm-run``.

What a run does, its modes and its outputs: :mod:`arm_sim.cli.rbfntsm_run`. Here,
:func:`run_laws` runs each law in a ROS_DOMAIN_ID of its own (:class:`DomainLease`);
:class:`LawRun` starts one law's node processes in order, watches them with its own
node (:class:`Monitor`), stops them and reads the bag back into a ``Run``.
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import struct
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any, NamedTuple

import rclpy
from rbfntsm_msgs.msg import LawState
from rbfntsm_msgs.msg import TrajectoryStatus as TrajectoryStatusMsg
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg

from rbfntsm_controller.analysis.bag_runs import run_from_bag
from rbfntsm_controller.analysis.runs import Run
from rbfntsm_controller.bags.recording import DEFAULT_TOPICS
from rbfntsm_controller.conversions import stamp_to_ns
from rbfntsm_controller.errors import RbfntsmError
from rbfntsm_controller.laws import Requirement, laws_requiring
from rbfntsm_controller.names import (
    CLOCK_TOPIC,
    CONTROLLER_INTAKE_NODE,
    CONTROLLER_LAW_STATE_TOPIC,
    CONTROLLER_LOOP_NODE,
    CONTROLLER_NODE,
    CONTROLLER_STATE_TOPIC,
    CONTROLLER_STATUS_TOPIC,
    CONTROLLER_TRAJECTORY_TOPIC,
    JOINT_STATES_TOPIC,
    RECORDER_NODE,
)

from .experiment import Experiment
from .node_processes import NodeProcess
from .nodes.plant_node import DIVERGED_EXIT_CODE

MODES = ("lockstep", "wallclock")

_STOP_REQUESTED = threading.Event()


def request_stop(signum: int | None = None, frame: object = None) -> None:
    """Signal handler (SIGINT, SIGTERM): stop the runs at the next spin, nodes stopped
    and bags closed.

    It only sets a flag: a KeyboardInterrupt raised while rclpy's executor waits in C++
    comes out as a pybind11 RuntimeError, which would skip the orderly stop.
    """
    _STOP_REQUESTED.set()


def _spin(executor: Executor, timeout: float) -> None:
    """One ``spin_once``, then KeyboardInterrupt if a stop was requested."""
    if not _STOP_REQUESTED.is_set():
        executor.spin_once(timeout_sec=timeout)
    if _STOP_REQUESTED.is_set():
        raise KeyboardInterrupt
CONTROLLER_PACKAGE = "rbfntsm_controller"

STARTUP_TIMEOUT = 60.0
"""s for a node to show up on the graph (Python start-up on a busy 2-core machine)."""
STOP_TIMEOUT = 10.0
"""s between SIGINT and SIGKILL."""
LOCKSTEP_MIN_RATE = 20.0
"""Lockstep steps/s below which the run is taken as stuck (it does ~500 here)."""
DRAIN_TIMEOUT = 3.0
"""s to wait for the last controller states to reach the recorder after the plant."""
PROGRESS_PERIOD = 1.0
"""s of wall clock between progress lines."""
LOCKSTEP_START_NS = 1_000_000_000
"""Sim time of the first lockstep state. The controller rejects a trajectory while
its clock reads 0 (sim time that has not started), so this tool publishes /clock at
this time before it sends the trajectory, and the plant starts there. The run is
timed from the trajectory's start, so no criterion changes: step k is still at
k * period, in integer ns."""
CLOCK_PREROLL_PERIOD = 0.05
"""s between the tool's /clock messages before the plant takes over."""
REFERENCE_ATTEMPTS = 5
"""Sends of the trajectory while the controller has not answered or its clock lags."""
STATUS_TIMEOUT = 5.0
"""s for the controller to answer a trajectory (it takes milliseconds)."""


class RunFailed(RbfntsmError):
    """A node did not start, exited with an error, or the run stalled."""


class LawResult(NamedTuple):
    """One law's run, or the error (``run`` None) that stopped it."""

    law: str
    run: Run | None
    error: str = ""


class RunSettings(NamedTuple):
    """What the runs of every law share (``rbfntsm-run``'s options)."""

    config: Path
    """The experiment parameter YAML, every node's ``--params-file``."""
    out: Path
    """Directory of the runs: ``out/<law>/bag``, ``out/<law>/logs``."""
    mode: str = "lockstep"
    """One of :data:`MODES`."""
    storage: str = "mcap"
    """rosbag2 storage of the bags: mcap or sqlite3."""
    duration: float | None = None
    """s of each run; None: until the trajectory's end."""


OFFLINE_ONLY_LAWS = laws_requiring(Requirement.MODEL)
"""Laws the controller node refuses: computed torque needs the model, which only the
offline loop hands it. ``--law all`` leaves them out here."""


def cdr_stamp_ns(data: bytes) -> int:
    """``header.stamp`` of a serialised message that starts with a std_msgs/Header, ns.

    After the 4-byte encapsulation header (its second byte 1: little endian), the
    stamp's ``sec`` (int32) and ``nanosec`` (uint32) come first, 4-byte aligned.
    """
    sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class Monitor(Node):
    """The tool's own node: watches the graph, the trajectory status and the steps.

    It never subscribes ``/joint_states``: the lockstep plant waits for exactly the
    controller and the recorder there.
    """

    def __init__(self, context: Context) -> None:
        super().__init__("rbfntsm_run_monitor", context=context)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.statuses: list[dict[str, Any]] = []
        self.steps = 0
        self.last_stamp: float | None = None
        self.first_step_at: float | None = None
        """time.monotonic() when the first law state arrived (the loop's start)."""
        self.last_step_at: float | None = None
        self._status_sub = self.create_subscription(
            TrajectoryStatusMsg, CONTROLLER_STATUS_TOPIC, self._on_status, reliable)
        # The law state: one a control step, whatever state_publish_rate does to the
        # controller state. Raw: counted from its CDR bytes (1 kHz on the Panda);
        # deserialising it cost this process, on the cores the loop runs on, ~10x more.
        self.create_subscription(LawState, CONTROLLER_LAW_STATE_TOPIC,
                                 self._on_state, reliable, raw=True)

    def _on_status(self, msg: TrajectoryStatusMsg) -> None:
        self.statuses.append({"accepted": msg.accepted, "reason": msg.reason,
                              "stamp_ns": stamp_to_ns(msg.stamp),
                              "start_ns": stamp_to_ns(msg.start_time)})

    def _on_state(self, data: bytes) -> None:
        self.last_stamp = cdr_stamp_ns(data) * 1e-9
        self.steps += 1
        self.last_step_at = time.monotonic()
        if self.first_step_at is None:
            self.first_step_at = self.last_step_at

    def start_clock(self, stamp_ns: int) -> None:
        """Publish /clock = ``stamp_ns`` until :meth:`stop_clock` (the sim has not started)."""
        message = ClockMsg()
        message.clock.sec, message.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, QoSProfile(depth=1))
        self._clock_timer = self.create_timer(
            CLOCK_PREROLL_PERIOD, lambda: self._clock_pub.publish(message),
            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def stop_clock(self) -> None:
        """Hand /clock over to the plant."""
        self.destroy_timer(self._clock_timer)
        self.destroy_publisher(self._clock_pub)

    def clock_matched(self) -> bool:
        """Whether something subscribes to the pre-roll /clock."""
        return self._clock_pub.get_subscription_count() > 0

    def status_matched(self) -> bool:
        """Whether the controller's trajectory status reaches us."""
        return self._status_sub.get_publisher_count() > 0

    def has_subscriber(self, topic: str, node_name: str) -> bool:
        """Whether node ``node_name`` subscribes to ``topic``."""
        return any(info.node_name == node_name
                   for info in self.get_subscriptions_info_by_topic(topic))


def _exited(process: NodeProcess) -> Callable[[], bool]:
    """A ``done`` for :meth:`LawRun._wait`: ``process`` has exited."""
    return lambda: not process.running()


def _more_statuses(monitor: Monitor, known: int) -> Callable[[], bool]:
    """A ``done`` for :meth:`LawRun._wait`: a trajectory status after the first ``known``."""
    return lambda: len(monitor.statuses) > known


class LawRun:
    """One law's closed loop: the nodes, their order, the checks."""

    def __init__(self, settings: RunSettings, experiment: Experiment, law: str,
                 domain_id: int, *, log: Callable[[str], None]) -> None:
        self.settings = settings
        self.log = log
        self.experiment = experiment
        self.law = law
        self.lockstep = settings.mode == "lockstep"
        self.directory = settings.out / law
        self.logs = self.directory / "logs"
        self.bag = self.directory / "bag"
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1",
                        RCUTILS_COLORIZED_OUTPUT="0")
        self.domain_id = domain_id
        self.processes: dict[str, NodeProcess] = {}
        self.origin_ns = 0  # the trajectory's start on the controller's clock
        # as run_offline: states 0 .. end // period - 1
        end_ns = (round(experiment.trajectory.points[-1].time * 1e9)
                  if settings.duration is None else round(settings.duration * 1e9))
        self.steps = int(end_ns // experiment.period_ns)
        self.duration = self.steps * experiment.period_ns * 1e-9

    # -- processes -----------------------------------------------------------------------

    def _start(self, name: str, package: str, executable: str, *parameters: str) -> NodeProcess:
        arguments = ["--ros-args", "--params-file", str(self.settings.config)]
        for parameter in parameters:
            arguments += ["-p", parameter]
        process = NodeProcess(name, package, executable, arguments, self.logs / f"{name}.log",
                              self.env)
        self.processes[name] = process
        return process

    def _check_alive(self, *names: str) -> None:
        for name in names:
            process = self.processes[name]
            if not process.running():
                raise RunFailed(f"{name} exited with {process.returncode} "
                                f"(log {process.log_path}):\n{process.tail()}")

    def _wait(self, executor: Executor, what: str, done: Callable[[], bool],
              timeout: float, alive: tuple[str, ...] = ()) -> None:
        """Spin until ``done()`` or fail after ``timeout`` s (or if a node in ``alive`` died)."""
        deadline = time.monotonic() + timeout
        while not done():
            self._check_alive(*alive)
            if time.monotonic() > deadline:
                raise RunFailed(f"timed out after {timeout:g} s waiting for {what}")
            _spin(executor, 0.05)

    def stop_all(self) -> dict[str, int]:
        """SIGINT every node still running: controller first (it sends zero effort),
        then the plant, the recorder last (so it records that).
        """
        order = ("controller", "plant", "recorder")
        names = [name for name in self.processes if name not in order] + [
            name for name in order if name in self.processes]  # reference(s) first
        codes = {name: self.processes[name].stop(STOP_TIMEOUT) for name in names}
        self.log(f"{self.law}: nodes stopped, exit codes "
            + ", ".join(f"{name} {code}" for name, code in codes.items()))
        return codes

    # -- the run -------------------------------------------------------------------------

    def execute(self) -> Run:
        """Run the law in closed loop and read its bag; raises RunFailed."""
        if self.bag.exists():
            shutil.rmtree(self.bag)  # our own artefact of an earlier run
        self.directory.mkdir(parents=True, exist_ok=True)
        params_file = self.directory / "controller_params.yaml"
        params_file.write_text(self.experiment.controller.with_values({"law": self.law}).to_yaml())
        context = Context()
        rclpy.init(context=context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            monitor = Monitor(context)
            executor = EventsExecutor(context=context)
            executor.add_node(monitor)
            try:
                plant_code = self._drive(executor, monitor, params_file)
            finally:
                codes = self.stop_all()
            failed = {name: code for name, code in codes.items()
                      if code != 0 and not (name == "plant" and code == DIVERGED_EXIT_CODE)}
            if failed:
                details = "\n".join(f"--- {name} (exit {code}, log {self.processes[name].log_path})"
                                    f"\n{self.processes[name].tail()}"
                                    for name, code in failed.items())
                raise RunFailed(f"node(s) failed: {failed}\n{details}")
            executor.remove_node(monitor)
            monitor.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        # From the trajectory's start, for the run's duration (wall clock: the
        # controller held the initial pose before, and ran a little over after).
        run = run_from_bag(self.bag, duration=self.duration)
        if plant_code == DIVERGED_EXIT_CODE and run.diverged_at is None:
            end = float(run.times[-1]) if len(run.times) else 0.0
            run = run._replace(diverged_at=end, divergence_reason="non-finite plant state")
        if self.lockstep and run.diverged_at is None and len(run.times) != self.steps:
            raise RunFailed(f"the bag has {len(run.times)} control steps, expected {self.steps}")
        return run

    def _drive(self, executor: Executor, monitor: Monitor, params_file: Path) -> int:
        sim = f"use_sim_time:={'true' if self.lockstep else 'false'}"
        started = time.monotonic()
        # a controller state every step: the run's criteria (analysis.bag_runs) are the
        # offline loop's, sample by sample, on ~/controller_state
        self._start("controller", CONTROLLER_PACKAGE, "controller_node",
                    f"law:={self.law}", "state_publish_rate:=0.0", sim)
        self._start("recorder", CONTROLLER_PACKAGE, "recorder_node",
                    f"output:={self.bag}", f"storage:={self.settings.storage}",
                    f"custom_data_file:={params_file}",
                    f"topics:={self._recorded_topics()}",
                    f"custom_data:=['mode={self.settings.mode}', 'duration={self.duration:g}']",
                    # wall-clock bag timestamps: with sim time the recorder drops what
                    # it gets before its own first /clock (the trajectory status, say);
                    # the criteria use the controller's stamp field anyway. So it does
                    # not follow /clock either (a /clock subscriber costs the plant's
                    # publish of every lockstep step); /clock is recorded as a topic.
                    # A lockstep run is not real time: at its default SCHED_FIFO 40 the
                    # recorder took a core from the (ordinary) lockstep plant, which
                    # waited for it every step (the loop 1.22 s, 0.87 s without).
                    "timestamp_source:=system",
                    *(["thread_priority:=0"] if self.lockstep else []))
        self._wait(executor, "the controller and the recorder",
                   lambda: (monitor.has_subscriber(JOINT_STATES_TOPIC, CONTROLLER_LOOP_NODE)
                            and monitor.has_subscriber(CONTROLLER_TRAJECTORY_TOPIC,
                                                       CONTROLLER_INTAKE_NODE)
                            and monitor.has_subscriber(JOINT_STATES_TOPIC, RECORDER_NODE)
                            # the recorder keeps the trajectory too (the bag player needs it)
                            and monitor.has_subscriber(CONTROLLER_TRAJECTORY_TOPIC,
                                                       RECORDER_NODE)
                            and monitor.has_subscriber(CONTROLLER_STATE_TOPIC, RECORDER_NODE)
                            and monitor.has_subscriber(CONTROLLER_STATUS_TOPIC, RECORDER_NODE)
                            and monitor.status_matched()),
                   STARTUP_TIMEOUT, alive=("controller", "recorder"))
        self.log(f"{self.law}: controller and recorder up in {time.monotonic() - started:.1f} s "
            f"(ROS_DOMAIN_ID={self.domain_id})")
        if self.lockstep:
            monitor.start_clock(LOCKSTEP_START_NS)
            self._wait(executor, "the controller's /clock subscription",
                       lambda: (monitor.has_subscriber(CLOCK_TOPIC, CONTROLLER_NODE)
                                and monitor.has_subscriber(CLOCK_TOPIC, CONTROLLER_LOOP_NODE)
                                and monitor.clock_matched()),
                       STARTUP_TIMEOUT, alive=("controller",))
            self._send_reference(executor, monitor, sim)
            monitor.stop_clock()
            self._start("plant", "arm_sim", "plant_node", "lockstep:=true", "publish_clock:=true",
                        "wait_for_subscribers:=2", f"stop_after:={self.duration!r}",
                        f"start_time:={LOCKSTEP_START_NS * 1e-9!r}", sim)
            return self._wait_lockstep(executor, monitor)
        self._start("plant", "arm_sim", "plant_node", "lockstep:=false", "publish_clock:=false",
                    "stop_after:=0.0", "wait_for_subscribers:=2", sim)
        self._wait(executor, "joint states reaching the controller", lambda: monitor.steps > 0,
                   STARTUP_TIMEOUT, alive=("controller", "recorder", "plant"))
        self._send_reference(executor, monitor, sim)
        self._wait_wallclock(executor, monitor)
        return 0

    def _send_reference(self, executor: Executor, monitor: Monitor, sim: str) -> None:
        for attempt in range(1, REFERENCE_ATTEMPTS + 1):
            known = len(monitor.statuses)
            name = "reference" if attempt == 1 else f"reference{attempt}"
            # the recorder keeps the trajectory too: wait for its subscription as well
            reference = self._start(name, CONTROLLER_PACKAGE, "reference_node", sim,
                                    "wait_for_subscribers:=2", *self._reference_joints())
            self._wait(executor, "reference_node to exit", _exited(reference),
                       STARTUP_TIMEOUT, alive=("controller", "recorder"))
            if reference.returncode != 0:
                raise RunFailed(f"reference_node exited with {reference.returncode}:\n"
                                f"{reference.tail()}")
            try:
                self._wait(executor, f"the trajectory status on {CONTROLLER_STATUS_TOPIC}",
                           _more_statuses(monitor, known), STATUS_TIMEOUT,
                           alive=("controller",))
            except RunFailed:
                if attempt == REFERENCE_ATTEMPTS:
                    raise
                self.log(f"{self.law}: no trajectory status within {STATUS_TIMEOUT:g} s: "
                    "sending the trajectory again")
                continue
            status = monitor.statuses[-1]
            if status.get("accepted"):
                self.origin_ns = int(status["start_ns"])
                self.log(f"{self.law}: trajectory accepted, starts at "
                    f"{self.origin_ns * 1e-9:.3f} s on the controller's clock")
                return
            # A controller whose /clock has not arrived yet reads 0: try again.
            if status.get("stamp_ns") != 0 or attempt == REFERENCE_ATTEMPTS:
                raise RunFailed(f"the controller rejected the trajectory: {status.get('reason')}")
            _spin(executor, CLOCK_PREROLL_PERIOD)

    @staticmethod
    def _recorded_topics() -> list[str]:
        """The recorder's defaults: joint states, commands, the trajectory and the
        controller's status for it, controller state, clock, the nodes' parameters
        (replay needs them all; the reference node waits for the controller itself).
        """
        return list(DEFAULT_TOPICS)

    def _reference_joints(self) -> tuple[str, ...]:
        """The paper trajectory's joints default to the controller's, as offline."""
        if self.experiment.reference["joints"]:
            return ()
        return (f"joints:={list(self.experiment.controller.joints)}",)

    def _wait_lockstep(self, executor: Executor, monitor: Monitor) -> int:
        plant = self.processes["plant"]
        started = time.monotonic()
        # A stuck loop is an error: allow start-up plus a very slow step rate.
        deadline = started + STARTUP_TIMEOUT + self.steps / LOCKSTEP_MIN_RATE
        next_report = started + PROGRESS_PERIOD
        while plant.running():
            self._check_alive("controller", "recorder")
            now = time.monotonic()
            if now > deadline:
                raise RunFailed(f"lockstep run stalled at {monitor.steps} of {self.steps} steps")
            if now >= next_report:
                self._progress(monitor)
                next_report = now + PROGRESS_PERIOD
            _spin(executor, 0.05)
        elapsed = time.monotonic() - started
        # The recorder gets the last states as we do; give them a moment to arrive.
        drain = time.monotonic() + DRAIN_TIMEOUT
        while monitor.steps < self.steps and time.monotonic() < drain:
            _spin(executor, 0.05)
        _spin(executor, 0.2)  # and a little more for the recorder's copy
        loop = ("" if monitor.first_step_at is None or monitor.last_step_at is None else
                f" ({monitor.last_step_at - monitor.first_step_at:.2f} s from the first "
                "step to the last)")
        self.log(f"{self.law}: {monitor.steps} steps ({self.duration:g} s simulated) in "
            f"{elapsed:.2f} s from plant start{loop}; plant exit {plant.returncode}")
        code = plant.returncode
        assert code is not None, "the loop above ends when the plant exits"
        return code

    def _wait_wallclock(self, executor: Executor, monitor: Monitor) -> None:
        end = time.monotonic() + self.duration
        next_report = time.monotonic() + PROGRESS_PERIOD
        while time.monotonic() < end:
            self._check_alive("controller", "recorder", "plant")
            if time.monotonic() >= next_report:
                self._progress(monitor)
                next_report += PROGRESS_PERIOD
            _spin(executor, 0.05)
        self.log(f"{self.law}: {self.duration:g} s of wall clock done, {monitor.steps} steps")

    def _progress(self, monitor: Monitor) -> None:
        if monitor.last_stamp is None:
            self.log(f"{self.law}: waiting for the first control step")
            return
        reached = monitor.last_stamp - self.origin_ns * 1e-9
        self.log(f"{self.law}: t = {reached:.2f} s of {self.duration:g} s ({monitor.steps} steps)")


class DomainLease:
    """A ROS_DOMAIN_ID for one law's run: ROS_DOMAIN_ID if set, else a free one.

    Free means no live process holds ``$TMPDIR/rbfntsm-ros-domain-<id>.lock``, the
    convention of the test helpers (tests/ros_processes.py), so runs and test
    sessions on one machine keep to their own domains.
    """

    def __init__(self, avoid: set[int]) -> None:
        self._lock: IO[str] | None = None
        if os.environ.get("ROS_DOMAIN_ID"):
            self.domain_id = int(os.environ["ROS_DOMAIN_ID"])
            return
        candidates = [d for d in range(1, 101) if d not in avoid]
        random.shuffle(candidates)
        for candidate in candidates:
            lock = open(Path(tempfile.gettempdir()) / f"rbfntsm-ros-domain-{candidate}.lock", "a+")
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                lock.close()
                continue
            self._lock, self.domain_id = lock, candidate
            return
        self.domain_id = candidates[0]  # all taken: share one

    def release(self) -> None:
        """Let the domain go (other runs may take it)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None


def run_laws(settings: RunSettings, experiment: Experiment, laws: Sequence[str], *,
             log: Callable[[str], None]) -> list[LawResult]:
    """Run each law in turn, each in a ROS_DOMAIN_ID of its own (:class:`DomainLease`).

    A law whose run fails gives a :class:`LawResult` with the error and the next law
    still runs; KeyboardInterrupt passes through once that law's nodes are stopped.
    ``log`` gets the progress lines.
    """
    results: list[LawResult] = []
    used: set[int] = set()
    for law in laws:
        lease = DomainLease(used)
        used.add(lease.domain_id)
        log(f"{law}: {settings.mode} run of {settings.config} into {settings.out / law}")
        started = time.monotonic()
        try:
            run = LawRun(settings, experiment, law, lease.domain_id, log=log).execute()
        except RbfntsmError as exc:
            log(f"{law}: FAILED: {exc}")
            results.append(LawResult(law, None, str(exc)))
            continue
        finally:
            lease.release()
        log(f"{law}: done in {time.monotonic() - started:.1f} s" + run.divergence_note)
        results.append(LawResult(law, run))
    return results
