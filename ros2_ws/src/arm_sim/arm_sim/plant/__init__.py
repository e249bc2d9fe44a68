"""The simulated plant: Pinocchio models and the integrator.

>>> from arm_sim.plant import load_arm, ArmSimulator
>>> arm = load_arm("paper_2dof")            # or "ur5", "panda", "path/to/robot.urdf"
>>> sim = ArmSimulator(arm, substep=1e-3)
>>> sim.reset([0.1, 0.0])
>>> sim.step([0.0, 0.0], 0.01)              # hold a torque for 10 ms
>>> m = sim.measure()                       # time, position, velocity, effort
>>> arm.mass_matrix(m.position), arm.gravity(m.position)
"""

from .model import PAPER_ARM, ArmModel, load_arm, paper_arm
from .simulator import ArmSimulator, Disturbance, Friction, Measurement

__all__ = ["PAPER_ARM", "ArmModel", "ArmSimulator", "Disturbance", "Friction", "Measurement",
           "load_arm", "paper_arm"]
