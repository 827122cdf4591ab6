"""fel's own engine: a batch of copies of a robot integrated under zero-order-hold torques by RK4 on Pinocchio's ABA.

The state is fel's: ``q`` (S, nv) one coordinate per velocity coordinate, a URDF ``continuous`` joint's being its
angle [rad] (integrated as ``theta += h v``, exactly Pinocchio's ``integrate`` on the circle); ABA gets Pinocchio's
``(cos theta, sin theta)`` (:mod:`fel.model.coordinates`).

Each control period ``dt`` the torque ``tau`` (S, nv) [N m] is held; the rigid-body dynamics
``a = ABA(q, v, tau - tau_friction(v))`` are integrated with ``substeps`` classical Runge-Kutta (RK4) steps. All S
copies (one per seed) are advanced together with one call of Pinocchio's batched ABA (``abaInParallel``) per RK4
stage, on one thread: fel parallelizes over seed batches in processes instead (:mod:`fel.runs.runner`;
``benchmarks/arm.py`` measures the rate).

Joint friction (``plant.friction``), evaluated at every RK4 stage::

    tau_friction(v) = viscous * v + coulomb * tanh(v / v_s)          [N m], per joint; v_s = plant.friction_smoothing

The ``tanh`` makes Coulomb friction smooth, so that RK4 integrates it; its slope ``coulomb / v_s`` at rest must stay
within RK4's stability at the substep (:func:`fel.plant.world.engine_factory` checks).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fel.model.coordinates import Coordinates
from fel.plant.engine import Engine, friction_coefficients, friction_torque


class PinocchioEngine(Engine):
    """S independent copies of a Pinocchio model (fixed base, 1-DoF joints) integrated by RK4.

    Args:
        model: The world's robot (a Pinocchio model; the engine keeps copies of it).
        n_copies: S.
        viscous, coulomb: (nv,) friction coefficients [N m s/rad], [N m], or None for none.
        smoothing: v_s [rad/s] of the Coulomb term.
    """

    THREADS = 1  # Pinocchio's batched calls run on one thread; seed batches run in processes

    def __init__(self, model: pin.Model, n_copies: int, viscous: np.ndarray | None = None,
                 coulomb: np.ndarray | None = None, smoothing: float = 0.01):
        self.model = model
        self.n_copies = int(n_copies)
        self.nv = model.nv
        self._pin = Coordinates(model).to_pinocchio  # fel's q (S, nv) -> Pinocchio's (S, nq)
        self._pool = pin.ModelPool(model, self.THREADS)
        # Pinocchio's batched calls take (nv, S) column-major arrays: the transposes of C-ordered (S, nv) arrays.
        self._acc = [np.zeros((self.nv, self.n_copies), order="F") for _ in range(4)]
        self._viscous, self._coulomb = friction_coefficients(viscous, coulomb, self.nv) or (None, None)
        self._smoothing = float(smoothing)

    def friction(self, v: np.ndarray) -> np.ndarray:
        """``tau_friction(v)`` (S, nv) [N m] (zero without friction)."""
        if self._viscous is None:
            return np.zeros_like(v)
        return friction_torque(v, self._viscous, self._coulomb, self._smoothing)

    def accelerations(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: int = 0) -> np.ndarray:
        """Batched ABA: accelerations (S, nv) [rad/s^2] (a view into an internal buffer)."""
        buffer = self._acc[out]
        if self._viscous is not None:
            tau = np.ascontiguousarray(tau - self.friction(v))
        pin.abaInParallel(self.THREADS, self._pool, self._pin(q).T, v.T, tau.T, buffer)
        return buffer.T

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, substeps: int) -> None:
        h = dt / substeps
        half = 0.5 * h
        sixth = h / 6.0
        tau = np.ascontiguousarray(tau)
        for _ in range(substeps):
            a1 = self.accelerations(q, v, tau, 0)
            q2 = q + half * v
            v2 = v + half * a1
            a2 = self.accelerations(q2, v2, tau, 1)
            q3 = q + half * v2
            v3 = v + half * a2
            a3 = self.accelerations(q3, v3, tau, 2)
            q4 = q + h * v3
            v4 = v + h * a3
            a4 = self.accelerations(q4, v4, tau, 3)
            q += sixth * (v + 2.0 * (v2 + v3) + v4)
            v += sixth * (a1 + 2.0 * (a2 + a3) + a4)
