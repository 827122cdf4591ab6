"""The zero-dynamics orbit and the periodic LQR of a walker with knees (RABBIT, 5 angles, 4 joint actuators, the
stance foot unactuated), on the hand-made leg gait of benchmarks/rabbit_gait.py: the orbit is periodic and needs no
stance-foot torque, and the LQR's step linearization predicts the plant's own control step."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.errors import WalkerModelError
from fel.walker.actuation import derived_mapping
from fel.walker.lqr import Actuation, PeriodicLQR, _StepMap
from fel.walker.orbit import LegMotion, ankle_torque, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.plant import WalkerPlant

ROOT = Path(__file__).resolve().parents[1]
FEET = {"left": "left_foot", "right": "right_foot"}
NAMES = ("stance_hip", "stance_knee", "swing_hip", "swing_knee")
STEPS = 200


def _gait():
    spec = importlib.util.spec_from_file_location("rabbit_gait", ROOT / "benchmarks" / "rabbit_gait.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rabbit():
    model = pin.buildModelFromUrdf(str(ROOT / "robots" / "rabbit.urdf"))
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    pinned = PinnedStance(model, (0, 1, 2), {"left": (3, 4), "right": (5, 6)}, FEET)
    plant = WalkerPlant(model, pinned, FEET, "kkt", "plastic")
    gait = _gait()
    t = np.arange(STEPS) / STEPS * gait.PERIOD
    samples = np.column_stack(gait.leg(t) + gait.leg(t + gait.PERIOD / 2))
    orbit = zero_dynamics_orbit(pinned, plant, LegMotion(samples, gait.PERIOD), "left", STEPS, guess=(0.0, 1.8))
    return pinned, plant, orbit


def test_the_knee_orbit_is_periodic_and_needs_no_ankle_torque(rabbit):
    """Periodicity of the torso state after one cycle (two steps, the impact between) to 1e-9 (rtol 0); 1^T f along
    the orbit to 1e-9 N m (rtol 0; |f| ~ 1e2 N m); open-loop unstable (one Poincare eigenvalue > 1)."""
    pinned, _, orbit = rabbit
    np.testing.assert_allclose(orbit.residual, 0.0, rtol=0, atol=1e-9)
    assert orbit.max_ankle_torque < 1e-9
    for k in (0, 37, 120):
        assert abs(ankle_torque(pinned, orbit.th[k], orbit.th_dot[k], orbit.th_ddot[k], orbit.stance[k])) < 1e-9
    assert orbit.th.shape == (STEPS, 5)
    assert np.abs(np.linalg.eigvals(orbit.monodromy)).max() > 1.0


def test_the_knee_lqr_linearization_predicts_the_plant(rabbit):
    """A_k dx + B_k du against the plant's step (switch included at k = 99) for dx ~ 1e-4, du ~ 1e-2 N m: atol 1e-7
    (the second-order remainder ~ |dx|^2), rtol 1e-3; the gains make the linearized cycle stable."""
    pinned, plant, orbit = rabbit
    angles = pinned.actuator_torque_map(NAMES)
    actuation = Actuation(angles=angles, mapping=derived_mapping(angles, pinned.links),
                          directions={leg: pinned.actuator_directions(leg, NAMES) for leg in pinned.legs})
    assert np.array_equal(angles.sum(axis=0), np.zeros(4))  # joint torques are internal: 1^T B_theta = 0
    lqr = PeriodicLQR(pinned, plant, orbit, np.array([1e4] * 4 + [1e5] + [1e3] * 5), 1e-2, 1, actuation)
    assert lqr.spectral_radius < 0.5 < 100.0 < lqr.open_loop_radius
    step = _StepMap(pinned, plant, orbit, 1, actuation)
    rng = np.random.default_rng(1)
    for k in (10, 99, 150, 199):
        dx, du = rng.standard_normal(10) * 1e-4, rng.standard_normal(4) * 1e-2
        x, u = lqr.reference[k], lqr.cycle.nominal_input[k]
        got = step(k, x + dx, u + du) - step(k, x, u)
        np.testing.assert_allclose(lqr.cycle.transition[k] @ dx + lqr.cycle.input[k] @ du, got, rtol=1e-3, atol=1e-7)
    feedback = lqr.feedback(orbit.th[:3] + 0.01, orbit.th_dot[:3], None, None, "left", 0)
    np.testing.assert_allclose(feedback.sum(axis=1), 0.0, rtol=0, atol=1e-9)  # nothing at the stance foot


# ---------------------------------------------------------------- touchdown by contact (walker.contact.switch)

def _landing_step(rabbit):
    """The orbit's state at the start of the first step's last control step, and its nominal torques."""
    pinned, plant, orbit = rabbit
    k = STEPS // 2 - 1
    angles = pinned.actuator_torque_map(NAMES)
    mapping = derived_mapping(angles, pinned.links)
    state = pinned.state(orbit.th[k], orbit.th_dot[k], np.zeros(5), "left", np.zeros(2))
    torque = pinned.inverse_dynamics(orbit.mid_th[k], orbit.mid_th_dot[k], orbit.mid_th_ddot[k], "left",
                                     np.zeros(2), pinned.torso).torque
    tau = pinned.actuator_directions("left", NAMES) @ (mapping @ torque)
    return pinned, plant, state.q.copy(), state.v.copy(), tau, orbit.dt


def test_the_touchdown_is_a_root_of_the_swing_height_within_the_step(rabbit):
    """The gait lands 2.9 ms before the clock's switch: the root t* of H(t) (the step's RK4 ended at t) has
    |H(t*)| <= 1e-12 m, H changes sign within +-1e-6 s of it, and an independent bisection on a 64-substep
    integration finds the same time to atol 1e-8 s (rtol 0; RK4's error over 2 ms is ~1e-12 s)."""
    from fel.walker.touchdown import locate_touchdown, swing_height

    pinned, plant, q0, v0, tau, dt = _landing_step(rabbit)
    assert swing_height(plant, q0, "left") > 0.0

    def height(t, substeps):
        q, v = q0.copy(), v0.copy()
        plant.step(q, v, tau, "left", t, substeps)
        return swing_height(plant, q, "left")

    assert height(dt, 1) < 0.0  # the foot would be below the ground at the sample
    t_star, iterations = locate_touchdown(plant, q0, v0, tau, "left", dt, 1)
    assert 0.0 < t_star < dt and iterations <= 10
    assert abs(height(t_star, 1)) <= 1e-12
    assert height(t_star - 1e-6, 1) > 0.0 > height(t_star + 1e-6, 1)
    lo, hi = 0.0, dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if height(mid, 64) > 0.0 else (lo, mid)
    np.testing.assert_allclose(t_star, 0.5 * (lo + hi), rtol=0, atol=1e-8)
    np.testing.assert_allclose(t_star - dt, -0.0029, rtol=0, atol=5e-4)  # benchmarks/rabbit_gait.py's design


def test_touchdowns_located_together_equal_one_at_a_time(rabbit):
    """locate_touchdowns on several landing states at once (the landing step's state and torques perturbed, 12 rows
    that land within the step: two batches of the plant) gives each row locate_touchdown's root and iteration count
    (0.0); a row without a bracket raises locate_touchdown's error."""
    from fel.walker.touchdown import locate_touchdown, locate_touchdowns

    pinned, plant, q0, v0, tau, dt = _landing_step(rabbit)
    rng = np.random.default_rng(37)
    rows, alone = [], []  # (q, v, torque) that land within the step, and locate_touchdown's root for each
    while len(rows) < 12:
        row = (q0 + rng.normal(0.0, 1e-4, len(q0)), v0 + rng.normal(0.0, 1e-2, len(v0)),
               tau + rng.normal(0.0, 25.0 * len(rows), len(tau)))  # torques up to about 275 N m off
        try:
            alone.append(locate_touchdown(plant, *row, "left", dt, 1))
        except ValueError:  # no bracket: this one does not land within the step
            continue
        rows.append(row)
    q, v, torques = (np.array(column) for column in zip(*rows))
    roots = locate_touchdowns(plant, q, v, torques, "left", dt, 1)
    assert roots == alone
    assert len({iterations for _, iterations in roots}) > 1  # the rows' searches end at different iterations
    with pytest.raises(ValueError, match="no touchdown bracket"):
        locate_touchdowns(plant, np.stack([q[0], q0 - 1.0]), v[:2], torques[:2], "left", dt, 1)


def test_the_touchdown_impact_stops_the_landing_foot_and_the_old_one_lifts_off(rabbit):
    """At t*: the plastic impulse M (v+ - v-) = J^T p (rtol 1e-9, atol 1e-9 N s), the landing foot at rest after it
    (atol 1e-12 m/s), p_n > 0 inside the cone mu = 0.8, the old stance foot moving up (> 0.1 m/s: it lifts off with
    no impulse of its own); the rest of the step on the landing foot keeps it at rest (atol 1e-9 m/s)."""
    from fel.walker.contact import foot_jacobian, foot_velocity
    from fel.walker.touchdown import impact_problem, touchdown_step

    pinned, plant, q0, v0, tau, dt = _landing_step(rabbit)
    q, v = q0.copy(), v0.copy()
    touchdown = touchdown_step(plant, q, v, q0, v0, tau, "left", dt, 1)
    before_q, before_v = q0.copy(), v0.copy()
    plant.step(before_q, before_v, tau, "left", touchdown.time, 1)
    contact = plant.contacts["right"]
    impact = contact.impact(before_q, before_v)
    mass = pin.crba(plant.model, contact.data, before_q)
    jac = foot_jacobian(plant.model, contact.data, before_q, contact.foot_id)
    np.testing.assert_allclose(mass @ (impact.v_plus - before_v), jac.T @ touchdown.impulse, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(jac @ impact.v_plus, 0.0, rtol=0, atol=1e-12)
    p_t, p_n = touchdown.impulse
    assert p_n > 0.0 and abs(p_t) <= 0.8 * p_n
    assert touchdown.lift_off_velocity[1] > 0.1
    assert impact_problem(touchdown, 0.8) is None
    np.testing.assert_allclose(foot_velocity(plant.model, contact.data, q, v, contact.foot_id), 0.0, rtol=0,
                               atol=1e-9)
    assert abs(touchdown.switch.landing_height) <= 1e-12


def test_the_straight_legged_biped_scuffs_with_touchdown_and_keeps_its_clock(tmp_path):
    """configs/biped.yaml's swing foot grazes the ground (docs/biped.md section 4): with switch: touchdown it meets
    the ground before mid-swing, which ends the walk as 'scuffed', with the height in the reason. The default is the
    clock, and touchdown needs the plastic impact."""
    from fel.config.core import load_config
    from fel.errors import ConfigError
    from fel.runs.build import build_experiment

    config = load_config(ROOT / "configs" / "biped.yaml")
    assert config.walker.switch == "clock"
    text = (ROOT / "configs" / "biped.yaml").read_text().replace("../robots/", f"{ROOT}/robots/")
    path = tmp_path / "biped_touchdown.yaml"
    text = text.replace("update: per_cycle ", "update: online ").replace("skip_cycles: 0", "skip_cycles: 1")
    path.write_text(text.replace("    impact: plastic", "    impact: plastic\n    switch: touchdown"))
    experiment = build_experiment(load_config(path))
    result = experiment.run(seeds=[0], cycles=1)
    summary = result.extras.summary_per_seed
    assert summary["contact_failure"] == ["scuffed"]
    assert "before mid-swing" in result.divergence_reason[0]
    path.write_text(text.replace("    impact: plastic", "    impact: relabel\n    switch: touchdown"))
    with pytest.raises(ConfigError, match="walker.contact.switch"):
        load_config(path)


def test_the_orbit_switches_at_the_gaits_touchdown(rabbit):
    """switch: touchdown: the lead of the touchdown before the clock's switch is the root of the legs' swing-foot
    height (2.9 ms by benchmarks/rabbit_gait.py's design, atol 2e-4 s); the orbit integrated with the switch there
    is periodic (atol 1e-9, rtol 0) with 1^T f below 1e-9 N m, takes the landing step as the plant does, and the
    LQR's step across it is linearized (the
    plant's step to its own touchdown, located in the perturbed state, the impact, the rest on the landing foot:
    rtol 2e-3, atol 5e-4 of the response, the remainder second order)."""
    from fel.walker.landing import touchdown_lead

    pinned, plant, _ = rabbit
    gait = _gait()
    t = np.arange(STEPS) / STEPS * gait.PERIOD
    motion = LegMotion(np.column_stack(gait.leg(t) + gait.leg(t + gait.PERIOD / 2)), gait.PERIOD)
    lead = touchdown_lead(pinned, motion, "left", STEPS)
    np.testing.assert_allclose(lead, 0.0029, rtol=0, atol=2e-4)
    with pytest.raises(WalkerModelError, match="both or neither"):
        zero_dynamics_orbit(pinned, plant, motion, "left", STEPS, guess=(0.0, 1.8), lead=lead)
    orbit = zero_dynamics_orbit(pinned, plant, motion, "left", STEPS, guess=(0.0, 1.8), lead=lead, blend=0.1)
    np.testing.assert_allclose(orbit.residual, 0.0, rtol=0, atol=1e-9)
    assert orbit.max_ankle_torque < 1e-9 and orbit.lead == lead
    angles = pinned.actuator_torque_map(NAMES)
    actuation = Actuation(angles=angles, mapping=derived_mapping(angles, pinned.links),
                          directions={leg: pinned.actuator_directions(leg, NAMES) for leg in pinned.legs})
    lqr = PeriodicLQR(pinned, plant, orbit, np.array([1e4] * 4 + [1e5] + [1e3] * 5), 1e-2, 1, actuation)
    assert lqr.spectral_radius < 0.5
    # the orbit takes the landing step as the plant does: the plant's step from each sample under the nominal torque
    # reaches the next sample but for the hold's own defect (2.2e-4 rad/s at most away from a landing step here;
    # bound 5e-4), also across the touchdown (8.2e-4 measured, bound 1e-3; it missed by 0.41 rad/s with the legs on
    # the gait right after the impact)
    defect = np.abs(lqr.cycle.defect).max(axis=1)
    landing = [STEPS // 2 - 1, STEPS - 1]
    assert np.delete(defect, landing).max() < 5e-4 and defect[landing].max() < 1e-3
    step = _StepMap(pinned, plant, orbit, 1, actuation)
    rng = np.random.default_rng(2)
    for k in (STEPS // 2 - 1, STEPS - 1):  # the touchdown's time moves with the state: a Taylor remainder O(h^2)
        dx, du = rng.standard_normal(10) * 1e-4, rng.standard_normal(4) * 1e-2
        x, u = lqr.reference[k], lqr.cycle.nominal_input[k]
        remainders = []
        for h in (1.0, 0.5):
            got = step(k, x + h * dx, u + h * du) - step(k, x, u)
            linear = lqr.cycle.transition[k] @ (h * dx) + lqr.cycle.input[k] @ (h * du)
            np.testing.assert_allclose(linear, got, rtol=2e-3, atol=5e-4 * np.abs(got).max())  # 2.2e-6 of 1e-2
            remainders.append(np.abs(linear - got).max())
        assert remainders[1] < 0.3 * remainders[0]  # second order: a quarter at half the perturbation
