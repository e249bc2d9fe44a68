"""Real-time scheduling of a node's threads: ``SCHED_FIFO`` at ``thread_priority``.

ros2_control's controller manager runs its update thread ``SCHED_FIFO`` at priority
50 when it may, and warns when it may not. This stack's control loop and simulated
plant do the same, at their ``thread_priority`` (1-99; 50 by default, as ros2_control;
0: ordinary scheduling), and the recorder below them (40 by default). On a
2-core machine running plant, controller, reference and recorder at 1 kHz, ordinary
scheduling left the plant's timer and the controller's step queued behind the recorder
and the trajectory intake: 60-84 % of the states answered, against 97-99.3 % with
these threads first (docs/benchmarks.md). The recorder runs first too, below the
control path: at ordinary scheduling it fell behind those threads, and a 10-minute
soak's bag lost 29 383 messages; at 40 it lost none of 1.79 million
(docs/real-robot.md).

Which threads: the middleware's (Fast DDS receives a joint state in a thread of its
own, named ``dds.*``, and hands it to the executor) and the one that spins the control
path, at ``thread_priority``. One step below them (:func:`interpreter_priority`), the
controller's other threads that take the Python interpreter: its main thread (it
starts trajectories, serves parameter sets) and the reader of the intake's link. The
loop needs the interpreter to run at all: an ordinary thread holding it, preempted by
any ordinary process of the machine, made the loop wait behind that process (priority
inversion); one step below, such a thread only waits for the control path. Not the
intake process, which decodes trajectories and goals: it is started, and stays, at
ordinary scheduling (:func:`ordinary_scheduling`). Nor other native threads
(OpenBLAS's workers spin while they wait for work). A thread keeps the policy
of the thread that created it, so the middleware's threads are set by thread id once
the node (and with it the DDS participant) exists. With another middleware than Fast
DDS only the control path's thread is raised.

Permission: root, ``CAP_SYS_NICE``, or an ``rtprio`` limit in
``/etc/security/limits.conf`` (docs/real-robot.md, as ros2_control documents it).
Without it the node logs one warning and runs with ordinary scheduling.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

MAX_THREAD_PRIORITY = 99
MIDDLEWARE_THREAD_PREFIX = "dds."
"""How Fast DDS names its threads (``dds.udp.7411``, ``dds.shm.7000``, ``dds.ev.0``)."""
HOW_TO_ALLOW = ("allow it with an rtprio limit (docs/real-robot.md) or set "
                "thread_priority 0")


def set_fifo(priority: int, thread_id: int = 0) -> str | None:
    """Run thread ``thread_id`` (0: the calling one) ``SCHED_FIFO`` at ``priority``
    (1-99), or ordinary (``SCHED_OTHER``) for 0; None, or why it could not.
    """
    if not 0 <= priority <= MAX_THREAD_PRIORITY:
        raise ValueError(f"thread_priority {priority} is not in [0, {MAX_THREAD_PRIORITY}]")
    policy = os.SCHED_FIFO if priority else os.SCHED_OTHER
    try:
        os.sched_setscheduler(thread_id, policy, os.sched_param(priority))
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def middleware_threads() -> list[int]:
    """The thread ids of Fast DDS's threads in this process (named ``dds.*``)."""
    found = []
    for task in Path("/proc/self/task").iterdir():
        try:
            name = (task / "comm").read_text()
        except OSError:  # the thread ended
            continue
        if name.startswith(MIDDLEWARE_THREAD_PREFIX):
            found.append(int(task.name))
    return found


def set_middleware_threads(priority: int) -> str | None:
    """:func:`set_fifo` for the middleware's threads (:func:`middleware_threads`);
    None, or why it could not.
    """
    for thread_id in middleware_threads():
        reason = set_fifo(priority, thread_id)
        if reason is not None and Path(f"/proc/self/task/{thread_id}").exists():
            return reason  # a thread that ended in between is no failure
    return None


def thread_policy(thread_id: int) -> tuple[int, int]:
    """The scheduling policy and priority of thread ``thread_id`` of this process."""
    return os.sched_getscheduler(thread_id), os.sched_getparam(thread_id).sched_priority


def run_first(priority: int, *, logger: Any, what: str, thread_id: int = 0) -> None:
    """Thread ``thread_id`` (0: the calling one) and the middleware's ``SCHED_FIFO`` at
    ``priority`` (nothing for 0), logged under ``what`` on ``logger`` (an rclpy logger):
    done, or the reason and ordinary scheduling.
    """
    run_threads_at(priority, [thread_id], logger=logger, what=what, middleware=True)


def interpreter_priority(priority: int) -> int:
    """The priority, one below the control path's ``priority``, of a controller's other
    threads that take the interpreter (0 for 0: ordinary scheduling).
    """
    return max(priority - 1, 1) if priority else 0


def run_threads_at(priority: int, thread_ids: Iterable[int], *, logger: Any, what: str,
                   middleware: bool = False) -> None:
    """Threads ``thread_ids`` (0: the calling one), and with ``middleware`` the
    middleware's first, ``SCHED_FIFO`` at ``priority`` (nothing for 0), logged under
    ``what``: done, or the reason and ordinary scheduling.
    """
    if priority == 0:
        return
    refused = set_middleware_threads(priority) if middleware else None
    for thread_id in thread_ids:
        if refused is not None:
            break
        refused = set_fifo(priority, thread_id)
    if refused is None:
        logger.info(f"{what}: SCHED_FIFO priority {priority}")
    else:
        logger.warning(f"{what}: cannot run SCHED_FIFO ({refused}), ordinary scheduling; "
                       f"{HOW_TO_ALLOW}")


@contextlib.contextmanager
def ordinary_scheduling() -> Iterator[None]:
    """The calling thread at ordinary scheduling meanwhile, then as it was: a process it
    starts (which takes its policy) begins, and stays, at ordinary scheduling.
    """
    policy, priority = thread_policy(0)
    if policy == os.SCHED_OTHER:
        yield
        return
    set_fifo(0)
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, os.sched_param(priority))
