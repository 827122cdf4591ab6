"""The walker's cycle linearized along its measured motion, switches and impacts included: the closed-loop model of
the per-cycle second-order rule (``learning.step.rule: gauss_newton`` with ``update: per_cycle``,
:mod:`fel.learning.gauss_newton`), as the fixed-base robots have it (:mod:`fel.learning.closed_loop`).

State and input. ``x = (th, th_dot)`` (6,), the absolute angles (stance, swing, torso) in the roles of the step
[rad, rad/s]; ``u`` (3,) the torque on the angles [N m] (with ``B_theta T = I`` every torque is delivered). Between
switches the pinned walker of the controller's model (:mod:`fel.walker.pinned`) obeys ``f(th, th_dot, th_ddot) = u``.
At each control step it is linearized about the step's measured start state and held torque::

    a = M^-1 (u - f(th, th_dot, 0)),   da/dth = -M^-1 df/dth,   da/dth_dot = -M^-1 df/dth_dot,   da/du = M^-1

with ``M = df/dth_ddot = Phi^T M_q Phi`` (Pinocchio's CRBA) and ``df`` at ``(th, th_dot, a)``: for the swing and
torso columns Pinocchio's RNEA derivatives (the columns of ``Phi`` are constant there, fel.walker.pinned's module
doc); for the stance column, along which ``Phi`` and the foot's drift move, central differences of ``f`` (step
``EPS``). Each step is then held over ``dt`` exactly (:func:`fel.learning.closed_loop.zero_order_hold`).

Switch. At each half-cycle boundary the state jumps, ``x+ = S(x-)``: the new stance leg lands (the configured impact of
the model's plant, plastic or a relabeling) and the angles are relabeled into the new roles. ``S`` is linearized by
central differences, ``D = dS/dx`` (two per cycle), and the step that ends at a switch becomes ``D Phi_k``, ``D
Gam_k``. The cycle's own last switch (which the plant makes at the next cycle's first step) closes the period.

Loop. ``u = u_ff + u_fb`` with ``u_fb = base_k - K x``, ``K = [diag(kp), diag(kd)]`` (the legs track references that do
not learn, the torso is held at its target), and the learning error ``e = mask u_fb``: exactly the fixed base's loop
with the actuation ``I``, so its periodic solve gives ``G = de/dtheta`` and the steady error
(:func:`fel.learning.closed_loop.closed_loop_model`). tests/test_walker_cycle_model.py checks the linearization and
``G`` against finite differences of the model's own closed-loop simulation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.learning.closed_loop import ClosedLoopModel, closed_loop_model, zero_order_hold
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatch, PinnedBatches, chunks, matvec
from fel.walker.plant import WalkerPlant

EPS = 1e-6  # central-difference step of the stance column and of the switch map [rad, rad/s]
STANCE = 0


def batched_derivatives(batch: PinnedBatch, th: np.ndarray, th_dot: np.ndarray, u: np.ndarray, stance: str
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(da/dth, da/dth_dot, M^-1)`` (B, 3, 3) each of the pinned walker under the torques ``u`` (B, 3) at B states
    ``(th, th_dot)`` (B, 3) each (see the module docstring), in single Pinocchio calls on ``batch`` (B copies): the
    operations of one state at a time (tests/support/walker_reference.py, checked to 0.0)."""
    model, data = batch.model, batch.data
    zero = np.zeros(2)
    here = batch.positions(th, stance, zero)  # shared by every evaluation at th (the kinematics' positions)
    q, phi = here
    v, drift = batch.velocities(q, phi, th_dot, stance)
    a = batch.acceleration(phi, drift, np.zeros_like(th))
    phi_t, shape = np.swapaxes(phi, 1, 2), q.shape
    bias = matvec(phi_t, pin.rnea(model, data, q.ravel(), v.ravel(), a.ravel()).reshape(shape))
    mass = phi_t @ batch.blocks_of(pin.crba(model, data, q.ravel())) @ phi
    mass = 0.5 * (mass + np.swapaxes(mass, 1, 2))
    minv = np.linalg.inv(mass)
    acceleration = matvec(minv, u - bias)
    a = batch.acceleration(phi, drift, acceleration)
    pin.computeRNEADerivatives(model, data, q.ravel(), v.ravel(), a.ravel())
    d_position = phi_t @ batch.blocks_of(data.dtau_dq) @ phi
    d_velocity = phi_t @ batch.blocks_of(data.dtau_dv) @ phi
    step = np.zeros(3)
    step[STANCE] = EPS

    def torque(angles: np.ndarray | None, rates: np.ndarray) -> np.ndarray:
        q, phi = here if angles is None else batch.positions(angles, stance, zero)  # None: at th
        v, drift = batch.velocities(q, phi, rates, stance)
        a = batch.acceleration(phi, drift, acceleration)
        return matvec(np.swapaxes(phi, 1, 2), pin.rnea(model, data, q.ravel(), v.ravel(), a.ravel()).reshape(shape))

    d_position[:, :, STANCE] = (torque(th + step, th_dot) - torque(th - step, th_dot)) / (2 * EPS)
    d_velocity[:, :, STANCE] = (torque(None, th_dot + step) - torque(None, th_dot - step)) / (2 * EPS)
    return -minv @ d_position, -minv @ d_velocity, minv


def switch_state(pinned: PinnedStance, plant: WalkerPlant, x: np.ndarray, stance: str) -> np.ndarray:
    """``S(x)``: the state (6,) just after the ``stance`` leg's step ends in ``x`` (6,) and the other leg lands, in
    the new roles, through ``plant``'s impact."""
    landing = pinned.other(stance)
    q = pinned.configuration(x[:3], stance, np.zeros(2))
    phi, _ = pinned.velocity_map(q, stance)
    v = phi @ x[3:]
    plant.switch(q, v, landing)
    angle_map = pinned.angle_map(landing)
    return np.concatenate([angle_map @ q, angle_map @ v])


def switch_jacobian(pinned: PinnedStance, plant: WalkerPlant, x: np.ndarray, stance: str) -> np.ndarray:
    """``D = dS/dx`` (6, 6) by central differences."""
    columns = []
    for j in range(6):
        step = np.zeros(6)
        step[j] = EPS
        columns.append((switch_state(pinned, plant, x + step, stance)
                        - switch_state(pinned, plant, x - step, stance)) / (2 * EPS))
    return np.stack(columns, axis=1)


@dataclass(frozen=True)
class MeasuredCycle:
    """What a walker's cycle left, per seed s and control step k (S seeds, N steps; a half-cycle boundary at N/2).

    angles, rates: (S, N, 3) the state each step starts from, in that step's roles [rad, rad/s].
    torque: (S, N, 3) the torque held on the angles over the step [N m].
    middle: (S, 6) the state just before the switch at N/2, in the roles of the first step.
    end: (S, 6) the state the cycle ends in, before its last switch, in the roles of its second step.
    stance: the stance leg of the first and of the second half.
    """

    angles: np.ndarray
    rates: np.ndarray
    torque: np.ndarray
    middle: np.ndarray
    end: np.ndarray
    stance: tuple[str, str]


def linearized_cycle(pinned: PinnedStance, plant: WalkerPlant, cycle: MeasuredCycle, dt: float,
                     batches: PinnedBatches | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gam, x_N)``: (S, N, 6, 6), (S, N, 6, 3) the held steps with the switches folded in, and (S, 6) the
    cycle's end state after its last switch (the next cycle's start, in the first step's roles). ``batches``: the
    pinned model's batched forms (made here if not given)."""
    batches = PinnedBatches(pinned) if batches is None else batches
    n_seeds, n_steps = cycle.angles.shape[:2]
    half = n_steps // 2
    da_dq, da_dv, minv = (np.empty((n_seeds, n_steps, 3, 3)) for _ in range(3))
    parts = chunks(n_seeds)
    for k in range(n_steps):  # every seed's step k at once
        stance = cycle.stance[0] if k < half else cycle.stance[1]
        for part in parts:
            batch = batches(part.stop - part.start)
            da_dq[part, k], da_dv[part, k], minv[part, k] = batched_derivatives(
                batch, cycle.angles[part, k], cycle.rates[part, k], cycle.torque[part, k], stance)
    phi, gam = zero_order_hold(da_dq, da_dv, minv, dt)
    after = np.empty((n_seeds, 6))
    for s in range(n_seeds):
        for k, x, stance in ((half - 1, cycle.middle[s], cycle.stance[0]), (n_steps - 1, cycle.end[s],
                                                                             cycle.stance[1])):
            jump = switch_jacobian(pinned, plant, x, stance)
            phi[s, k], gam[s, k] = jump @ phi[s, k], jump @ gam[s, k]
        after[s] = switch_state(pinned, plant, cycle.end[s], cycle.stance[1])
    return phi, gam, after


def measured_cycle(pinned: PinnedStance, logs: dict[str, np.ndarray], stance: tuple[str, str], middle: np.ndarray,
                   q_end: np.ndarray, v_end: np.ndarray) -> MeasuredCycle:
    """The :class:`MeasuredCycle` from a walker's cycle logs (``angles``, ``v``, ``feedforward_angles``,
    ``feedback_angles``, (S, N, ...)), the state before the mid-cycle switch (S, 6), and the end state (S, nv)."""
    half = logs["angles"].shape[1] // 2
    first, second = (pinned.angle_map(leg) for leg in stance)
    rates = np.concatenate([logs["v"][:, :half] @ first.T, logs["v"][:, half:] @ second.T], axis=1)
    return MeasuredCycle(angles=logs["angles"], rates=rates,
                         torque=logs["feedforward_angles"] + logs["feedback_angles"], middle=middle,
                         end=np.concatenate([q_end @ second.T, v_end @ second.T], axis=1), stance=stance)


def cycle_drift(pinned: PinnedStance, plant: WalkerPlant, cycle: MeasuredCycle, active: np.ndarray) -> np.ndarray:
    """``x_N - x_0`` (S, 6): the state after the cycle's last switch less the state it started from (both in the
    first step's roles), 0 for a seed not ``active``; what the start-up transient of the periodic model is fitted to."""
    drift = np.zeros((len(active), 6))
    for s in np.flatnonzero(active).tolist():
        start = np.concatenate([cycle.angles[s, 0], cycle.rates[s, 0]])
        drift[s] = switch_state(pinned, plant, cycle.end[s], cycle.stance[1]) - start
    return drift


def _select(cycle: MeasuredCycle, seeds: np.ndarray) -> MeasuredCycle:
    return MeasuredCycle(angles=cycle.angles[seeds], rates=cycle.rates[seeds], torque=cycle.torque[seeds],
                         middle=cycle.middle[seeds], end=cycle.end[seeds], stance=cycle.stance)


def walker_closed_loop(pinned: PinnedStance, plant: WalkerPlant, cycle: MeasuredCycle, gains: tuple[np.ndarray,
                       np.ndarray], error_mask: np.ndarray, w: np.ndarray, error: np.ndarray, dt: float,
                       active: np.ndarray, seeds: np.ndarray | None = None,
                       batches: PinnedBatches | None = None) -> ClosedLoopModel:
    """``G = de/dtheta`` (S', N, 3, P) and the steady error (S', N, 3) of the walker's periodic closed loop (module
    docstring), for the seeds at the batch positions ``seeds`` (S',) or all; a seed not ``active`` (S,) (it fell:
    its logs are NaN) gets ``G = 0`` and its error as measured. ``gains``: (kp, kd) (3,) each of the roles;
    ``w`` (S, N, 3, P): ``J_k = df/dtheta`` of the feedforward as delivered; ``error`` (S, N, 3)."""
    picked = np.arange(len(active)) if seeds is None else np.asarray(seeds)
    n_steps, n_weights = w.shape[1], w.shape[-1]
    sensitivity = np.zeros((len(picked), n_steps, 3, n_weights))
    steady, transient = np.where(np.isfinite(error[picked]), error[picked], 0.0), np.zeros((len(picked), n_steps,
                                                                                             3, 6))
    live = np.flatnonzero(active[picked])
    if len(live):
        part = picked[live]
        phi, gam, x_end = linearized_cycle(pinned, plant, _select(cycle, part), dt, batches)
        gain = np.hstack([np.diag(gains[0]), np.diag(gains[1])])
        x_start = np.concatenate([cycle.angles[part, 0], cycle.rates[part, 0]], axis=1)
        model = closed_loop_model(phi, gam, gain, np.eye(3), error_mask, w[part], None, error[part], x_start, x_end)
        sensitivity[live], steady[live] = model.sensitivity, model.steady_error
        if model.transient_map is not None:
            transient[live] = model.transient_map
    return ClosedLoopModel(sensitivity=sensitivity, steady_error=steady, transient_map=transient)


def lqr_closed_loop(jac_log: np.ndarray, error_log: np.ndarray, n_angles: int) -> Callable[..., ClosedLoopModel]:
    """The per-cycle second-order rule's model of an LQR walker's cycle (``learning.update: per_cycle`` with
    ``walker.stabilizer: {kind: lqr, gradient: closed_loop}``): ``G = de/dtheta`` (S, N, n, P) from the sensitivity
    the cycle carried through the LQR's linearized closed loop step by step (``jac_log``, (S, N, n, 1, P):
    :func:`fel.walker.lqr.closed_loop_step`'s ``-de_k/dtheta = B_theta K_k S_k``, ``S`` carried over from the
    cycles before, where the weights were held: the periodic sensitivity once the closed loop's transient has
    decayed), about the error the cycle measured (``error_log`` (S, N, n)). ``closed_loop(seeds)`` for the seeds at
    those batch positions, or all."""
    n_seeds, n_steps = error_log.shape[:2]
    sensitivity = -jac_log.reshape(n_seeds, n_steps, n_angles, -1)
    error = np.nan_to_num(error_log)

    def closed_loop(seeds=None) -> ClosedLoopModel:
        picked = slice(None) if seeds is None else np.asarray(seeds)
        return ClosedLoopModel(sensitivity=sensitivity[picked], steady_error=error[picked])

    return closed_loop
