"""Replaying recorded runs: through the controller (``rbfntsm-replay``) and into a plant.

- :func:`~.recorded.load_recorded_run`: a bag -> the controller's inputs in recorded
  order, the recorded commands, the parameters it ran with;
- :func:`~.controller.replay_controller`: those inputs through a fresh
  :class:`~rbfntsm_controller.session.ControllerSession` (the node's code path),
  paired with the recorded commands and compared;
- :mod:`.deviation`: per-joint max/RMS deviation and the first parting, shared with
  the open-loop plant replay of ``arm_sim`` (``rbfntsm-replay-plant``).
"""

from .controller import ComputedCommand, ControllerReplay, replay_bag, replay_controller
from .deviation import Deviation, Parting, compare
from .recorded import InputKind, RecordedCommand, RecordedInput, RecordedRun, load_recorded_run

__all__ = ["ComputedCommand", "ControllerReplay", "Deviation", "InputKind", "Parting",
           "RecordedCommand", "RecordedInput", "RecordedRun", "compare", "load_recorded_run",
           "replay_bag", "replay_controller"]
