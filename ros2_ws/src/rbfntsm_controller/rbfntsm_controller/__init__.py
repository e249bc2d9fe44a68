"""rbfntsm_controller: model-free RBFNN-HOMS nonsingular terminal sliding-mode torque control."""

__version__ = "0.1.0"
