"""Helpers for node tests: ROS processes over loopback, an in-process test node, polling.

Not a test module; node tests import it (``from ros_processes import ...``; pytest
puts ``tests/`` on ``sys.path``).

* :func:`session_domain_id` — one ROS domain id per test session, reserved with a
  lock file so concurrent test runs on the machine never share a domain.
* :func:`node_command` — the command line of a package's executable: the colcon
  installed ``ros2_ws/install/<pkg>/lib/<pkg>/<exe>`` when it exists, else
  ``python -m <module>`` from the source tree.
* :func:`start_node` / :func:`stop` — a node process with stdout/stderr captured to
  files; stop it with a signal and get its exit code and logs.
* :func:`wait_for` — poll a predicate until it holds or a deadline passes (tests
  synchronise with this, never with ``sleep``).
* :class:`RosTestNode` — an rclpy node in the test process, in its own ``Context``
  on the session domain, spun by a background thread: publish, collect messages.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, TypeVar

REPO = Path(__file__).resolve().parents[1]
WORKSPACE = REPO / "ros2_ws"
DOMAIN_RANGE = range(1, 101)
"""Domain ids handed out (0 is everybody's default; > 101 runs out of ports on Linux)."""
LOCK_DIR = Path(tempfile.gettempdir())

T = TypeVar("T")

_domain_lock: IO[str] | None = None
_domain_id: int | None = None


def session_domain_id() -> int:
    """This test session's ROS domain id (the same on every call).

    Starts at ``$ROS_DOMAIN_ID`` if set (``scripts/test.sh`` sets one), else at a
    pid-derived id, and takes the first id in 1..100 whose lock file
    (``$TMPDIR/rbfntsm-ros-domain-<id>.lock``) no other live process holds. The lock
    is held until the process exits.
    """
    global _domain_lock, _domain_id
    if _domain_id is not None:
        return _domain_id
    try:
        start = int(os.environ.get("ROS_DOMAIN_ID", ""))
    except ValueError:
        start = 0
    if start not in DOMAIN_RANGE:
        start = DOMAIN_RANGE.start + os.getpid() % len(DOMAIN_RANGE)
    offset = start - DOMAIN_RANGE.start
    for k in range(len(DOMAIN_RANGE)):
        candidate = DOMAIN_RANGE.start + (offset + k) % len(DOMAIN_RANGE)
        lock = open(LOCK_DIR / f"rbfntsm-ros-domain-{candidate}.lock", "a+")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _domain_lock, _domain_id = lock, candidate
        return candidate
    _domain_id = start  # every id locked: share, as before locks existed
    return start


def _install_active(pkg: str) -> bool:
    """Is ``pkg``'s colcon install on this interpreter's path (``scripts/env.sh`` sourced)?"""
    lib = WORKSPACE / "install" / pkg / "lib"
    sites = {site.resolve() for site in lib.glob("python3*/site-packages")}
    return bool(sites) and any(Path(entry).resolve() in sites for entry in sys.path if entry)


def ros_env(overrides: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment for a node process: this one, on the session domain, loopback only.

    ``PYTHONPATH`` gets the source package of every ``ros2_ws/src`` package whose
    install is not active (so ``python -m`` finds it without a build);
    ``PYTHONUNBUFFERED`` makes logs reach the files as they are written.
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(session_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    sources = [str(p) for p in sorted((WORKSPACE / "src").glob("*"))
               if (p / "setup.py").is_file() and not _install_active(p.name)]
    env["PYTHONPATH"] = os.pathsep.join(
        sources + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update(overrides or {})
    return env


def node_command(pkg: str, exe: str, module: str) -> list[str]:
    """argv prefix running executable ``exe`` of ``pkg``: installed if usable, else ``-m``.

    Append ``--ros-args ...`` to it. The installed script is colcon's
    (``ros2_ws/install/<pkg>/lib/<pkg>/<exe>``), run with this interpreter; it is
    used when it exists and the install is on this interpreter's path (the tests
    run from ``scripts/test.sh``). Otherwise ``python -m module`` from the sources.
    """
    installed = WORKSPACE / "install" / pkg / "lib" / pkg / exe
    if installed.is_file() and _install_active(pkg):
        return [sys.executable, str(installed)]
    return [sys.executable, "-m", module]


@dataclass
class NodeProcess:
    """A started node process and where its output goes."""

    name: str
    cmd: list[str]
    process: subprocess.Popen[bytes]
    stdout_path: Path
    stderr_path: Path
    _files: list[IO[bytes]] = field(default_factory=list, repr=False)

    @property
    def pid(self) -> int:
        return self.process.pid

    def running(self) -> bool:
        return self.process.poll() is None

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def output(self) -> str:
        """stdout then stderr (rclpy logs to stderr)."""
        return self.stdout() + self.stderr()


@dataclass(frozen=True)
class StopResult:
    """How a node process ended."""

    returncode: int
    """Exit code; negative: killed by that signal."""
    stdout: str
    stderr: str
    killed: bool
    """SIGKILL was needed (the signal did not stop it within the timeout)."""

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


def _default_name(cmd: Sequence[str]) -> str:
    if len(cmd) > 2 and cmd[1] == "-m":
        return cmd[2].rsplit(".", 1)[-1]
    if len(cmd) > 1 and cmd[0] == sys.executable:
        return Path(cmd[1]).name
    return Path(cmd[0]).name


def start_node(cmd: Sequence[str], env: Mapping[str, str] | None = None, *,
               name: str | None = None, log_dir: str | os.PathLike[str] | None = None,
               cwd: str | os.PathLike[str] | None = None,
               preexec_fn: Callable[[], None] | None = None) -> NodeProcess:
    """Start ``cmd`` with :func:`ros_env` (plus ``env`` overrides), output to log files.

    Logs go to ``log_dir`` (a new temporary directory if None) as ``<name>.stdout``
    and ``<name>.stderr``. The process gets its own process group, so :func:`stop`
    signals it and its children alone. ``preexec_fn`` runs in the child before the
    command (a resource limit: ``resource.setrlimit``).
    """
    name = name or _default_name(cmd)
    directory = Path(log_dir) if log_dir is not None else Path(
        tempfile.mkdtemp(prefix=f"rbfntsm-{name}-"))
    directory.mkdir(parents=True, exist_ok=True)
    stdout_path, stderr_path = directory / f"{name}.stdout", directory / f"{name}.stderr"
    out, err = stdout_path.open("wb"), stderr_path.open("wb")
    try:
        process = subprocess.Popen(list(cmd), env=ros_env(env), stdout=out, stderr=err,
                                   stdin=subprocess.DEVNULL, cwd=cwd, start_new_session=True,
                                   preexec_fn=preexec_fn)
    except BaseException:
        out.close()
        err.close()
        raise
    return NodeProcess(name, list(cmd), process, stdout_path, stderr_path, [out, err])


def stop(handle: NodeProcess, sig: int = signal.SIGINT, timeout: float = 10.0) -> StopResult:
    """Send ``sig`` and wait up to ``timeout`` s; SIGKILL the group if it is still alive.

    Returns the exit code, the logs and whether SIGKILL was needed (a clean
    shutdown has ``killed`` False and, for our nodes, ``returncode`` 0).
    """
    killed = False
    if handle.running():
        handle.process.send_signal(sig)
        try:
            handle.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            killed = True
            try:
                os.killpg(handle.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            handle.process.wait(timeout=10.0)
    for file in handle._files:
        file.close()
    return StopResult(handle.process.returncode, handle.stdout(), handle.stderr(), killed)


def wait_for(predicate: Callable[[], T], timeout: float = 10.0, interval: float = 0.02,
             message: str | Callable[[], str] = "condition") -> T:
    """Call ``predicate`` every ``interval`` s until it returns a truthy value; return it.

    Raises TimeoutError naming ``message`` (a string or a callable building one, e.g.
    to include a node's log) if ``timeout`` s pass first.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            text = message() if callable(message) else message
            raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {text}")
        time.sleep(interval)


class Collector:
    """Messages received on one subscription, thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._messages: list[Any] = []

    def __call__(self, message: Any) -> None:
        with self._lock:
            self._messages.append(message)

    @property
    def messages(self) -> list[Any]:
        with self._lock:
            return list(self._messages)

    def __len__(self) -> int:
        with self._lock:
            return len(self._messages)

    def wait_for_count(self, count: int, timeout: float = 10.0) -> list[Any]:
        wait_for(lambda: len(self) >= count, timeout,
                 message=lambda: f"{count} messages (have {len(self)})")
        return self.messages


class RosTestNode:
    """An rclpy node in the test process, in a dedicated Context on the session domain.

    Use as a context manager; a background thread spins its executor until exit::

        with RosTestNode("probe") as ros:
            pub = ros.publisher(JointState, "/joint_states")
            ros.wait_for_subscribers(pub)
            got = ros.subscribe(Float64MultiArray, "/effort_controller/commands")
            pub.publish(msg)
            got.wait_for_count(1)

    Its own ``Context`` (``rclpy.init(context=...)`` without signal handlers) keeps
    it apart from other test nodes and from the default context.
    """

    def __init__(self, name: str = "test_node", *, domain_id: int | None = None,
                 parameters: Sequence[Any] = ()) -> None:
        self.name = name
        self.domain_id = session_domain_id() if domain_id is None else domain_id
        self._parameters = list(parameters)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.context: Any = None
        self.node: Any = None
        self.executor: Any = None

    def __enter__(self) -> RosTestNode:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        # discovery stays on this machine; rmw reads it when the context is created
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(self.name, context=self.context,
                                          parameter_overrides=self._parameters)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self._thread = threading.Thread(target=self._spin, name=f"spin-{self.name}",
                                            daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down under us while closing
                if self._stop.is_set() or not self.context.ok():
                    return
                raise

    def close(self) -> None:
        """Stop spinning, destroy the node and shut the context down (idempotent)."""
        import rclpy

        # an ActionClient made on the node would keep its participant to the exit handlers
        from rbfntsm_controller.nodes.runner import destroy_node_fully

        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        try:
            if self.executor is not None:
                self.executor.shutdown()
            if self.node is not None:
                destroy_node_fully(self.node)
        finally:
            self.executor = self.node = None
            if self.context is not None:
                rclpy.try_shutdown(context=self.context)

    def in_spin_thread(self, call: Callable[[], T], timeout: float = 10.0) -> T:
        """``call()`` run by the spinning thread, its result returned here.

        rclpy's ActionClient is not thread-safe (``send_goal_async`` and the executor
        race on its table of pending requests, and a response can be dropped): calls
        that send requests go through here.
        """
        task = self.executor.create_task(call)
        return wait_for(lambda: task.done(), timeout, message="the spin thread") and \
            task.result()

    def publisher(self, msg_type: Any, topic: str, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10, *,
                  raw: bool = False) -> Collector:
        """Subscribe and collect every message (rclpy objects, or bytes if ``raw``)."""
        collector = Collector()
        self.node.create_subscription(msg_type, topic, collector, qos, raw=raw)
        return collector

    def wait_for_subscribers(self, publisher: Any, count: int = 1,
                             timeout: float = 10.0) -> None:
        """Wait until ``count`` subscriptions matched ``publisher`` (discovery done)."""
        wait_for(lambda: publisher.get_subscription_count() >= count, timeout,
                 message=f"{count} subscriber(s) on {publisher.topic_name}")

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 10.0) -> None:
        wait_for(lambda: self.node.count_publishers(topic) >= count, timeout,
                 message=f"{count} publisher(s) on {topic}")
