"""One way to run a node: start-up, spinning, a stop on a signal, shutdown, the exit code.

Every executable of the stack (controller_node, reference_node, recorder, bag_player,
plant_node, send_trajectory) has ``main()`` call :func:`run_node`:

1. ``rclpy.init`` without rclpy's signal handlers: those shut the context down
   first, after which a publisher fails ("publisher's context is invalid"), so a
   controller could not send its final zero effort. SIGINT and SIGTERM only set a
   flag (:class:`StopRequest`), so a signal never lands in the middle of a callback
   (a bag write).
2. The node is built, then the garbage collector settles (:mod:`.gc_pauses`): a
   full collection walks every object made at start-up and stops the process while
   it does (30-200 ms in a configured controller). A library error
   (:class:`~rbfntsm_controller.errors.RbfntsmError`) or rclpy's
   ``ParameterException`` is logged fatal under the node's name and ``main()``
   returns ``start_error_code``, without a traceback.
3. An EventsExecutor spins it in bounded ``spin_once`` slices until a signal,
   ``done(node)`` or a shutdown of the context from outside: in this rclpy (7.1.6)
   the EventsExecutor runs no timer while it waits without a timeout (``spin()``
   busy-waits forever), and the slice bounds the reaction time to a signal.
   ``step(node)``, when given, runs before each wait, for a node that works between
   callbacks (bag_player's pacing), and returns the longest wait it allows.
4. ``before_shutdown(node)``: spinning is over, the context still valid, so the node
   can still publish its last message (the controller's zero effort) or close what
   it writes (the recorder's bag). Then the executor, the node (all of it:
   :func:`destroy_node_fully`) and the context go.

A library error while running (in a callback, ``step`` or ``before_shutdown``) is
logged fatal and gives :data:`RUN_ERROR_CODE`; otherwise ``main()`` returns
``exit_code(node)``.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..errors import RbfntsmError
from . import gc_pauses

SPIN_SLICE_S = 0.05
"""Longest single executor wait, s: the latency of noticing a signal."""
RUN_ERROR_CODE = 1
"""Exit code after a library error while the node ran."""

N = TypeVar("N", bound=Node)


class StopRequest:
    """SIGINT and SIGTERM set :attr:`signal_number` instead of raising or shutting down.

    Install it again after creating an executor: the EventsExecutor installs its own
    handlers when constructed.
    """

    def __init__(self) -> None:
        self.signal_number: int | None = None

    def install(self) -> StopRequest:
        """Take SIGINT and SIGTERM (they only set :attr:`signal_number`)."""
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)
        return self

    def _handle(self, number: int, frame: FrameType | None) -> None:
        self.signal_number = number

    @property
    def requested(self) -> bool:
        """Whether a stop signal came."""
        return self.signal_number is not None

    @property
    def signal_name(self) -> str:
        """The name of the signal that came (``SIGINT``), or ``none``."""
        return signal.Signals(self.signal_number).name if self.signal_number else "none"


def spin_until(executor: Executor, stop: StopRequest, done: Callable[[], bool],
               step: Callable[[], float | None] | None = None) -> None:
    """Run callbacks until a signal, ``done()``, or an external context shutdown.

    ``step()`` runs before each wait and returns the longest wait it allows, s (None:
    a whole slice).
    """
    while executor.context.ok() and not stop.requested and not done():
        wait = step() if step is not None else None
        if done():
            return
        executor.spin_once(timeout_sec=SPIN_SLICE_S if wait is None
                           else max(0.0, min(wait, SPIN_SLICE_S)))


def run_node(make_node: Callable[[], N], *, name: str, cannot_start: str,
             args: list[str] | None = None, start_error_code: int = 1,
             done: Callable[[N], bool] = lambda node: False,
             step: Callable[[N], float | None] | None = None,
             before_shutdown: Callable[[N], None] | None = None,
             exit_code: Callable[[N], int] = lambda node: 0) -> int:
    """Run the node ``make_node()`` builds, as the module docstring says; the exit code.

    Args:
        make_node: builds the node (in the initialised context).
        name: the node's name, for the log line of a node that could not be built.
        cannot_start: that line's words before the error ("invalid parameters").
        args: the command line, for ``rclpy.init`` (None: ``sys.argv``).
        start_error_code: the exit code when the node could not be built.
        done: the node's run is over (a reference published, a plant at stop_after).
        step: the node's work between callbacks; returns the longest wait, s.
        before_shutdown: the node's last words (publish, close), still in a valid context.
        exit_code: the exit code of a run without library error (also after a signal).
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        stop = StopRequest().install()  # a signal while building stops the node once built
        try:
            node = make_node()
        except (RbfntsmError, ParameterException) as exc:
            rclpy.logging.get_logger(name).fatal(f"{cannot_start}: {exc}")
            return start_error_code
        gc_pauses.settle()
        return _run(node, stop, done=done, step=step, before_shutdown=before_shutdown,
                    exit_code=exit_code)
    finally:
        rclpy.try_shutdown()


def _run(node: N, stop: StopRequest, *, done: Callable[[N], bool],
         step: Callable[[N], float | None] | None,
         before_shutdown: Callable[[N], None] | None, exit_code: Callable[[N], int]) -> int:
    failed = False
    executor = EventsExecutor()
    stop.install()
    try:
        executor.add_node(node)
        spin_until(executor, stop, lambda: done(node),
                   None if step is None else lambda: step(node))
        if stop.requested:
            node.get_logger().info(f"{stop.signal_name}: stopping")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RbfntsmError as exc:
        node.get_logger().fatal(str(exc))
        failed = True
    finally:
        try:
            if before_shutdown is not None:
                before_shutdown(node)
        except RbfntsmError as exc:
            node.get_logger().fatal(str(exc))
            failed = True
        finally:
            executor.shutdown()
            destroy_node_fully(node)
    return RUN_ERROR_CODE if failed else exit_code(node)


def destroy_node_fully(node: Node) -> None:
    """``node.destroy_node()``, and what it leaves alive in this rclpy (7.1.6).

    An action server or client (a waitable of the node) and a lifecycle node's state
    machine each hold the rcl node, so ``destroy_node`` alone leaves it, and with it the
    process's DDS participant and rmw's graph thread, alive until the process exits.
    There Fast DDS's exit handler deleted the participant while that thread still
    waited on it: heap corruption ("malloc_consolidate(): unaligned fastbin chunk
    detected", SIGABRT) after a clean stop, in 4 of about 170 stops of a controller whose
    main thread ran SCHED_FIFO. Destroyed here, the participant goes with the last node.
    """
    for waitable in list(node.waitables):
        destroy = getattr(waitable, "destroy", None)  # ActionServer, ActionClient
        if callable(destroy):
            destroy()
    state_machine = getattr(node, "_state_machine", None)  # rclpy.lifecycle's, private
    node.destroy_node()
    if state_machine is not None:
        state_machine.destroy_when_not_in_use()
