"""The control-law library: pure NumPy, no ROS import, any number of joints.

Build a law from parameters with :func:`make_law`, or instantiate a class directly.
Every law has ``reset()`` and ``step(q, dq, q_d, dq_d, ddq_d, period) -> LawOutput``.
"""

from .base import ControlLaw, LawOutput, LawRecord
from .baselines import ComputedTorque, DynamicsModel, EffortPid, TimeDelayPd
from .factory import make_law
from .powers import equivalent_term, sig, sliding_variable
from .rbfntsmstw import Rbfntsmstw
from .sliding import Ntsmc, SuperTwisting

__all__ = [
    "ComputedTorque", "ControlLaw", "DynamicsModel", "EffortPid", "LawOutput", "LawRecord",
    "Ntsmc", "Rbfntsmstw", "SuperTwisting", "TimeDelayPd", "equivalent_term", "make_law",
    "sig", "sliding_variable",
]
