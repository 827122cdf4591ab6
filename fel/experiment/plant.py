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

    def linearization(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, substeps: int
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The hold interval's motion linearized about ``(q, v, tau)`` (..., nv): ``(A, B)``, (..., 2nv, 2nv) and
        (..., 2nv, nv), with ``d(q, v)_{k+1} = A d(q, v)_k + B dtau_k``.

        The continuous Jacobians ``J = [[0, I], [da/dq, da/dv]]``, ``[0; M^-1]`` (Pinocchio's ABA derivatives) are
        frozen at the interval's start and stepped as :meth:`step` steps: ``substeps`` RK4 steps, which on a linear
        system with a held input are the 4th-order Taylor series of the exponential of ``[[J, Bc], [0, 0]] h``.
        """
        nv = self.robot.nv
        shape = q.shape[:-1]
        fq, fv, ft = (np.ascontiguousarray(x.reshape(-1, nv)) for x in (q, v, tau))
        n = 2 * nv
        augmented = np.zeros((fq.shape[0], n + nv, n + nv))
        augmented[:, :nv, nv:n] = np.eye(nv)
        model, data = self.robot.model, self.robot.data
        for i in range(fq.shape[0]):
            da_dq, da_dv, minv = pin.computeABADerivatives(model, data, fq[i], fv[i], ft[i])
            augmented[i, nv:n, :nv] = da_dq
            augmented[i, nv:n, nv:n] = da_dv
            augmented[i, nv:n, n:] = minv
        z = augmented * (dt / substeps)
        step = np.eye(n + nv) + z
        term = z
        for order in (2, 3, 4):
            term = term @ z / order
            step = step + term
        whole = np.linalg.matrix_power(step, substeps) if substeps > 1 else step
        return whole[:, :n, :n].reshape(shape + (n, n)), whole[:, :n, n:].reshape(shape + (n, nv))
