"""The controller process and its intake process: what they say over a socket pair.

Trajectories and goals are taken in a process of their own (:mod:`.intake_node`):
rclpy deserialises a FollowJointTrajectory goal in C with the interpreter held (9 ms
per 1000 points), and a thread of the controller's process doing that delays the
control loop's thread by as much. The intake decodes each message into arrays and
sends the controller only values (below), pickled over a private socket pair it
inherited. The controller decides (prepare, start, cancel) and answers; the intake
publishes the verdict, and the controller tells it when goals end and what the
feedback is.

Either side sees the other's exit as the end of the link (EOF): the intake exits,
the controller starts a new intake.

The wire: one frame per value, a header (the pickle's length, the number of buffers
and each one's length), the pickle (protocol 5), then the buffers. The arrays of a
trajectory (a prepared 10000-point one holds 2.9 MB of them) go out of band: the
reader receives them straight into their memory with ``socket.recv_into``, which
releases the interpreter, so the control loop's thread is not held while they come.
Unpickled in band, they held it 2.5 ms (the pickle's bytes are copied twice, into
fresh memory, with the interpreter held), and the loop's joint-state callback began
up to 3-6 ms late under a flood of such trajectories.
"""

from __future__ import annotations

import itertools
import pickle
import queue
import socket
import struct
import threading
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..execution import GoalEvent
from ..params import ControllerParams
from ..session import PreparedGoal
from ..trajectory import JointTrajectory
from ..trajectory_status import TrajectoryStatus

REPLY_TIMEOUT_S = 5.0
"""How long the intake waits for the controller's verdict before rejecting, s."""
FRAME_HEADER = struct.Struct("!QI")
"""A frame's header: the pickle's length, the number of out-of-band buffers."""
BUFFER_LENGTH = struct.Struct("!Q")
MAX_FRAME_BYTES = 1 << 30
"""A frame longer than this is not from a peer of ours: the link ends (1 GiB; a
trajectory at the size bounds, 10000 points of 64 joints, is about 100 MB)."""
MAX_FRAME_BUFFERS = 1 << 12
"""Nor is a frame of more out-of-band buffers (a prepared goal has about ten)."""


class ToleranceEntry(NamedTuple):
    """One ``control_msgs/JointTolerance`` (fields by name, as the session reads them)."""

    name: str
    position: float
    velocity: float
    acceleration: float


class DurationFields(NamedTuple):
    """A ``builtin_interfaces/Duration``'s fields."""

    sec: int
    nanosec: int


class NoMultiDof(NamedTuple):
    """An empty ``multi_dof_trajectory`` (the intake refuses goals with one)."""

    points: tuple[()] = ()
    joint_names: tuple[()] = ()


class GoalFields(NamedTuple):
    """What of a FollowJointTrajectory goal the session reads besides its trajectory."""

    path_tolerance: tuple[ToleranceEntry, ...]
    goal_tolerance: tuple[ToleranceEntry, ...]
    goal_time_tolerance: DurationFields
    multi_dof_trajectory: NoMultiDof = NoMultiDof()


# -- intake -> controller --------------------------------------------------------------

@dataclass(frozen=True)
class TrajectoryRequest:
    """A trajectory (``source`` "topic": check and start it) or a goal ("action":
    check and prepare it, to be started by a :class:`StartRequest`).

    ``trajectory`` is the decoded message, not yet checked, or None when ``error``
    (reason, result code) says why the intake could not take it (too big, undecodable,
    multi-DOF). The intake also checks and prepares it (``prepared``), so that the
    controller's process only starts it: the controller prepares it again only when its
    parameters changed meanwhile.
    """

    source: str
    received_ns: int
    """The intake's wall clock when it came: the session's now; 0 under sim time (the
    intake does not follow /clock): the controller's clock when it takes the request."""
    trajectory: JointTrajectory | None
    points: int
    error: tuple[str, str] | None = None
    goal: GoalFields | None = None
    prepared: PreparedGoal | TrajectoryStatus | None = None
    """The verdict the intake reached with the controller's parameters of
    ``generation`` (:class:`Params`); None without them."""
    generation: int = -1


@dataclass(frozen=True)
class StartRequest:
    """Start the goal prepared under request ``token``, as goal ``goal_id`` (hex)."""

    token: int
    goal_id: str


@dataclass(frozen=True)
class CancelRequest:
    """Cancel goal ``goal_id`` if it is the one executed."""

    goal_id: str


Request = TrajectoryRequest | StartRequest | CancelRequest


# -- controller -> intake --------------------------------------------------------------

@dataclass(frozen=True)
class Reply:
    """The answer to request ``seq``: a TrajectoryStatus, or None (a cancel refused)."""

    seq: int
    status: TrajectoryStatus | None


@dataclass(frozen=True)
class Params:
    """The controller's parameters in force (configured, or retuned): generation
    ``generation``, counted by the controller.
    """

    generation: int
    params: ControllerParams


@dataclass(frozen=True)
class GoalsEnded:
    """Goals the control loop ended (oldest first)."""

    events: tuple[GoalEvent, ...]


@dataclass(frozen=True)
class Feedback:
    """The latest step's FollowJointTrajectory feedback, serialised (CDR)."""

    cdr: bytes


class Link:
    """One end of the socket pair: pickled values out, a reader thread for what comes in.

    Args:
        sock: this end.
        name: the reader thread's name.
    """

    def __init__(self, sock: socket.socket, *, name: str) -> None:
        self._sock = sock  # shut down by close(): that ends a read blocked in the reader
        self._send_lock = threading.Lock()
        self._seq = itertools.count(1)
        self._waiting: dict[int, tuple[threading.Event, list[Reply]]] = {}
        self._waiting_lock = threading.Lock()
        self.incoming: queue.SimpleQueue[Any] = queue.SimpleQueue()
        """What came that is not a reply (``(seq, request)`` at the controller)."""
        self.closed = threading.Event()
        self._reader = threading.Thread(target=self._read, name=name, daemon=True)
        self._reader.start()

    @property
    def reader_thread_id(self) -> int:
        """The native id of the reader thread."""
        assert self._reader.native_id is not None, "started in the constructor"
        return self._reader.native_id

    def send(self, value: Any) -> None:
        """Send one value; ignored once the link is closed."""
        buffers: list[pickle.PickleBuffer] = []
        data = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
        views = [buffer.raw() for buffer in buffers]
        header = FRAME_HEADER.pack(len(data), len(views)) + b"".join(
            BUFFER_LENGTH.pack(view.nbytes) for view in views)
        with self._send_lock:
            if self.closed.is_set():
                return
            try:
                self._sock.sendall(header + data)
                for view in views:
                    self._sock.sendall(view)
            except OSError:
                self.closed.set()

    def request(self, value: Request, timeout: float = REPLY_TIMEOUT_S) -> Reply:
        """Send a request and wait for its reply; TimeoutError if none comes in time or
        the link closes first.
        """
        seq = next(self._seq)
        done, slot = threading.Event(), list[Reply]()
        with self._waiting_lock:
            self._waiting[seq] = (done, slot)
        try:
            self.send((seq, value))
            if not done.wait(timeout) or not slot:
                raise TimeoutError("the controller did not answer" if not self.closed.is_set()
                                   else "the controller has gone")
            return slot[0]
        finally:
            with self._waiting_lock:
                self._waiting.pop(seq, None)

    def close(self) -> None:
        """Close this end (the other side sees EOF)."""
        with self._send_lock:
            self.closed.set()
            try:
                self._sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass  # the other end went first
            self._sock.close()
        self._reader.join(timeout=1.0)

    def _receive_into(self, memory: Any) -> None:
        """Fill ``memory`` (a writable buffer) from the socket; EOFError at its end."""
        view = memoryview(memory).cast("B")
        while view.nbytes:
            got = self._sock.recv_into(view)
            if not got:
                raise EOFError("the link ended")
            view = view[got:]

    def _receive_frame(self) -> Any:
        header = bytearray(FRAME_HEADER.size)
        self._receive_into(header)
        length, count = FRAME_HEADER.unpack(header)
        if count > MAX_FRAME_BUFFERS:
            raise EOFError(f"a frame of {count} buffers: not from the other end")
        lengths = bytearray(BUFFER_LENGTH.size * count)
        self._receive_into(lengths)
        sizes = [length, *(size for (size,) in BUFFER_LENGTH.iter_unpack(lengths))]
        if sum(sizes) > MAX_FRAME_BYTES:  # checked before anything of that size exists
            raise EOFError(f"a frame of {sum(sizes)} bytes: not from the other end")
        data = bytearray(length)
        self._receive_into(data)
        # np.empty: memory not filled first (with the interpreter held), only received into
        buffers = [np.empty(size, dtype=np.uint8) for size in sizes[1:]]
        for buffer in buffers:
            self._receive_into(buffer)
        return pickle.loads(data, buffers=buffers)

    def _read(self) -> None:
        try:
            while True:
                value = self._receive_frame()
                if isinstance(value, Reply):
                    with self._waiting_lock:
                        waiting = self._waiting.get(value.seq)
                    if waiting is not None:
                        waiting[1].append(value)
                        waiting[0].set()
                else:
                    self.incoming.put(value)
        except (EOFError, OSError):
            pass
        finally:
            self.closed.set()
            with self._waiting_lock:
                for done, _ in self._waiting.values():
                    done.set()
