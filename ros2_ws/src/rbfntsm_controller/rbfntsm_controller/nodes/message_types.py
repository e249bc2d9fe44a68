"""rclpy message classes and QoS profiles for nodes that handle topics of any type
(the recorder, the bag player).
"""

from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..errors import BagError


def message_class(msgtype: str) -> type:
    """``pkg/msg/Name`` -> the rclpy message class (needed for the type support);
    BagError if it is not installed.
    """
    package, _, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"message type {msgtype} is not installed: {exc}") from exc


def keep_last_qos(depth: int, *, reliable: bool, transient_local: bool) -> QoSProfile:
    """Keep-last ``depth``, reliable or best effort, transient local or volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                    else DurabilityPolicy.VOLATILE))
