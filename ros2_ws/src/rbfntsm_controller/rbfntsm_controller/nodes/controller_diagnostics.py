"""The controller's health as ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics``.

One status per controller, named after the node, as ``diagnostic_updater`` would
publish it: level OK while it controls, WARN while it skips states or sees none,
ERROR after a fault or a watchdog trip (until a new trajectory), and the figures an
operator reads (state age, steps, skipped states by reason, faults, trips,
saturation, restarts of the driver, timeouts); and a second status for the intake
process that takes trajectories and goals (up or down, its restarts).
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

from ..session import Health

DIAGNOSTICS_TOPIC = "/diagnostics"


def health_status(name: str, health: Health | None, *, lifecycle_state: str,
                  hardware_id: str = "") -> DiagnosticStatus:
    """One DiagnosticStatus of a controller (``health`` None: not configured)."""
    status = DiagnosticStatus(name=f"{name}: control loop", hardware_id=hardware_id)
    if health is None:
        status.level, status.message = DiagnosticStatus.WARN, f"{lifecycle_state}: not controlling"
        status.values = [KeyValue(key="lifecycle state", value=lifecycle_state)]
        return status
    skipped = sum(health.skipped.values())
    if lifecycle_state != "active":
        status.level, status.message = DiagnosticStatus.WARN, f"{lifecycle_state}: zero effort"
    elif health.safe_state == "zero_effort":
        status.level = DiagnosticStatus.ERROR
        status.message = f"watchdog tripped, zero effort: {health.last_trip}"
    elif health.safe_state == "timed out" or health.state_age is None:
        status.level, status.message = DiagnosticStatus.WARN, "no joint states"
    elif health.faults:
        status.level, status.message = DiagnosticStatus.WARN, f"{health.faults} fault(s)"
    elif skipped:
        status.level = DiagnosticStatus.WARN
        status.message = f"{skipped} joint state(s) skipped; last: {health.last_skip}"
    else:
        status.level, status.message = DiagnosticStatus.OK, "controlling"
    values = {
        "lifecycle state": lifecycle_state,
        "state age [s]": "none" if health.state_age is None else f"{health.state_age:.4f}",
        "control steps": str(health.steps),
        "skipped states": str(skipped),
        "last skip": health.last_skip,
        "faults": str(health.faults),
        "watchdog trips": str(health.trips),
        "last trip": health.last_trip,
        "saturated steps": str(health.saturated_steps),
        "driver restarts": str(health.restarts),
        "state timeouts": str(health.timeouts),
        "safe state": health.safe_state or "none",
        "unstamped driver": str(health.unstamped).lower(),
        "trajectory running": str(health.executing).lower(),
    }
    values.update({f"skipped: {kind}": str(count) for kind, count in
                   sorted(health.skipped.items())[:10]})
    status.values = [KeyValue(key=key, value=value) for key, value in values.items()]
    return status


def intake_status(name: str, *, up: bool, restarts: int, pid: int | None,
                  hardware_id: str = "") -> DiagnosticStatus:
    """The controller's intake process (trajectory topic, action server): OK while its
    link is up, ERROR while it is down (another is being started).
    """
    status = DiagnosticStatus(name=f"{name}: intake", hardware_id=hardware_id)
    if up:
        status.level, status.message = DiagnosticStatus.OK, "taking trajectories and goals"
    else:
        status.level = DiagnosticStatus.ERROR
        status.message = "down: trajectories and goals are not taken; starting another"
    status.values = [KeyValue(key="restarts", value=str(restarts)),
                     KeyValue(key="pid", value="none" if pid is None else str(pid))]
    return status


def diagnostic_array(stamp: Time, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """The message of one report."""
    return DiagnosticArray(header=Header(stamp=stamp), status=statuses)
