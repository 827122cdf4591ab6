"""Rhythmic primitive (Eq. 1): basis, discretization against a continuous integration, sensitivities against finite
differences, imitation (Eq. 2) and Fourier period estimation."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fel.primitive.imitation import estimate_period, fit_fourier, imitate
from fel.primitive.rhythmic import PrimitiveParameters, RhythmicPrimitive, von_mises_basis

PARAMS = PrimitiveParameters(period=1.0, n_basis=10)
DT = 0.01


def test_basis_is_normalized_with_distinct_centres_on_the_circle():
    phase = np.linspace(0, 2 * np.pi, 1001)
    basis = von_mises_basis(phase, 10, 2.5)
    assert np.allclose(basis.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    assert np.all(basis > 0)
    assert np.allclose(basis[0], basis[-1], rtol=0, atol=1e-14)  # periodic: phase 0 and 2 pi are the same point
    peaks = phase[np.argmax(basis, axis=0)]  # each kernel peaks at its own centre 2 pi b / n
    assert np.allclose(peaks, 2 * np.pi * np.arange(10) / 10, rtol=0, atol=2 * np.pi / 1000)


def _continuous_rollout(params, theta, g, t_end, start):
    """Eq. 1 integrated by an adaptive solver with the exact continuous basis (independent reference)."""
    tau = params.tau

    def rhs(t, s):
        psi = params.basis(params.phase(t))
        qdd = (params.alpha_z * (params.beta_z * (g - s[0]) - tau * s[1]) + psi @ theta) / tau**2
        return [s[1], qdd]

    times = np.arange(int(round(t_end / DT))) * DT
    sol = solve_ivp(rhs, (0, t_end), start, t_eval=times, rtol=1e-11, atol=1e-12, max_step=DT / 4)
    return times, sol.y[0]


def test_discretization_matches_continuous_integration():
    """With 10 sub-intervals of first-order hold the sampled trajectory is within 2e-6 rad of Eq. 1 integrated
    continuously (one sub-interval: within 5e-4 rad)."""
    rng = np.random.default_rng(0)
    theta = PARAMS.alpha_z * PARAMS.beta_z * 0.3 * rng.standard_normal((1, 10))
    g = np.array([[0.2]])
    _, reference = _continuous_rollout(PARAMS, theta[0], 0.2, 2.0, [0.2, 0.0])
    for intervals, tolerance in ((10, 2e-6), (1, 5e-4)):
        primitive = RhythmicPrimitive(PARAMS, DT, intervals)
        state = primitive.resting_state(g)
        first = primitive.cycle(theta[None], g, state)
        second = primitive.cycle(theta[None], g, first.end)
        q = np.concatenate([first.q[0, :, 0], second.q[0, :, 0]])
        assert np.abs(q - reference).max() < tolerance, intervals


@pytest.mark.parametrize("name", ["dq_dtheta", "dqd_dtheta", "dqdd_dtheta"])
def test_sensitivities_match_central_differences(name):
    """Exact sensitivities over two cycles (so the carried-over start state counts) against central differences,
    relative error < 1e-6; other DoFs and seeds do not move."""
    primitive = RhythmicPrimitive(PARAMS, DT)
    rng = np.random.default_rng(4)
    theta = 50 * rng.standard_normal((3, 2, 10))
    g = np.array([[0.1, 0.2]] * 3)
    start = primitive.resting_state(g)

    def two_cycles(weights):
        first = primitive.cycle(weights, g, start)
        return primitive.cycle(weights, g, first.end)

    nominal = two_cycles(theta)
    eps = 1e-4
    value = {"dq_dtheta": "q", "dqd_dtheta": "qd", "dqdd_dtheta": "qdd"}[name]
    for seed, dof, basis in [(1, 1, 3), (0, 0, 9), (2, 1, 0)]:
        plus, minus = theta.copy(), theta.copy()
        plus[seed, dof, basis] += eps
        minus[seed, dof, basis] -= eps
        up, down = two_cycles(plus), two_cycles(minus)
        numeric = (getattr(up, value)[seed, :, dof] - getattr(down, value)[seed, :, dof]) / (2 * eps)
        exact = getattr(nominal, name)[:, basis]
        assert np.abs(numeric - exact).max() < 1e-6 * np.abs(exact).max()
        assert np.array_equal(getattr(up, value)[seed, :, 1 - dof], getattr(nominal, value)[seed, :, 1 - dof])
        assert np.array_equal(getattr(up, value)[seed - 1], getattr(nominal, value)[seed - 1])


def test_imitation_reproduces_a_sinusoid():
    """Imitation (Eq. 2) of q = pi/2 + pi/6 sin(2 pi t): the primitive's limit cycle is within 1e-5 rad, 1e-3 rad/s
    and 0.05 rad/s^2 of the demonstration (10 basis functions, 100 Hz)."""
    t = np.arange(100) * DT
    series = fit_fourier(t, np.pi / 2 + np.pi / 6 * np.sin(2 * np.pi * t), 1.0, 5)
    q, qd, qdd = series.evaluate(t)
    theta = imitate(PARAMS, t, q, qd, qdd, np.array([np.pi / 2]))
    primitive = RhythmicPrimitive(PARAMS, DT)
    g = np.array([[np.pi / 2]])
    cycle = primitive.cycle(theta[None], g, primitive.settle(theta[None], g))
    assert np.abs(cycle.q[0] - q).max() < 1e-5
    assert np.abs(cycle.qd[0] - qd).max() < 1e-3
    assert np.abs(cycle.qdd[0] - qdd).max() < 0.05


def test_fourier_fit_derivatives_are_analytic():
    t = np.arange(437) * DT  # 4.37 periods: not whole periods
    period = 1.0
    q = 0.3 + 0.5 * np.sin(2 * np.pi * t / period + 0.4) + 0.1 * np.cos(6 * np.pi * t / period)
    series = fit_fourier(t, q, period, 5)
    q_fit, qd_fit, qdd_fit = series.evaluate(t)
    w = 2 * np.pi / period
    assert np.abs(q_fit[:, 0] - q).max() < 1e-10
    assert np.abs(qd_fit[:, 0] - (0.5 * w * np.cos(w * t + 0.4) - 0.3 * w * np.sin(3 * w * t))).max() < 1e-9
    assert np.abs(qdd_fit[:, 0] - (-0.5 * w**2 * np.sin(w * t + 0.4) - 0.9 * w**2 * np.cos(3 * w * t))).max() < 1e-8


@pytest.mark.parametrize("period", [0.73, 1.0, 1.37])
def test_period_estimate_on_noisy_demonstration(period):
    """4.3 periods of a sine with 0.02 rad white noise (SNR ~ 26 dB): the estimate is within 0.3 %."""
    rng = np.random.default_rng(7)
    t = np.arange(int(4.3 * period / DT)) * DT
    q = np.pi / 2 + np.pi / 6 * np.sin(2 * np.pi * t / period + 0.3) + 0.02 * rng.standard_normal(t.shape)
    assert abs(estimate_period(q, DT) - period) < 3e-3 * period


def test_period_must_be_whole_number_of_steps():
    with pytest.raises(ValueError, match="whole number"):
        RhythmicPrimitive(PrimitiveParameters(period=1.005, n_basis=10), DT)


def test_stepping_one_step_at_a_time_equals_the_cycle():
    """The online form (advance/sample with weights held per step) reproduces cycle() to round-off."""
    primitive = RhythmicPrimitive(PARAMS, DT)
    rng = np.random.default_rng(5)
    theta = 50 * rng.standard_normal((3, 2, 10))
    g = rng.standard_normal((3, 2))
    state = primitive.resting_state(g)
    cycle = primitive.cycle(theta, g, state)
    for k in range(primitive.steps):
        qdd, dqdd = primitive.sample(theta, g, state, k)
        assert np.allclose(state.q, cycle.q[:, k], rtol=0, atol=1e-12)
        assert np.allclose(state.qd, cycle.qd[:, k], rtol=0, atol=1e-11)
        assert np.allclose(qdd, cycle.qdd[:, k], rtol=0, atol=1e-9)
        assert np.allclose(dqdd, cycle.dqdd_dtheta[k], rtol=0, atol=1e-10)
        assert np.allclose(state.dq_dtheta, cycle.dq_dtheta[k], rtol=0, atol=1e-14)
        state = primitive.advance(theta, g, state, k)
    assert np.allclose(state.q, cycle.end.q, rtol=0, atol=1e-12)
    assert np.allclose(state.dqd_dtheta, cycle.end.dqd_dtheta, rtol=0, atol=1e-12)


def test_basis_stays_finite_for_a_narrow_kernel():
    """The ``- 1`` in ``exp(h (cos - 1))`` keeps the largest kernel at exp(0) = 1: at h = 800 (exp(1600) overflows,
    exp(-800) underflows) every row is still finite, sums to 1 and peaks at its centre."""
    basis = von_mises_basis(np.array([0.0, np.pi]), 10, 800.0)
    assert np.all(np.isfinite(basis))
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(basis[0, 0], 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(basis[1, 5], 1.0, rtol=0, atol=1e-14)


def test_basis_stays_finite_between_centres_for_a_wide_width():
    """Halfway between two centres at h = 1e6 every kernel's exp(h (cos - 1)) underflows to 0 (it was 0 / 0 = NaN):
    the two nearest kernels share the phase equally, the rest are 0 (the exponents shifted by their largest)."""
    basis = von_mises_basis(np.array([np.pi / 4, 0.3]), 4, 1e6)
    np.testing.assert_allclose(basis, [[0.5, 0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_basis", [6, 10, 25])
def test_default_width_spread_equals_centre_spacing(n_basis):
    """``1/sqrt(h)`` equals the spacing ``2 pi / n_basis`` (the default when ``width`` is None)."""
    h = PrimitiveParameters(period=1.0, n_basis=n_basis).h
    np.testing.assert_allclose(1.0 / np.sqrt(h), 2 * np.pi / n_basis, rtol=1e-14, atol=0)
    assert PrimitiveParameters(period=1.0, n_basis=n_basis, width=3.0).h == 3.0


def test_phase_is_two_pi_t_over_the_period_mod_two_pi():
    params = PrimitiveParameters(period=2.0, n_basis=10)
    np.testing.assert_allclose(params.phase([0.5, 1.0, 2.5, 4.0]), [np.pi / 2, np.pi, np.pi / 2, 0.0],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(params.tau, 1.0 / np.pi, rtol=1e-15, atol=0)


def test_period_of_four_steps_is_the_shortest_accepted():
    assert RhythmicPrimitive(PrimitiveParameters(period=4 * DT, n_basis=10), DT).steps == 4
    with pytest.raises(ValueError, match=r"whole number \(>= 4\)"):
        RhythmicPrimitive(PrimitiveParameters(period=3 * DT, n_basis=10), DT)
    with pytest.raises(ValueError, match="forcing_intervals >= 1, got 0"):
        RhythmicPrimitive(PARAMS, DT, 0)


def test_defaults_are_ten_forcing_intervals_and_twenty_settling_cycles():
    """The documented defaults: 10 sub-intervals of first-order hold; settle() runs 20 cycles from rest."""
    primitive = RhythmicPrimitive(PARAMS, DT)
    assert primitive.forcing_intervals == 10
    rng = np.random.default_rng(3)
    theta, g = 30 * rng.standard_normal((1, 1, 10)), np.array([[0.3]])
    state = primitive.resting_state(g)
    for _ in range(20):
        state = primitive.cycle(theta, g, state).end
    settled = primitive.settle(theta, g)
    assert np.array_equal(settled.q, state.q) and np.array_equal(settled.dqd_dtheta, state.dqd_dtheta)


def test_resting_state_is_float_at_rest():
    state = RhythmicPrimitive(PARAMS, DT).resting_state(np.array([[1, 2]]))
    assert state.q.dtype == float and state.qd.dtype == float
    assert np.array_equal(state.q, [[1.0, 2.0]]) and np.array_equal(state.qd, [[0.0, 0.0]])
    assert np.array_equal(state.dq_dtheta, np.zeros(10)) and np.array_equal(state.dqd_dtheta, np.zeros(10))


def test_cycle_refuses_mismatched_shapes_with_their_shapes():
    primitive = RhythmicPrimitive(PARAMS, DT)
    g = np.zeros((2, 3))
    start = primitive.resting_state(g)
    with pytest.raises(ValueError, match=r"theta of shape \(n_seeds, n_dof, 10\), got \(2, 3, 9\)"):
        primitive.cycle(np.zeros((2, 3, 9)), g, start)
    with pytest.raises(ValueError, match=r"theta of shape \(n_seeds, n_dof, 10\), got \(3, 10\)"):
        primitive.cycle(np.zeros((3, 10)), g, start)
    with pytest.raises(ValueError, match=r"g and start.q of shape \(2, 3\), got \(2, 3\) and \(1, 3\)"):
        primitive.cycle(np.zeros((2, 3, 10)), g, primitive.resting_state(np.zeros((1, 3))))
    with pytest.raises(ValueError, match=r"g and start.q of shape \(2, 3\), got \(2, 2\) and \(2, 3\)"):
        primitive.cycle(np.zeros((2, 3, 10)), np.zeros((2, 2)), start)
