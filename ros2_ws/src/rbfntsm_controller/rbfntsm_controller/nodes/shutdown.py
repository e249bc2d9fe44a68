"""Stopping a node on SIGINT/SIGTERM while it can still publish its last message.

rclpy's own signal handlers shut the context down first, after which a publisher
fails ("publisher's context is invalid"), so a controller could not send its
final zero effort. Nodes here call ``rclpy.init(..., signal_handler_options=
SignalHandlerOptions.NO)`` and install :class:`StopRequest`: both signals only set
a flag, :func:`spin_until` returns, and the node publishes before it shuts down.

The EventsExecutor of this rclpy (7.1.6) runs no timer while it waits without a
timeout (``spin()`` busy-waits forever), so the loop waits in bounded
``spin_once`` slices, which also bounds the reaction time to a signal.
"""

from __future__ import annotations

import signal
from types import FrameType
from typing import Callable

import rclpy
from rclpy.executors import Executor

SPIN_SLICE_S = 0.05
"""Longest single executor wait, s: the latency of noticing a signal."""


class StopRequest:
    """SIGINT and SIGTERM set :attr:`signal_number` instead of raising or shutting down.

    Install it after creating the executor: an executor that installs its own
    handlers when constructed is then overridden.
    """

    def __init__(self) -> None:
        self.signal_number: int | None = None

    def install(self) -> "StopRequest":
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)
        return self

    def _handle(self, number: int, frame: FrameType | None) -> None:
        self.signal_number = number

    @property
    def requested(self) -> bool:
        return self.signal_number is not None

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signal_number).name if self.signal_number else "none"


def spin_until(executor: Executor, stop: StopRequest,
               done: Callable[[], bool] = lambda: False) -> None:
    """Run callbacks until a signal, ``done()``, or an external context shutdown."""
    while rclpy.ok(context=executor.context) and not stop.requested and not done():
        executor.spin_once(timeout_sec=SPIN_SLICE_S)
