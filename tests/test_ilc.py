"""The ILC baseline (fel/learning/ilc.py, ``method: ilc``): the lifted map and the update law against hand-computed
cases, the plant's linearization against finite differences, convergence on the arm with theta left alone, the config
keys, and the run folder."""

import json

import numpy as np
import pytest

from fel.cli import main
from fel.config.core import IlcConfig, load_config
from fel.errors import ConfigError
from fel.experiment import FixedBaseExperiment
from fel.learning.closed_loop import zero_order_hold
from fel.learning.ilc import IlcLearner, error_directions, lifted_map, lowpass
from fel.learning.learner import CycleModel, CycleOutcome
from fel.learning.registry import build_learner
from fel.plant.pinocchio_plant import PinocchioEngine


def scalar_model(a: float, b: float, c: float, n_steps: int, drift: float | None = None) -> CycleModel:
    """x(k+1) = a x(k) + b u(k), e(k) = c x(k): one state, one torque, one seed."""
    return CycleModel(transition=np.full((1, n_steps, 1, 1), a), input=np.full((1, n_steps, 1, 1), b),
                      output=np.array([[c]]), drift=None if drift is None else np.array([[drift]]))


def test_lifted_map_of_a_scalar_plant_is_the_hand_computed_one():
    """Two steps, periodic: x(0) = x(2) = a^2 x(0) + a b u0 + b u1, so x(0) = b (a u0 + u1) / (1 - a^2) and
    x(1) = a x(0) + b u0 = b (u0 + a u1) / (1 - a^2): G = c b / (1 - a^2) [[a, 1], [1, a]]. With a drift
    x(2) - x(0) = d the steady state starts d / (1 - a^2) higher: the correction is c d / (1 - a^2) [1, a]."""
    a, b, c, d = 0.6, 0.02, -5.0, 0.3
    gmap, correction = lifted_map(scalar_model(a, b, c, 2, drift=d), np.eye(1))
    assert np.allclose(gmap[0], c * b / (1 - a**2) * np.array([[a, 1.0], [1.0, a]]), rtol=1e-12, atol=0)
    assert np.allclose(correction[0], c * d / (1 - a**2) * np.array([1.0, a]), rtol=1e-12, atol=0)


def test_update_law_by_hand():
    """lambda = 0, gain 1, no filter: w = -G^{-1} eps, and G^{-1} = -1 / (c b) [[a, -1], [-1, a]] (from the map
    above), so w = (a eps0 - eps1, a eps1 - eps0) / (c b). The classic law is eps shifted by the lead, times the
    gain."""
    a, b, c = 0.6, 0.02, -5.0
    eps = np.array([[[1.5], [-0.5]]])  # (S, N, nv)
    learner = IlcLearner(IlcConfig(regularization=0.0, cutoff_hz=None), np.eye(1), 1.0, 0, 1, 3)
    learner.start_cycle(0)
    learner.finish_cycle(None, CycleOutcome(feedback=np.ones(1), error=eps, jacobian=None,
                                            cycle_model=lambda: scalar_model(a, b, c, 2)), np.ones(1, bool))
    expected = np.array([a * 1.5 + 0.5, a * -0.5 - 1.5]) / (c * b)
    assert np.allclose(learner.feedforward_offset()[0, :, 0], expected, rtol=1e-10, atol=0)

    classic = IlcLearner(IlcConfig(model="identity", gain=0.5, lead=1, cutoff_hz=None), np.eye(1), 1.0, 0, 1, 3)
    classic.start_cycle(0)
    eps3 = np.array([[[1.0], [2.0], [3.0]]])
    classic.finish_cycle(None, CycleOutcome(feedback=np.ones(1), error=eps3, jacobian=None), np.ones(1, bool))
    assert np.allclose(classic.feedforward_offset()[0, :, 0], [1.0, 1.5, 0.5], rtol=0, atol=1e-12)


def test_exact_model_cancels_a_periodic_disturbance_of_a_linear_plant():
    """A sampled single-DoF mass under PD (m = 2 kg m^2, Kp 40, Kd 8, dt 0.01) with a periodic disturbance torque d,
    started at rest (not in steady state). Given the exact linear model, the first update is exactly ``w = -d``
    (the steady state of ``w + d = 0`` has no feedback), found from a cycle that was still settling: the drift
    correction turns its error into the steady-state one. Later updates change nothing; what is left of the
    feedback is the closed loop's own transient, which shrinks by the monodromy ``Phi(N)`` per cycle."""
    m, kp, kd, dt, n_steps = 2.0, 40.0, 8.0, 0.01, 50
    plant_a = np.array([[1.0, dt], [0.0, 1.0]])
    plant_b = np.array([[0.5 * dt**2 / m], [dt / m]])
    gain = np.array([[kp, kd]])
    closed = plant_a - plant_b @ gain
    phase = 2 * np.pi * np.arange(n_steps) / n_steps
    disturbance = 3.0 * np.sin(phase) + np.cos(3 * phase)
    learner = IlcLearner(IlcConfig(regularization=0.0, cutoff_hz=None), np.eye(1), n_steps * dt, 0, 1, 8)
    x = np.zeros(2)
    peaks, torques = [], []
    for cycle in range(8):
        learner.start_cycle(cycle)
        offset = learner.feedforward_offset()
        u = np.zeros(n_steps) if offset is None else offset[0, :, 0]
        start, error = x.copy(), np.zeros(n_steps)
        for k in range(n_steps):
            error[k] = -(gain @ x)[0]
            x = closed @ x + plant_b[:, 0] * (u[k] + disturbance[k])
        peaks.append(np.abs(error).max())
        model = CycleModel(transition=np.broadcast_to(closed, (1, n_steps, 2, 2)),
                           input=np.broadcast_to(plant_b, (1, n_steps, 2, 1)), output=-gain, drift=(x - start)[None])
        learner.finish_cycle(None, CycleOutcome(feedback=np.ones(1), error=error[None, :, None], jacobian=None,
                                                cycle_model=lambda: model), np.ones(1, bool))
        torques.append(learner.feedforward_offset()[0, :, 0])
    assert np.allclose(torques[0], -disturbance, rtol=0, atol=1e-9)
    assert np.allclose(torques[-1], -disturbance, rtol=0, atol=1e-9)
    monodromy = np.abs(np.linalg.eigvals(np.linalg.matrix_power(closed, n_steps))).max()
    assert peaks[0] > 0.5 and peaks[-1] < 2 * monodromy ** 6 * peaks[1], peaks


def test_lowpass_keeps_the_harmonics_below_the_cutoff_and_removes_the_others():
    t = np.arange(100) / 100.0  # one 1 s period
    slow, fast = np.sin(2 * np.pi * 3 * t), 0.4 * np.cos(2 * np.pi * 30 * t)
    signal = (1.0 + slow + fast)[None, :, None]
    assert np.allclose(lowpass(signal, 1.0, 20.0)[0, :, 0], 1.0 + slow, rtol=0, atol=1e-12)
    assert lowpass(signal, 1.0, None) is signal


def test_error_directions_are_the_stabilizing_actuators():
    directions = error_directions(np.diag([0.0, 1.0, 0.0, 1.0]))
    assert np.array_equal(directions, np.array([[0, 0], [1, 0], [0, 0], [0, 1]], float))


def test_plant_linearization_matches_finite_differences_of_a_hold_interval(root):
    """(A, B) of one zero-order-hold step of the arm (fel.learning.closed_loop.zero_order_hold of the ABA derivatives)
    against
    central differences of PinocchioEngine.step: the Jacobians are frozen at the interval's start, so they agree to
    O(dt^2) relative (measured below 1 %)."""
    experiment = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml"))
    plant, dt = PinocchioEngine(experiment.robot.model, 1), experiment.dt
    q, v, tau = np.array([[1.3, 0.4]]), np.array([[0.8, -1.1]]), np.array([[20.0, 3.0]])
    plant_a, plant_b = zero_order_hold(*experiment.robot.forward_dynamics_derivatives(q, v, tau), dt)

    def step(x, u):
        qq, vv = x[None, :2].copy(), x[None, 2:].copy()
        plant.step(qq, vv, u[None], dt, 1)
        return np.concatenate([qq[0], vv[0]])

    x0, eps = np.concatenate([q[0], v[0]]), 1e-6
    numeric_a = np.column_stack([(step(x0 + eps * e, tau[0]) - step(x0 - eps * e, tau[0])) / (2 * eps)
                                 for e in np.eye(4)])
    numeric_b = np.column_stack([(step(x0, tau[0] + eps * e) - step(x0, tau[0] - eps * e)) / (2 * eps)
                                 for e in np.eye(2)])
    assert np.abs(plant_a[0] - numeric_a).max() < 0.01 * np.abs(numeric_a).max()
    assert np.abs(plant_b[0] - numeric_b).max() < 0.01 * np.abs(numeric_b).max()


def test_ilc_on_the_arm_reaches_one_percent_and_leaves_theta_alone(root):
    """configs/arm_ilc.yaml, 3 seeds: below 1 % of the first cycle's feedback within 10 cycles (measured: by cycle 4
    for 20 of 20 seeds), no divergence, and theta exactly as initialized (the same as FEL's starting weights)."""
    config = load_config(root / "configs" / "arm_ilc.yaml")
    result = FixedBaseExperiment(config).run([0, 1, 2], 10)
    assert not result.diverged.any()
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, -1] < 0.01 * feedback[:, 0]), feedback[:, -1] / feedback[:, 0]
    assert np.array_equal(result.theta_final, result.theta_initial)
    fel = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml"))
    assert np.array_equal(result.theta_initial, np.stack([fel.initial_weights(s)[0] for s in (0, 1, 2)]))
    torque = result.extras.rollouts_per_seed["ilc_torque"]
    assert torque.shape == (3, 100, 2) and np.all(torque[:, :, 0] == 0) and np.abs(torque[:, :, 1]).max() > 1.0


def test_classic_law_learns_on_the_arm_too(root):
    config = load_config(root / "configs" / "arm_ilc.yaml", ["learning.ilc.model=identity"])
    result = FixedBaseExperiment(config).run([0], 12)
    assert not result.diverged.any()
    assert result.feedback_per_cycle[0, -1] < 0.05 * result.feedback_per_cycle[0, 0]


def test_build_learner_picks_the_method(root):
    config = load_config(root / "configs" / "arm_ilc.yaml")
    learner = build_learner(config.learning, np.array([1]), np.diag([0.0, 1.0]), 2, 5, None, 1.0)
    assert isinstance(learner, IlcLearner) and not learner.online
    fel = load_config(root / "configs" / "arm.yaml")
    assert not isinstance(build_learner(fel.learning, np.array([1]), np.diag([0.0, 1.0]), 2, 5, None, 1.0), IlcLearner)
    assert fel.learning.method == "fel" and config.learning.method == "ilc"


@pytest.mark.parametrize("override, key, fragment", [
    ("learning.method=ilk", "learning.method", "did you mean 'ilc'"),
    ("learning.ilc.gian=0.5", "learning.ilc.gian", "did you mean 'gain'"),
    ("learning.ilc.model=inverse", "learning.ilc.model", "lifted, identity"),
    ("learning.ilc.gain=0", "learning.ilc.gain", "> 0"),
    ("learning.ilc.regularization=-1", "learning.ilc.regularization", ">= 0"),
    ("learning.ilc.lead=-1", "learning.ilc.lead", ">= 0"),
    ("learning.ilc.lead=1.5", "learning.ilc.lead", "integer"),
    ("learning.ilc.cutoff_hz=0", "learning.ilc.cutoff_hz", "> 0"),
    ("learning.ilc=3", "learning.ilc", "expected a mapping"),
    ("learning.update=online", "learning.update", "once per cycle"),
])
def test_bad_ilc_keys_are_config_errors_naming_the_key(root, override, key, fragment):
    with pytest.raises(ConfigError) as caught:
        load_config(root / "configs" / "arm_ilc.yaml", [override])
    assert caught.value.key == key and fragment in str(caught.value), str(caught.value)


def test_a_walker_refuses_ilc(root):
    with pytest.raises(ConfigError) as caught:
        load_config(root / "configs" / "biped.yaml", ["learning.method=ilc"])
    assert caught.value.key == "learning.method" and "fixed-base" in str(caught.value)


def test_ilc_config_round_trips(root, tmp_path):
    import yaml

    config = load_config(root / "configs" / "arm_ilc.yaml", ["learning.ilc.cutoff_hz=null", "learning.ilc.lead=3"])
    resolved = config.to_dict()
    assert resolved["learning"]["method"] == "ilc" and resolved["learning"]["ilc"]["cutoff_hz"] is None
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(resolved, sort_keys=False))
    again = load_config(path)
    assert again.to_dict() == resolved and again.learning == config.learning


def test_run_folder_records_the_method_and_the_learned_torque(root, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(root / "configs" / "arm_ilc.yaml"), "--seeds", "2", "--cycles", "4", "--out", str(out),
                 "--jobs", "1", "--no-progress", "--no-viewer-html"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "ilc"
    with np.load(out / "rollouts.npz") as arrays:
        assert arrays["ilc_torque"].shape == (2, 100, 2)
        assert np.array_equal(arrays["theta_initial"], arrays["theta_final"])
