"""The engine interface: S copies of a robot (one per seed), each advanced under a torque held for ``dt``.

An engine owns what the world's robot is (its masses, its friction) and nothing of the controller: it takes the state
``q, v`` (S, nv) [rad, rad/s] and the torque ``tau`` (S, nv) [N m] and moves the state on by one control period.
"""

from __future__ import annotations

import abc

import numpy as np


class Engine(abc.ABC):
    """S copies of a robot integrated under zero-order-hold torques.

    Attributes:
        n_copies: S.
        nv: velocity coordinates of the robot (fel's configuration ``q`` has as many: one angle or length per
            1-DoF joint, :mod:`fel.model.coordinates`).
    """

    n_copies: int
    nv: int

    @abc.abstractmethod
    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, substeps: int) -> None:
        """Advance ``q``, ``v`` (S, nv), in place, by ``dt`` [s] under the constant torque ``tau`` (S, nv) [N m],
        in ``substeps`` integration steps."""


def friction_coefficients(viscous: np.ndarray | None, coulomb: np.ndarray | None, nv: int
                          ) -> tuple[np.ndarray, np.ndarray] | None:
    """``(viscous, coulomb)`` as (nv,) arrays [N m s/rad], [N m], or None when the joints have no friction at all
    (an engine then skips it, so that a plant without friction integrates exactly as before)."""
    if not ((viscous is not None and np.any(viscous)) or (coulomb is not None and np.any(coulomb))):
        return None
    return (np.asarray(viscous if viscous is not None else 0.0, dtype=float) * np.ones(nv),
            np.asarray(coulomb if coulomb is not None else 0.0, dtype=float) * np.ones(nv))


def friction_torque(v: np.ndarray, viscous: np.ndarray | float, coulomb: np.ndarray, smoothing: float
                    ) -> np.ndarray:
    """Joint friction ``viscous v + coulomb tanh(v / smoothing)`` [N m] at the velocities ``v`` (..., nv) [rad/s]
    (``viscous`` [N m s/rad], ``coulomb`` [N m] (nv,), ``smoothing`` v_s [rad/s]): what fel's engines subtract from
    the torque at every stage of their integrators."""
    return viscous * v + coulomb * np.tanh(v / smoothing)
