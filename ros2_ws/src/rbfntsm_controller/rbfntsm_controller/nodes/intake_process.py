"""The controller's side of its intake process (:mod:`.intake_node`): start, restart, stop.

The intake is started with the controller and again whenever it exits on its own (a
crash, a kill): at once after a run of :data:`STABLE_RUN_S` or more, else after a delay
that starts at :data:`RESTART_INTERVAL_S` and doubles with each such quick exit in a row,
up to :data:`RESTART_DELAY_MAX_S` (an intake that cannot start, a broken install, would
otherwise cost a Python start-up a second for as long as the controller runs). Its
requests come in through :attr:`IntakeProcess.requests`, taken by the controller
node's main thread.
"""

from __future__ import annotations

import json
import queue
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

from rclpy.impl.rcutils_logger import RcutilsLogger

from . import realtime
from .intake_link import Link, Reply, Request

RESTART_INTERVAL_S = 1.0
"""The delay before restarting an intake that exited within :data:`STABLE_RUN_S`, s."""
RESTART_DELAY_MAX_S = 30.0
STABLE_RUN_S = 10.0
"""An intake that ran this long, s, is restarted at once, and the delay starts over."""
STOP_TIMEOUT_S = 3.0
MODULE = "rbfntsm_controller.nodes.intake_node"


class IntakeProcess:
    """The intake process of one controller node.

    Args:
        settings: what :class:`~.intake_node.IntakeNode` takes (JSON-able).
        logger: the controller's.
        module: the module run as the intake (``python -m``; another in tests).
        clock: monotonic time, s (another in tests).
    """

    def __init__(self, settings: dict[str, Any], *, logger: RcutilsLogger,
                 module: str = MODULE, clock: Callable[[], float] = time.monotonic) -> None:
        self._settings = settings
        self._logger = logger
        self._module = module
        self._clock = clock
        self._process: subprocess.Popen[bytes] | None = None
        self._link: Link | None = None
        self._started_at = 0.0
        self._exited_at: float | None = None
        self._quick_exits = 0
        self._stopping = False
        self.restarts = 0
        self._start()

    @property
    def up(self) -> bool:
        """Whether the link to a running intake is open."""
        return self._link is not None and not self._link.closed.is_set()

    @property
    def pid(self) -> int | None:
        """The running intake's process id."""
        return None if self._process is None else self._process.pid

    def _start(self) -> None:
        ours, theirs = socket.socketpair()
        command = [sys.executable, "-m", self._module, "--link-fd", str(theirs.fileno()),
                   "--settings", json.dumps(self._settings)]
        try:
            # the intake decodes goals: it must never run before a joint state
            with realtime.ordinary_scheduling():
                self._process = subprocess.Popen(command, pass_fds=(theirs.fileno(),))
        finally:
            theirs.close()
        self._link = Link(ours, name="intake_link")
        self._started_at = self._clock()
        self._exited_at = None

    @property
    def reader_thread_id(self) -> int | None:
        """The native id of the link's reader thread (None before a start)."""
        return None if self._link is None else self._link.reader_thread_id

    def requests(self) -> Iterator[tuple[int, Request]]:
        """The requests that came since the last call, oldest first."""
        if self._link is None:
            return
        while True:
            try:
                yield self._link.incoming.get_nowait()
            except queue.Empty:
                return

    @property
    def restart_delay(self) -> float:
        """How long after its exit a lost intake is restarted, s (module docstring)."""
        if not self._quick_exits:
            return 0.0
        return min(RESTART_INTERVAL_S * 2.0 ** (self._quick_exits - 1), RESTART_DELAY_MAX_S)

    def lost(self) -> bool:
        """Whether the intake exited on its own and another was started now (logged);
        False while it runs, or while the restart delay runs.
        """
        if self._stopping or self._link is None or not self._link.closed.is_set():
            return False
        now = self._clock()
        if self._exited_at is None:  # seen for the first time (lost() is polled)
            self._exited_at = now
            lived = now - self._started_at
            self._quick_exits = self._quick_exits + 1 if lived < STABLE_RUN_S else 0
            if self._quick_exits > 1:
                self._logger.error(
                    f"the intake process exited {lived:.1f} s after its start, "
                    f"{self._quick_exits} times in a row: the next start in "
                    f"{self.restart_delay:g} s")
        if now - self._exited_at < self.restart_delay:
            return False
        code = self._reap()
        self._link.close()
        self.restarts += 1
        self._logger.error(f"the intake process (trajectories, goals) exited ({code}): "
                           "starting another")
        self._start()
        return True

    def reply(self, seq: int, status: Any) -> None:
        """Answer request ``seq``."""
        self.send(Reply(seq, status))

    def send(self, value: Any) -> None:
        """Send a value to the intake (dropped while it is down)."""
        if self._link is not None:
            self._link.send(value)

    def stop(self) -> None:
        """Close the link (the intake ends its goals and exits), then reap it."""
        self._stopping = True
        if self._link is not None:
            self._link.close()
        self._reap()

    def _reap(self) -> str:
        process, self._process = self._process, None
        if process is None:
            return "not running"
        try:
            code = process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            code = process.wait()
            return "killed after it did not exit in time"
        return f"exit code {code}"
