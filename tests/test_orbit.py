"""The zero-dynamics orbit of the hip-only walker (fel.walker.orbit): periodic, and the two hips alone produce it.

Independent checks: Pinocchio's constrained forward dynamics of the floating walker (fel.walker.contact) driven by
the hip torques only, and the paper's pi/6 torso against benchmarks/biped_feasibility.py's numbers.
"""

from pathlib import Path

import numpy as np
import pytest

from fel.config.core import load_config
from fel.runs.build import build_experiment
from fel.walker.orbit import LegMotion, ankle_torque, zero_dynamics_orbit

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def walker():
    return build_experiment(load_config(ROOT / "configs/biped_hip_only.yaml"))


@pytest.fixture(scope="module")
def legs(walker):
    theta, g = walker.initial_weights(0)
    primitive = walker.primitive
    trajectory = primitive.cycle(theta[None], g[None], primitive.settle(theta[None], g[None]))
    return LegMotion(trajectory.q[0, :, :2], walker.config.primitive.period)


@pytest.fixture(scope="module")
def orbit(walker, legs):
    return zero_dynamics_orbit(walker.pinned, walker.plant, legs, walker.walker.first_stance, walker.primitive.steps)


def test_leg_motion_interpolates_its_samples(walker, legs):
    t = np.linspace(0.0, 1.0, 200, endpoint=False)
    values = np.array([legs(x)[0] for x in t])
    np.testing.assert_allclose(values[:, 0], -np.pi / 18 * np.cos(2 * np.pi * t), rtol=0, atol=1e-5)
    h = 1e-5  # the derivatives are those of the series
    for x in (0.1, 0.37, 0.8):
        q0, qd0, qdd0 = legs(x)
        np.testing.assert_allclose(qd0, (legs(x + h)[0] - legs(x - h)[0]) / (2 * h), rtol=0, atol=1e-5)
        np.testing.assert_allclose(qdd0, (legs(x + h)[1] - legs(x - h)[1]) / (2 * h), rtol=0, atol=1e-4)


def test_orbit_is_periodic_upright_and_unstable(orbit):
    assert np.abs(orbit.residual).max() < 1e-9
    torso = orbit.th[:, 2]
    assert abs(torso.mean()) < 1e-3 and 0.10 < np.abs(torso).max() < 0.15  # upright on average, about +-0.125 rad
    assert 2.0 < orbit.th_dot[0, 2] < 3.0 and abs(orbit.th_dot[100, 2] - orbit.th_dot[0, 2]) < 1e-6
    assert np.abs(np.linalg.eigvals(orbit.monodromy)).max() > 5.0  # open-loop unstable (about 10 per cycle)


def test_orbit_needs_no_stance_foot_torque(walker, orbit):
    """The hips' share of f alone, applied to the floating walker on its point foot, gives the orbit's accelerations,
    and the torque the ground would have to add is zero (round-off) on the orbit."""
    assert orbit.max_ankle_torque < 1e-8
    pinned, contacts = walker.pinned, walker.plant.contacts
    for k in range(0, 200, 7):
        stance = orbit.stance[k]
        swing = pinned.other(stance)
        th, thd, thdd = orbit.th[k], orbit.th_dot[k], orbit.th_ddot[k]
        u = pinned.inverse_dynamics(th, thd, thdd, stance, np.zeros(2), 2).torque
        state = pinned.state(th, thd, np.zeros(3), stance, np.zeros(2))
        tau = np.zeros(pinned.nv)
        tau[pinned.hips[stance]] = -(u[1] + u[2])  # stance hip: (1, 0, -1) on the angles
        tau[pinned.hips[swing]] = u[1]  # swing hip: (0, 1, -1)
        a = contacts[stance].dynamics(state.q, state.v, tau).a
        np.testing.assert_allclose(pinned.angle_map(stance) @ a, thdd, rtol=0, atol=1e-8)


def test_paper_torso_needs_the_stance_foot_torque(walker):
    """With the torso held at pi/6 the same legs need +592 .. -812 N m at the foot (benchmarks/biped_feasibility.py)."""
    w, amp = 2 * np.pi, np.pi / 18
    torques = []
    for t in np.linspace(0.0, 0.5, 101):
        c, s = np.cos(w * t), np.sin(w * t)
        th = np.array([-amp * c, amp * c, np.pi / 6])
        thd = np.array([amp * w * s, -amp * w * s, 0.0])
        thdd = np.array([amp * w**2 * c, -amp * w**2 * c, 0.0])
        torques.append(ankle_torque(walker.pinned, th, thd, thdd, "left"))
    assert max(torques) == pytest.approx(591.6, rel=0, abs=0.5)
    assert min(torques) == pytest.approx(-811.7, rel=0, abs=0.5)


# ---------------------------------------------------------------- the periodic LQR about the orbit
Q_WEIGHTS = np.array([1e4, 1e4, 1e3, 10.0, 10.0, 10.0])


@pytest.fixture(scope="module")
def lqr(walker, orbit):
    from fel.walker.lqr import PeriodicLQR

    return PeriodicLQR(walker.pinned, walker.plant, orbit, Q_WEIGHTS, 1e-2, substeps=1)


def test_linearized_map_predicts_the_plant(walker, orbit, lqr):
    """A_k dx + B_k du against the plant's own step (incl. the switch at k = 99 and 199) for small random changes."""
    from fel.walker.lqr import _StepMap

    step = _StepMap(walker.pinned, walker.plant, orbit, 1)
    rng = np.random.default_rng(3)
    for k in (0, 42, 99, 150, 199):
        x, u = lqr.reference[k], lqr.cycle.nominal_input[k]
        dx, du = 1e-4 * rng.standard_normal(6), 1e-1 * rng.standard_normal(2)
        change = step(k, x + dx, u + du) - step(k, x, u)
        predicted = lqr.cycle.transition[k] @ dx + lqr.cycle.input[k] @ du
        assert np.abs(change - predicted).max() < 1e-3 * np.abs(change).max()


def test_orbit_defect_is_small_and_the_loop_is_stable(lqr):
    assert np.abs(lqr.cycle.defect[:, :3]).max() < 1e-5  # the zero-order hold keeps the plant on the orbit
    assert lqr.open_loop_radius > 100.0
    assert lqr.spectral_radius < 0.5


def test_lqr_puts_no_torque_on_the_stance_foot_and_brings_the_plant_back(walker, orbit, lqr):
    from fel.walker.lqr import _StepMap

    step = _StepMap(walker.pinned, walker.plant, orbit, 1)
    x = lqr.reference[0] + np.array([0.01, -0.01, 0.05, 0.1, 0.1, -0.3])
    for k in range(800):  # four walk cycles (0.3 rad/s off at the start)
        u_fb = lqr.feedback(x[None, :3], x[None, 3:], None, None, orbit.stance[k % 200], k % 200)
        assert abs(u_fb.sum()) < 1e-9
        x = step(k % 200, x, lqr.cycle.nominal_input[k % 200] + lqr.hip_feedback(x[None, :3], x[None, 3:],
                                                                                k % 200)[0])
    assert np.abs(x - lqr.reference[0]).max() < 0.002


def test_closed_loop_jacobian_predicts_the_feedback_change(walker, orbit, lqr):
    """``stabilizer.gradient: closed_loop``: the recursion's ``-de_k/dtheta`` against the LQR loop on the real plant,
    with a feedforward change ``delivered_k dtheta`` (random) over 60 control steps across a switch."""
    from types import SimpleNamespace

    from fel.walker.lqr import _StepMap

    experiment = walker  # configs/biped_hip_only.yaml: its own LQR, with the same weights as the fixture's
    assert experiment.lqr is not None
    step = _StepMap(walker.pinned, walker.plant, orbit, 1)
    rng = np.random.default_rng(5)
    n_basis, start, steps = 4, 70, 60
    delivered = rng.standard_normal((steps, 3, n_basis)) * 20.0
    delta = rng.standard_normal(n_basis) * 0.05
    rollout = SimpleNamespace(state_sensitivity=np.zeros((1, 6, n_basis)))
    x0 = x1 = lqr.reference[start]
    largest = 0.0
    for i in range(steps):
        k = (start + i) % 200
        jac = experiment._closed_loop_jacobian(rollout, delivered[i][None], k)[0]  # noqa: SLF001 - the LQR closed loop's Jacobian, an internal
        e0 = lqr.feedback(x0[None, :3], x0[None, 3:], None, None, orbit.stance[k], k)[0]
        e1 = lqr.feedback(x1[None, :3], x1[None, 3:], None, None, orbit.stance[k], k)[0]
        predicted = -jac @ delta
        if i > 5:
            assert np.abs(e1 - e0 - predicted).max() < 0.05 * np.abs(predicted).max() + 1e-4
            largest = max(largest, np.abs(predicted).max())
        hips = experiment.mapping @ (delivered[i] @ delta)
        x0 = step(k, x0, lqr.cycle.nominal_input[k] + lqr.hip_feedback(x0[None, :3], x0[None, 3:], k)[0])
        x1 = step(k, x1, lqr.cycle.nominal_input[k] + hips + lqr.hip_feedback(x1[None, :3], x1[None, 3:], k)[0])
    assert largest > 0.4  # [N m]: a change worth predicting


# 15 s (a run with two workers and one with a halved LQR): the slow run's, to keep README's pytest under 5 minutes
@pytest.mark.slow
def test_the_orbit_is_found_once_per_run_and_its_workers_take_it(walker, monkeypatch):
    """A run's workers get the parent's orbit and LQR (ExperimentBase.shared_state) instead of searching again. The
    search is not called when they are given (checked in this process), and the workers give the same numbers, bit
    for bit, as workers that search themselves (one process differs from two by 1e-13 relative already: the parent's
    BLAS is not single-threaded)."""
    import fel.walker.actuation as walker_actuation
    from fel.runs.runner import run_seeds

    shared = walker.shared_state()
    again = build_experiment(walker.config, shared=shared)
    assert again.lqr is shared[1] and again.orbit is walker.orbit
    other_legs = (shared[0] + 1e-3, shared[1])  # another gait's orbit is not taken
    assert build_experiment(walker.config, shared=other_legs).lqr is not shared[1]

    searching = run_seeds(walker.config, [0, 1], 2, jobs=2)
    taking = run_seeds(walker.config, [0, 1], 2, jobs=2, experiment=walker)
    np.testing.assert_array_equal(searching.feedback_per_cycle, taking.feedback_per_cycle)
    np.testing.assert_array_equal(searching.theta_final, taking.theta_final)
    # the workers do take what they are handed: an LQR with its gains halved walks differently
    import copy
    from types import SimpleNamespace

    softer = copy.copy(shared[1])
    softer.gains = shared[1].gains * 0.5
    handed = SimpleNamespace(shared_state=lambda: (shared[0], softer))
    changed = run_seeds(walker.config, [0, 1], 2, jobs=2, experiment=handed)
    assert np.abs(changed.feedback_per_cycle - searching.feedback_per_cycle).max() > 1e-3

    def no_search(*args, **kwargs):
        raise AssertionError("the orbit was searched again")

    monkeypatch.setattr(walker_actuation, "zero_dynamics_orbit", no_search)
    build_experiment(walker.config, shared=shared)  # in this process; the workers are spawned with the same path
