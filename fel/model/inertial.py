"""A rigid body's 10 inertial parameters and their log-Cholesky parametrization (Rucker and Wensing, 2022).

Symbols (per body, about its joint's frame, Pinocchio's order):
    pi   (10,) ``(m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)`` [kg, kg m, kg m^2]: the body's
         dynamic parameters; the joint torques are linear in them, ``f(q, v, a) = Y(q, v, a) pi`` (the regressor).
    eta  (10,) ``(alpha, d_1, d_2, d_3, s_12, s_23, s_13, t_1, t_2, t_3)`` [1, 1, 1, 1, m, m, m, m, m, m]:
         the 4x4 pseudo-inertia ``J = U U^T`` with ``U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2],
         [0, 0, e^d3, t3], [0, 0, 0, 1]]``. Every eta is a physical body (m > 0, J positive definite, so the
         principal moments meet the triangle inequality), and every physical body has one eta.

Pinocchio 4 gives ``eta -> pi`` and its Jacobian (``pin.LogCholeskyParameters``); the inverse (``pi -> eta``) is the
"reversed" Cholesky factor of ``J``, written here.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_REVERSE = np.eye(4)[::-1]


def pseudo_inertia(parameters: np.ndarray) -> np.ndarray:
    """The 4x4 pseudo-inertia ``J`` [kg m^2, kg m, kg] of a body's dynamic parameters ``pi`` (10,)."""
    return np.asarray(pin.PseudoInertia.FromDynamicParameters(np.asarray(parameters, float)).toMatrix())


def is_physical(parameters: np.ndarray, tolerance: float = 0.0) -> bool:
    """Whether ``pi`` is a real rigid body: its pseudo-inertia positive definite (above ``tolerance`` times its
    largest eigenvalue), which holds mass > 0, a positive definite inertia and the triangle inequality."""
    eigenvalues = np.linalg.eigvalsh(pseudo_inertia(parameters))
    return bool(eigenvalues.min() > tolerance * max(float(eigenvalues.max()), 0.0) and eigenvalues.max() > 0)


def log_cholesky(parameters: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    """``eta`` (10,) of a body's ``pi`` (10,). A body whose pseudo-inertia is only semi-definite (a point mass, a
    rod with no inertia about its axis) is moved onto the physical set by raising the pseudo-inertia's eigenvalues to
    ``floor`` times the largest."""
    matrix = pseudo_inertia(parameters)
    eigenvalues, vectors = np.linalg.eigh(matrix)
    if eigenvalues.min() <= floor * eigenvalues.max():
        eigenvalues = np.maximum(eigenvalues, floor * eigenvalues.max())
        matrix = (vectors * eigenvalues) @ vectors.T
    upper = _REVERSE @ np.linalg.cholesky(_REVERSE @ matrix @ _REVERSE) @ _REVERSE
    alpha = np.log(upper[3, 3])
    u = upper / upper[3, 3]
    return np.array([alpha, np.log(u[0, 0]), np.log(u[1, 1]), np.log(u[2, 2]), u[0, 1], u[1, 2], u[0, 2],
                     u[0, 3], u[1, 3], u[2, 3]])


def parameters(eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pi, dpi/deta)``: (10,) and (10, 10), a body's dynamic parameters and their Jacobian at ``eta``."""
    lc = pin.LogCholeskyParameters(np.asarray(eta, dtype=float))
    return np.asarray(lc.toDynamicParameters()).copy(), np.asarray(lc.calculateJacobian()).copy()


def describe(parameters_: np.ndarray) -> dict[str, object]:
    """A body's parameters as a person reads them: mass [kg], centre of mass [m] and the inertia about it [kg m^2]
    (JSON-ready)."""
    inertia = pin.Inertia.FromDynamicParameters(np.asarray(parameters_, dtype=float))
    return {"mass": float(inertia.mass), "com": [float(x) for x in inertia.lever],
            "inertia": [[float(x) for x in row] for row in np.asarray(inertia.inertia)]}
