"""Fast DDS over UDP only, by default, for the two nodes on the control path.

Fast DDS's shared-memory transport opens a reader's port the first time a writer sends
to it, in the writer's thread, and checks the port's listeners
(``SharedMemGlobal::Port::healthy_check``, Fast DDS 2.14). When a listener of a process
that has just joined the graph has not run yet, the writer sleeps
``healthy_check_timeout_ms / 3`` (333 ms) before it looks again. On the control path
the writer is the plant's tick (``/joint_states``) or the controller's step (the
command, ``~/law_state``): a ``ros2 topic echo /joint_states`` started on a loaded
machine stalled both for 331-339 ms, in each of 3 runs of 8 such joiners, and never
over UDP (largest gap 9-15 ms; ``benchmarks/joiner_stall.py``, docs/benchmarks.md). Over
UDP a send is one system call, and the round trip costs the same (median 434 us with
shared memory, 442 us over UDP, ``benchmarks/round_trip.py``).

So ``controller_node`` and ``plant_node`` set ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` for
their own process before ``rclpy.init``, unless the environment already chooses
(``FASTDDS_BUILTIN_TRANSPORTS`` or ``FASTRTPS_DEFAULT_PROFILES_FILE`` set) or another
middleware runs (``RMW_IMPLEMENTATION`` other than ``rmw_fastrtps_cpp``). Other
processes keep their transports and reach these two over UDP.

One case this cannot change: with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (or
``ROS_LOCALHOST_ONLY=1``), Jazzy's rmw_fastrtps configures the participant's transports
itself, shared memory and UDP, whatever the environment says
(``rmw_fastrtps_shared_cpp/src/participant.cpp``); the node says so in its log.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

TRANSPORTS_VARIABLE = "FASTDDS_BUILTIN_TRANSPORTS"
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
UDP_ONLY = "UDPv4"
FAST_DDS = "rmw_fastrtps_cpp"


def localhost_only(environ: MutableMapping[str, str]) -> bool:
    """Whether ROS 2 discovery is limited to this host (rmw_fastrtps then picks the
    transports itself).
    """
    return (environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST"
            or environ.get("ROS_LOCALHOST_ONLY") == "1")


def prefer_udp_transport(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` in ``environ`` (this process's
    environment) unless it already chooses; the line to log, or None when the
    environment's choice stands.
    """
    environ = os.environ if environ is None else environ
    if environ.get("RMW_IMPLEMENTATION", FAST_DDS) != FAST_DDS:
        return None
    if environ.get(TRANSPORTS_VARIABLE) or environ.get(PROFILES_VARIABLE):
        return None
    if localhost_only(environ):
        return ("ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: rmw_fastrtps uses shared memory "
                "here whatever FASTDDS_BUILTIN_TRANSPORTS says, and a process joining the "
                "graph can stall this node's writes for 333 ms (docs/real-robot.md)")
    environ[TRANSPORTS_VARIABLE] = UDP_ONLY
    return (f"Fast DDS over UDP only ({TRANSPORTS_VARIABLE}={UDP_ONLY}): its shared-memory "
            f"transport stalls a writer 333 ms when a process joins the graph; set "
            f"{TRANSPORTS_VARIABLE}=DEFAULT to keep it (docs/real-robot.md)")
