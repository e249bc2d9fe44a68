"""The simulated arm: torque held over a control period, physics in substeps.

Each substep computes ``ddq = aba(q, dq, tau_applied)`` and advances with
semi-implicit (symplectic) Euler, ``dq += h ddq; q = integrate(q, h dq)``, whose
energy error stays bounded; ``integrator="rk4"`` is the accurate, 4x dearer option.

The applied torque is the command clamped to the effort limits, plus ``G(q)`` when
the plant compensates gravity itself (as UR and Franka drivers do), minus viscous
and Coulomb friction, plus a disturbance. Measurements may carry Gaussian noise.
Every random draw comes from one seeded generator.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
import pinocchio as pin

from rbfntsm_controller.laws.portable import tanh

from ..errors import PlantError
from .model import ArmModel


class Friction(NamedTuple):
    """``tau_f = viscous dq + coulomb tanh(dq / coulomb_velocity)`` (N m s/rad, N m, rad/s)."""

    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_velocity: float = 1e-3


class Disturbance(NamedTuple):
    """``tau_d(t) = constant + amplitude sin(2 pi frequency t) + N(0, noise_std^2)`` (N m, Hz)."""

    constant: np.ndarray
    amplitude: np.ndarray
    frequency: float
    noise_std: np.ndarray


class Measurement(NamedTuple):
    """A sample of the state as a sensor sees it: rad, rad/s, and the applied torque."""

    time: float
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class ArmSimulator:
    """Integrates an :class:`ArmModel` under a held torque.

    Args:
        arm: the model.
        substep: physics step, s (default 1 ms).
        integrator: "euler" (semi-implicit) or "rk4".
        gravity_compensation: add G(q) to the command, as a driver that compensates
            gravity itself does.
        friction, disturbance: None for none.
        position_noise_std, velocity_noise_std: measurement noise, rad and rad/s.
        seed: seed of the generator behind noise and disturbance.
    """

    def __init__(self, arm: ArmModel, *, substep: float = 1e-3,
                 integrator: Literal["euler", "rk4"] = "euler",
                 gravity_compensation: bool = False, friction: Friction | None = None,
                 disturbance: Disturbance | None = None, position_noise_std: float = 0.0,
                 velocity_noise_std: float = 0.0, seed: int | None = 0) -> None:
        if not (np.isfinite(substep) and substep > 0):
            raise PlantError(f"physics substep must be > 0 s, got {substep}")
        if integrator not in ("euler", "rk4"):
            raise PlantError(f"integrator must be 'euler' or 'rk4', got {integrator!r}")
        if position_noise_std < 0 or velocity_noise_std < 0:
            raise PlantError("noise standard deviations must be >= 0")
        self.arm = arm
        self.substep = float(substep)
        self.integrator = integrator
        self.gravity_compensation = bool(gravity_compensation)
        self.friction = friction
        self.disturbance = disturbance
        self.position_noise_std = float(position_noise_std)
        self.velocity_noise_std = float(velocity_noise_std)
        self.seed = seed
        n = arm.n_joints
        self.reset(np.zeros(n), np.zeros(n))

    def reset(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Put the arm at ``position`` (rad) and ``velocity`` (rad/s), time 0, torque 0."""
        n = self.arm.n_joints
        position = np.array(position, dtype=float)
        velocity = np.zeros(n) if velocity is None else np.array(velocity, dtype=float)
        if position.shape != (n,) or velocity.shape != (n,):
            raise PlantError(f"initial state must have {n} positions and velocities")
        self.position, self.velocity = position, velocity
        self.time = 0.0
        self.applied_effort = np.zeros(n)
        self.rng = np.random.default_rng(self.seed)

    def measure(self) -> Measurement:
        """The current state as measured (with noise if configured)."""
        position, velocity = self.position, self.velocity
        if self.position_noise_std > 0:
            position = position + self.rng.normal(0.0, self.position_noise_std, position.shape)
        if self.velocity_noise_std > 0:
            velocity = velocity + self.rng.normal(0.0, self.velocity_noise_std, velocity.shape)
        return Measurement(self.time, position.copy(), velocity.copy(), self.applied_effort.copy())

    def clamp(self, effort: np.ndarray) -> np.ndarray:
        """The command limited to the model's effort limits."""
        # np.clip's values for finite efforts, at a third of its cost
        limits = self.arm.effort_limits
        return np.minimum(np.maximum(effort, -limits), limits)

    def step(self, effort: np.ndarray, duration: float) -> None:
        """Hold ``effort`` (N m, clamped to the limits) for ``duration`` s.

        Raises PlantError for a wrong shape or a non-finite command; the state may
        become non-finite if the arm diverges (check :meth:`is_finite`).
        """
        effort = np.asarray(effort, dtype=float)
        if effort.shape != (self.arm.n_joints,) or not np.isfinite(effort).all():
            raise PlantError(f"effort must be {self.arm.n_joints} finite values, got {effort}")
        if not duration > 0:
            raise PlantError(f"duration must be > 0 s, got {duration}")
        command = self.clamp(effort)
        self.applied_effort = command
        steps = max(1, round(duration / self.substep))
        h = duration / steps
        if self.integrator == "euler" and not (self.gravity_compensation or self.friction
                                               or self.disturbance):
            self._plain_euler(command, h, steps)
            return
        advance = self._rk4 if self.integrator == "rk4" else self._euler
        for _ in range(steps):
            advance(command, h)
            self.time += h

    def _plain_euler(self, command: np.ndarray, h: float, steps: int) -> None:
        """``_euler`` without the torque terms that are off: the hot loop of the
        offline experiment, kept free of attribute look-ups.
        """
        model, data, aba, integrate = self.arm.model, self.arm.data, pin.aba, pin.integrate
        position, velocity = self.position, self.velocity
        for _ in range(steps):
            velocity = velocity + h * aba(model, data, position, velocity, command)
            position = integrate(model, position, h * velocity)
        self.position, self.velocity = position, velocity
        self.time += steps * h

    def _torque(self, command: np.ndarray, position: np.ndarray, velocity: np.ndarray
                ) -> np.ndarray:
        torque = command
        if self.gravity_compensation:
            torque = torque + self.arm.gravity(position)
        if self.friction is not None:
            torque = torque - (self.friction.viscous * velocity + self.friction.coulomb
                               * tanh(velocity / self.friction.coulomb_velocity))
        if self.disturbance is not None:
            d = self.disturbance
            phase = 2 * math.pi * d.frequency * self.time
            torque = torque + d.constant + d.amplitude * math.sin(phase)
            if d.noise_std.any():
                torque = torque + self.rng.normal(0.0, 1.0, torque.shape) * d.noise_std
        return torque

    def _euler(self, command: np.ndarray, h: float) -> None:
        model, data = self.arm.model, self.arm.data
        tau = self._torque(command, self.position, self.velocity)
        acceleration = pin.aba(model, data, self.position, self.velocity, tau)
        self.velocity = self.velocity + h * acceleration
        self.position = pin.integrate(model, self.position, h * self.velocity)

    def _rk4(self, command: np.ndarray, h: float) -> None:
        model, data = self.arm.model, self.arm.data
        q0, v0 = self.position, self.velocity

        def derivative(q, v):
            return pin.aba(model, data, q, v, self._torque(command, q, v)).copy()

        a1 = derivative(q0, v0)
        v1 = v0 + 0.5 * h * a1
        a2 = derivative(pin.integrate(model, q0, 0.5 * h * v0), v1)
        v2 = v0 + 0.5 * h * a2
        a3 = derivative(pin.integrate(model, q0, 0.5 * h * v1), v2)
        v3 = v0 + h * a3
        a4 = derivative(pin.integrate(model, q0, h * v2), v3)
        self.position = pin.integrate(model, q0, h / 6 * (v0 + 2 * v1 + 2 * v2 + v3))
        self.velocity = v0 + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)

    def is_finite(self) -> bool:
        """Whether position and velocity are finite (no divergence to inf/NaN)."""
        values = self.position.tolist() + self.velocity.tolist()
        # a finite sum has finite terms; only an overflowing one needs the exact check
        return math.isfinite(sum(values)) or all(map(math.isfinite, values))
