"""Learning the model as well as the plan: the inertial parameters of the controller's model, identified from each
cycle's own data, physically consistent by construction (``learning.model``).

Kawato's feedback error learning (the paper's Fig. 1a) adapts the inverse dynamics model; the paper's adapts the plan.
fel does both: the model learns the dynamics' error from what the robot did, the plan (:mod:`fel.learning.learner`,
:mod:`fel.learning.gauss_newton`) learns the motion's from the stabilizing feedback and its target prior.

Symbols (per seed; the code carries a leading seed axis S):
    pi_b   (10,) the dynamic parameters of body b (:mod:`fel.model.inertial`); ``f(q, v, a) = sum_b Y_b(q, v, a) pi_b``
    eta_b  (10,) its log-Cholesky parameters: ``pi_b = pi(eta_b)`` is a real rigid body for every ``eta_b``
    tau_k  (nv,) the torque commanded over control step k [N m] (``u_ff + B u_fb``)

The data of cycle h. Over each hold interval ``[t_k, t_k + dt]`` the torque is constant, so, to second order in dt,
``tau_k = Y(q_m, v_m, a_k) pi`` with the interval's midpoint ``q_m = (q_k + q_{k+1}) / 2``, ``v_m`` likewise and its
mean acceleration ``a_k = (v_{k+1} - v_k) / dt``, all from the measured states (no differentiation twice, no filter:
measurement noise enters ``a_k`` once, divided by dt). The cycle's normal equations, over the learned bodies' columns
``Y_L`` (the other bodies keep the URDF's parameters, ``r_k = tau_k - Y_F pi_F``)::

    H_h = lambda H_{h-1} + sum_k Y_L,k^T Y_L,k,    b_h = lambda b_{h-1} + sum_k Y_L,k^T r_k     (lambda: forgetting)

The update. After each cycle, a few Levenberg-Marquardt steps on the physical parametrization::

    minimize_eta   1/2 pi(eta)^T H_h pi(eta) - b_h^T pi(eta) + rho/2 |eta - eta_URDF|^2

``rho = prior * mean diag(J^T H_0 J)`` (J = dpi/deta at the URDF's values, H_0 the first cycle's data): a weak pull
toward the URDF along the directions the motion does not excite, so that unseen parameters do not wander. The learned
model then feeds everything the controller takes from its model: ``u_ff``, ``J = df/dtheta``, the closed-loop model
of the second-order rule.
"""

from __future__ import annotations

import logging

import numpy as np

from fel.config.model import ModelLearningConfig
from fel.control.seed_models import SeedModels
from fel.errors import ConfigError, did_you_mean
from fel.learning.ilc import lowpass
from fel.model.inertial import describe, log_cholesky, parameters
from fel.model.robot import Robot

log = logging.getLogger(__name__)

ITERATIONS = 8  # Levenberg-Marquardt steps per cycle (warm-started from the previous cycle's eta)
RESET_RATIO = 10.0  # a cycle whose torque residual under the model is this many times the last one's: a change


def learned_bodies(config: ModelLearningConfig, robot: Robot, source: str | None) -> np.ndarray:
    """Indices (into the robot's bodies, joint order) of the bodies that learn; an unknown link is a ConfigError."""
    links = robot.body_links
    if config.bodies is None:
        return np.arange(len(links))
    chosen = []
    for name in config.bodies:
        if name not in links:
            raise ConfigError(source, "learning.model.bodies", f"link '{name}' is not a moving body of "
                                                               f"{robot.urdf.name}{did_you_mean(name, links)}",
                              f"name the links that movable joints carry: {', '.join(links)}")
        chosen.append(links.index(name))
    return np.array(sorted(set(chosen)), dtype=int)


class ModelLearner:
    """Per-cycle identification of the learned bodies' parameters of every seed's model (module docstring).

    Args:
        config: ``learning.model``.
        models: the seeds' models (their parameters change here).
        bodies: indices of the learned bodies.
        dt: control period [s].
        cycles: the run's length (for the parameter history).
    """

    def __init__(self, config: ModelLearningConfig, models: SeedModels, bodies: np.ndarray, dt: float, cycles: int):
        self.config, self.models, self.bodies, self.dt = config, models, np.asarray(bodies, dtype=int), dt
        reference = models.reference
        self.initial = reference.body_parameters()  # (n_bodies, 10) the URDF's
        n_seeds, n_learn = len(models.copies), len(self.bodies)
        self.columns = (10 * self.bodies[:, None] + np.arange(10)).ravel()
        fixed = np.setdiff1d(np.arange(self.initial.size), self.columns)
        self.fixed_columns, self.fixed_values = fixed, self.initial.ravel()[fixed]
        self.n_eta = 10 * n_learn
        self.n_friction = 2 * reference.nv if config.friction else 0  # (viscous, coulomb) per joint, after eta
        self.eta0 = np.concatenate([log_cholesky(self.initial[b]) for b in self.bodies] + [np.zeros(self.n_friction)])
        self.eta = np.tile(self.eta0, (n_seeds, 1))
        self.jacobian0 = self._parameters(self.eta0)[1]  # dpi/deta at the URDF's values (scales the prior)
        size = self.n_eta + self.n_friction
        self.hessian = np.zeros((n_seeds, size, size))
        self.rhs = np.zeros((n_seeds, size))
        self.rho = np.full((n_seeds, size), np.nan)  # the prior's weight on each coordinate
        self.history = np.full((n_seeds, cycles, len(self.initial)), np.nan)  # mass of every body [kg] per cycle
        self.residual = np.full((n_seeds, cycles), np.nan)  # rms torque residual of the cycle's data [N m]

    def observe_cycle(self, cycle: int, q: np.ndarray, v: np.ndarray, q_end: np.ndarray, v_end: np.ndarray,
                      torque: np.ndarray, active: np.ndarray) -> None:
        """Take cycle ``cycle``'s data (measured states (S, N, nv) at the steps' starts, the end state (S, nv), the
        commanded torques (S, N, nv)) and update the active seeds' models."""
        q, v, q_end, v_end, torque = self._filtered(q, v, q_end, v_end, torque)
        q_next = np.concatenate([q[:, 1:], q_end[:, None]], axis=1)
        v_next = np.concatenate([v[:, 1:], v_end[:, None]], axis=1)
        regressor = self.models.reference.torque_regressors(0.5 * (q + q_next), 0.5 * (v + v_next),
                                                            (v_next - v) / self.dt)  # (S, N, nv, P)
        known = regressor[..., self.fixed_columns] @ self.fixed_values
        learned = regressor[..., self.columns]
        if self.n_friction:  # tau_friction = viscous v + coulomb tanh(v / v_s), per joint, at the midpoint velocity
            velocity = 0.5 * (v + v_next)
            eye = np.eye(velocity.shape[-1])
            learned = np.concatenate([learned, velocity[..., None, :] * eye,
                                      np.tanh(velocity / self.config.friction_smoothing)[..., None, :] * eye], axis=-1)
        self.update(cycle, learned, torque - known, active)

    def update(self, cycle: int, learned: np.ndarray, target: np.ndarray, active: np.ndarray) -> None:
        """Fold cycle ``cycle``'s regressor over the learned columns ``learned`` (S, N, m, P) and the torques they
        must explain ``target`` (S, N, m) [N m] (the commanded less the fixed bodies' share; rows of zeros add
        nothing) into the normal equations, and update the active seeds' models. The arms' m is nv; a walker's
        rows are its pinned model's angles (:mod:`fel.walker.model_plans`)."""
        lam = np.full(len(learned), self.config.forgetting)
        before = np.stack([self._parameters(eta)[0] for eta in self.eta])
        self.residual[:, cycle] = np.sqrt(np.mean((np.einsum("snjp,sp->snj", learned, before) - target) ** 2,
                                                  axis=(1, 2)))
        if cycle > 0:  # the world changed under the model: its old data no longer describe it
            changed = self.residual[:, cycle] > RESET_RATIO * self.residual[:, cycle - 1]
            lam[changed] = 0.0
            for s in np.flatnonzero(changed & active).tolist():
                log.info("seed %d, cycle %d: the model's torque residual rose from %.3g to %.3g N m: earlier cycles' "
                         "data dropped", s, cycle, self.residual[s, cycle - 1], self.residual[s, cycle])
        self.hessian = lam[:, None, None] * self.hessian + np.einsum("snjp,snjq->spq", learned, learned)
        self.rhs = lam[:, None] * self.rhs + np.einsum("snjp,snj->sp", learned, target)
        for s in np.flatnonzero(active & np.isfinite(self.rhs).all(axis=1)).tolist():
            if np.isnan(self.rho[s]).any():
                curvature = np.diag(self.jacobian0.T @ self.hessian[s] @ self.jacobian0)
                self.rho[s, :self.n_eta] = self.config.prior * float(np.mean(curvature[:self.n_eta]))
                if self.n_friction:
                    self.rho[s, self.n_eta:] = self.config.prior * float(np.mean(curvature[self.n_eta:]))
            self.eta[s] = self._solve(s)
            self.models.set_parameters(s, self.body_parameters(s))
            if self.n_friction:
                nv = self.n_friction // 2
                friction = self.eta[s, self.n_eta:]
                self.models.set_friction(s, friction[:nv], friction[nv:], self.config.friction_smoothing)
        self.history[:, cycle] = self.models.parameters()[:, :, 0]

    def _filtered(self, q: np.ndarray, v: np.ndarray, q_end: np.ndarray, v_end: np.ndarray, torque: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cycle's samples through the zero-phase periodic low-pass that keeps ``harmonics`` harmonics of the
        cycle (q and v with the cycle's drift ``x_end - x_0`` taken out and put back, so that a cycle that does not
        close is not smeared at its ends)."""
        keep = self.config.harmonics
        if keep is None:
            return q, v, q_end, v_end, torque
        n_steps = q.shape[1]
        ramp = (np.arange(n_steps) / n_steps)[None, :, None]
        out = []
        for x, end in ((q, q_end), (v, v_end)):
            drift = (end - x[:, 0])[:, None]
            smooth = lowpass(x - ramp * drift, 1.0, float(keep)) + ramp * drift
            out.append((smooth, smooth[:, 0] + drift[:, 0]))
        return out[0][0], out[1][0], out[0][1], out[1][1], lowpass(torque, 1.0, float(keep))

    def body_parameters(self, s: int) -> np.ndarray:
        """(n_bodies, 10) seed ``s``'s model: the learned bodies from eta, the others the URDF's."""
        out = self.initial.copy()
        out[self.bodies] = self._parameters(self.eta[s])[0][:self.n_eta].reshape(-1, 10)
        return out

    def _parameters(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pi, dpi/deta)`` of the learned bodies (then the friction coefficients, which are their own
        coordinates): (P,) and block diagonal (P, P)."""
        n, size = len(self.bodies), len(eta)
        pi, jac = np.array(eta, dtype=float), np.eye(size)
        for i in range(n):
            block = slice(10 * i, 10 * i + 10)
            pi[block], jac[block, block] = parameters(eta[block])
        return pi, jac

    def _cost(self, s: int, eta: np.ndarray) -> float:
        pi = self._parameters(eta)[0]
        return float(0.5 * pi @ self.hessian[s] @ pi - self.rhs[s] @ pi
                     + 0.5 * np.sum(self.rho[s] * (eta - self.eta0) ** 2))

    def _solve(self, s: int) -> np.ndarray:
        """A few Levenberg-Marquardt steps from the seed's current eta (damping raised on a rejected step)."""
        eta, damping = self.eta[s].copy(), 1e-6
        cost = self._cost(s, eta)
        for _ in range(ITERATIONS):
            pi, jac = self._parameters(eta)
            gradient = jac.T @ (self.hessian[s] @ pi - self.rhs[s]) + self.rho[s] * (eta - self.eta0)
            curvature = jac.T @ self.hessian[s] @ jac + np.diag(self.rho[s])
            while damping < 1e12:
                trial = eta - np.linalg.solve(curvature + damping * np.diag(np.diag(curvature)), gradient)
                trial[self.n_eta:] = np.maximum(trial[self.n_eta:], 0.0)  # friction dissipates: coefficients >= 0
                trial_cost = self._cost(s, trial) if np.isfinite(trial).all() else np.inf
                if trial_cost <= cost:
                    eta, cost, damping = trial, trial_cost, max(damping / 10.0, 1e-9)
                    break
                damping *= 10.0
            else:
                break
        return eta

    def summary(self, s: int) -> dict[str, dict]:
        """Seed ``s``'s identified bodies, before (the URDF's) and after, and the change of each mass."""
        links = self.models.reference.body_links
        after = self.models.copies[s].body_parameters()
        bodies = {}
        for b in self.bodies.tolist():
            first, last = describe(self.initial[b]), describe(after[b])
            change = float(last["mass"]) - float(first["mass"])  # type: ignore[arg-type]
            bodies[links[b]] = {"before": first, "after": last, "mass_change": change}
        return bodies
