"""The controller's side of its intake process (:mod:`.intake_node`): start, restart, stop.

The intake is started with the controller and again, at most once a
:data:`RESTART_INTERVAL_S`, whenever it exits on its own (a crash, a kill). Its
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
from collections.abc import Iterator
from typing import Any

from rclpy.impl.rcutils_logger import RcutilsLogger

from . import realtime
from .intake_link import Link, Reply, Request

RESTART_INTERVAL_S = 1.0
STOP_TIMEOUT_S = 3.0
MODULE = "rbfntsm_controller.nodes.intake_node"


class IntakeProcess:
    """The intake process of one controller node.

    Args:
        settings: what :class:`~.intake_node.IntakeNode` takes (JSON-able).
        logger: the controller's.
    """

    def __init__(self, settings: dict[str, Any], *, logger: RcutilsLogger) -> None:
        self._settings = settings
        self._logger = logger
        self._process: subprocess.Popen[bytes] | None = None
        self._link: Link | None = None
        self._started_at = 0.0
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
        command = [sys.executable, "-m", MODULE, "--link-fd", str(theirs.fileno()),
                   "--settings", json.dumps(self._settings)]
        try:
            # the intake decodes goals: it must never run before a joint state
            with realtime.ordinary_scheduling():
                self._process = subprocess.Popen(command, pass_fds=(theirs.fileno(),))
        finally:
            theirs.close()
        self._link = Link(ours, name="intake_link")
        self._started_at = time.monotonic()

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

    def lost(self) -> bool:
        """Whether the intake exited on its own; if so, and the last start is
        :data:`RESTART_INTERVAL_S` old, start another (logged).
        """
        if self._stopping or self._link is None or not self._link.closed.is_set():
            return False
        if time.monotonic() - self._started_at < RESTART_INTERVAL_S:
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
