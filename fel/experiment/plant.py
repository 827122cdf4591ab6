"""The plant: a batch of copies of the robot integrated under zero-order-hold torques.

Each control period ``dt`` the torque ``tau`` (S, nv) [N m] is held; the rigid-body dynamics ``a = ABA(q, v, tau)``
are integrated with ``substeps`` classical Runge-Kutta (RK4) steps. All S copies (one per seed) are advanced together
with one call of Pinocchio's batched ABA (``abaInParallel``) per RK4 stage, on one thread: fel parallelizes over seed
batches in processes instead (:mod:`fel.runner`; ``benchmarks/arm.py`` measures the rate).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fel.robot import Robot


class BatchPlant:
    """S independent copies of a robot (fixed base, ``nq == nv``) integrated by RK4.

    Args:
        robot: The robot.
        n_copies: S.
    """

    THREADS = 1  # Pinocchio's batched calls run on one thread; seed batches run in processes

    def __init__(self, robot: Robot, n_copies: int):
        self.robot = robot
        self.n_copies = int(n_copies)
        self._pool = pin.ModelPool(robot.model, self.THREADS)
        nv = robot.nv
        # Pinocchio's batched calls take (nv, S) column-major arrays: the transposes of C-ordered (S, nv) arrays.
        self._acc = [np.zeros((nv, self.n_copies), order="F") for _ in range(4)]

    def accelerations(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: int = 0) -> np.ndarray:
        """Batched ABA: accelerations (S, nv) [rad/s^2] (a view into an internal buffer)."""
        buffer = self._acc[out]
        pin.abaInParallel(self.THREADS, self._pool, q.T, v.T, tau.T, buffer)
        return buffer.T

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, substeps: int) -> None:
        """Advance ``q``, ``v`` (S, nv), in place, by ``dt`` [s] under constant ``tau`` (S, nv)."""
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

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Batched RNEA over any number of samples: q, v, a of shape (..., nv) -> torques of the same shape."""
        shape = q.shape
        nv = self.robot.nv
        q2 = np.ascontiguousarray(q.reshape(-1, nv))
        v2 = np.ascontiguousarray(v.reshape(-1, nv))
        a2 = np.ascontiguousarray(a.reshape(-1, nv))
        out = np.zeros((nv, q2.shape[0]), order="F")
        pin.rneaInParallel(self.THREADS, self._pool, q2.T, v2.T, a2.T, out)
        return out.T.reshape(shape)
