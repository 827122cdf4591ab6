"""The controller's model of the robot, one per seed: S copies of the model's dynamics with inertial parameters of
their own, for a run that learns the model (``learning.model.learn``, :mod:`fel.learning.model`).

Each call takes arrays with the seed as the leading axis, (S, ..., nv), as
:class:`fel.model.robot.Robot`'s batched calls
do, and evaluates seed s's rows on seed s's model. Without model learning the experiment uses the shared
:class:`~fel.model.robot.Robot` itself, which gives the same numbers faster.
"""

from __future__ import annotations

import numpy as np

from fel.model.robot import Robot


class SeedModels:
    """S copies of ``robot``'s dynamics (see the module docstring).

    Args:
        robot: the model (its URDF's parameters are every copy's start).
        n_seeds: S.
    """

    def __init__(self, robot: Robot, n_seeds: int):
        self.reference = robot
        self.copies = [robot.copy() for _ in range(n_seeds)]
        self.nv = robot.nv
        self.friction: list[tuple[np.ndarray, np.ndarray, float] | None] = [None] * n_seeds

    def subset(self, seeds: np.ndarray) -> SeedModels:
        """The models of the seeds at the batch positions ``seeds`` (S',), shared with this object (not copies)."""
        part = SeedModels.__new__(SeedModels)
        part.reference, part.nv = self.reference, self.nv
        part.copies = [self.copies[int(s)] for s in seeds]
        part.friction = [self.friction[int(s)] for s in seeds]
        return part

    def parameters(self) -> np.ndarray:
        """(S, n_bodies, 10) every copy's body parameters (:mod:`fel.model.inertial`)."""
        return np.stack([c.body_parameters() for c in self.copies])

    def set_parameters(self, seed_index: int, parameters: np.ndarray) -> None:
        """Give seed ``seed_index``'s copy the body parameters (n_bodies, 10)."""
        self.copies[seed_index].set_body_parameters(parameters)

    def set_friction(self, seed_index: int, viscous: np.ndarray, coulomb: np.ndarray, smoothing: float) -> None:
        """Give seed ``seed_index``'s model joint friction ``viscous v + coulomb tanh(v / smoothing)`` (nv,) each
        [N m s/rad], [N m]; the model's inverse dynamics then include it (``u_ff`` compensates it)."""
        self.friction[seed_index] = (np.array(viscous, dtype=float), np.array(coulomb, dtype=float), float(smoothing))

    def _friction(self, s: int, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Seed s's friction torque at ``v`` (..., nv) and its derivative d/dv (diagonal, (..., nv))."""
        viscous, coulomb, smoothing = self.friction[s]
        slope = np.tanh(v / smoothing)
        return viscous * v + coulomb * slope, viscous + coulomb * (1.0 - slope ** 2) / smoothing

    def _each(self, name: str, *arrays: np.ndarray):
        results = [getattr(c, name)(*(x[s] for x in arrays)) for s, c in enumerate(self.copies)]
        if isinstance(results[0], tuple):
            return tuple(np.stack(parts) for parts in zip(*results))
        return np.stack(results)

    def inverse_dynamics_batch(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``f(q, v, a)`` by RNEA on each seed's model (plus its friction, if learned), (S, ..., nv) [N m]."""
        torque = self._each("inverse_dynamics_batch", q, v, a)
        for s in range(len(self.copies)):
            if self.friction[s] is not None:
                torque[s] += self._friction(s, v[s])[0]
        return torque

    def inverse_dynamics_derivatives(self, q: np.ndarray, v: np.ndarray, a: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(df/dq, df/dv, M)`` on each seed's model (friction included), each (S, ..., nv, nv)."""
        dq, dv, mass = self._each("inverse_dynamics_derivatives", q, v, a)
        for s in range(len(self.copies)):
            if self.friction[s] is not None:
                dv[s] += self._friction(s, v[s])[1][..., None] * np.eye(self.nv)
        return dq, dv, mass

    def forward_dynamics_derivatives(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(da/dq, da/dv, M^-1)`` of ABA on each seed's model, each (S, ..., nv, nv); with friction, of
        ``a(q, v, tau - tau_friction(v))``."""
        if all(f is None for f in self.friction):
            return self._each("forward_dynamics_derivatives", q, v, tau)
        net = np.array(tau, dtype=float)
        for s in range(len(self.copies)):
            if self.friction[s] is not None:
                net[s] = net[s] - self._friction(s, v[s])[0]
        dq, dv, minv = self._each("forward_dynamics_derivatives", q, v, net)
        for s in range(len(self.copies)):
            if self.friction[s] is not None:
                dv[s] -= minv[s] * self._friction(s, v[s])[1][..., None, :]
        return dq, dv, minv

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` on each seed's model, (S, ..., nv, nv)."""
        return self._each("mass_matrices", q)
