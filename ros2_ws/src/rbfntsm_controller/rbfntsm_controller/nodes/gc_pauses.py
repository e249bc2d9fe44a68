"""The garbage collector's pauses kept off the control loop.

CPython's cyclic collector stops every thread while it scans, and a full collection
walks every tracked object of the process. A configured controller holds about 250k
(rclpy, the message types, numpy, rosbags' type store): full collections paused the
control loop's thread 30-200 ms (measured in the controller process). rclpy also makes
about six Python objects per point of each FollowJointTrajectory goal, and keeps the
goal for ``result_timeout`` after it ends.

So the controller collects once when it is configured and then *freezes*
(:func:`gc.freeze`): the objects alive at that moment are never scanned again, and are
still freed by reference counting as usual. It freezes again after rclpy has built
each goal. What the collector still scans is the little the control loop and the
trajectory intake (arrays, not objects: :mod:`rbfntsm_controller.trajectory_points`)
allocate. The cost: a reference cycle that is already garbage when a freeze happens
is never collected; goals are seconds apart, and the soak benchmark measures the RSS.
"""

from __future__ import annotations

import gc


def settle() -> None:
    """Collect everything once, then freeze what is left (at configuration)."""
    gc.collect()
    gc.freeze()


def freeze_new() -> None:
    """Freeze what was made since the last freeze (a goal just built by rclpy)."""
    gc.freeze()


def thaw() -> None:
    """Let the collector scan everything again (at cleanup: the session is dropped)."""
    gc.unfreeze()
