"""A walker of any planar chain (fel.walker.chain, the generalized fel.walker.pinned), checked on RABBIT (7 DoF, two
joints per leg, 5 absolute angles, 4 actuators) against an independent closed form, and the old walker YAML against
the new.

The closed form (written here, not from fel): RABBIT pinned at its stance foot, in the absolute angles ``th =
(stance femur, stance tibia, swing femur, swing tibia, torso)``. Every link's centre of mass is a sum of link vectors
``l u(th_j)``, ``u(a) = (sin a, cos a)`` (up the link), so its Jacobian ``J_i`` (2, 5) and drift ``Jdot_i thd`` are
exact, and by virtual work the pinned inverse dynamics is

    f = sum_i m_i J_i^T (J_i thdd + Jdot_i thd + (0, g)) + sum_i I_i thdd_link(i) e_link(i)

(the stance foot's force does no work: it does not move). Parameters from tests/test_rabbit_model.py (Westervelt,
Grizzle, Koditschek 2003, Table I).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.config.core import load_config
from fel.errors import ConfigError, WalkerModelError
from fel.runs.build import build_experiment
from fel.walker.actuation import derived_mapping
from fel.walker.pinned import PinnedStance

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "robots" / "rabbit.urdf"
G = 9.81
TORSO, FEMUR, TIBIA = (12.0, 1.33, 0.24), (6.8, 0.47, 0.11), (3.2, 0.20, 0.24)  # mass, inertia, com from the joint
LENGTH = 0.4  # femur and tibia [m]
STANCE_TIBIA, TORSO_ANGLE = 1, 4


def _up(a: float) -> np.ndarray:
    return np.array([np.sin(a), np.cos(a)])


def _links(th: np.ndarray) -> list[tuple[float, float, int, list[tuple[float, int]]]]:
    """(mass, inertia, link angle index, [(length, angle index)...]): each centre of mass as a sum of l u(th_j) from
    the stance foot (a negative length points down the link)."""
    hip = [(LENGTH, 1), (LENGTH, 0)]
    return [
        (TIBIA[0], TIBIA[1], 1, [(LENGTH - TIBIA[2], 1)]),
        (FEMUR[0], FEMUR[1], 0, [(LENGTH, 1), (LENGTH - FEMUR[2], 0)]),
        (TORSO[0], TORSO[1], 4, hip + [(TORSO[2], 4)]),
        (FEMUR[0], FEMUR[1], 2, hip + [(-FEMUR[2], 2)]),
        (TIBIA[0], TIBIA[1], 3, hip + [(-LENGTH, 2), (-TIBIA[2], 3)]),
    ]


def closed_form_f(th: np.ndarray, thd: np.ndarray, thdd: np.ndarray) -> np.ndarray:
    """The pinned RABBIT's inverse dynamics (module docstring) [N m], (5,)."""
    f = np.zeros(5)
    for mass, inertia, link, terms in _links(th):
        jac, drift = np.zeros((2, 5)), np.zeros(2)
        for length, j in terms:
            jac[:, j] += length * np.array([np.cos(th[j]), -np.sin(th[j])])
            drift += -length * _up(th[j]) * thd[j] ** 2
        f += mass * jac.T @ (jac @ thdd + drift + np.array([0.0, G]))
        f[link] += inertia * thdd[link]
    return f


def closed_form_configuration(th: np.ndarray, stance: str, foot: np.ndarray) -> np.ndarray:
    """q (7,) of RABBIT with angles th and the stance foot at foot."""
    hip = foot + LENGTH * _up(th[1]) + LENGTH * _up(th[0])
    q = np.zeros(7)
    q[0], q[1], q[2] = hip[0], hip[1], th[4]
    st, sw = ((3, 4), (5, 6)) if stance == "left" else ((5, 6), (3, 4))
    q[st[0]], q[st[1]] = th[0] - th[4], th[1] - th[0]
    q[sw[0]], q[sw[1]] = th[2] - th[4], th[3] - th[2]
    return q


@pytest.fixture(scope="module")
def rabbit() -> PinnedStance:
    model = pin.buildModelFromUrdf(str(URDF))
    model.gravity.linear = np.array([0.0, 0.0, -G])
    return PinnedStance(model, (0, 1, 2), {"left": (3, 4), "right": (5, 6)},
                        {"left": "left_foot", "right": "right_foot"})


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-0.5, 0.5, 5), rng.uniform(-2.0, 2.0, 5), rng.uniform(-10.0, 10.0, 5), rng


def test_the_angle_map_is_read_from_the_chain(rabbit):
    assert (rabbit.n_angles, rabbit.links, rabbit.torso) == (5, 2, 4)
    assert rabbit.chains.suffixes == ("hip", "knee")
    # th = A q: femur = pitch + hip, tibia = pitch + hip + knee, torso = pitch (left in stance)
    want = np.array([[0, 0, 1, 1, 0, 0, 0], [0, 0, 1, 1, 1, 0, 0], [0, 0, 1, 0, 0, 1, 0], [0, 0, 1, 0, 0, 1, 1],
                     [0, 0, 1, 0, 0, 0, 0]], dtype=float)
    assert np.array_equal(rabbit.angle_map("left"), want)
    assert np.array_equal(rabbit.angle_map("right")[:, [3, 4, 5, 6]], want[:, [5, 6, 3, 4]])
    assert rabbit.roles("right") == [2, 3, 0, 1, 4]


@pytest.mark.parametrize("stance", ("left", "right"))
def test_configuration_and_phi_against_the_closed_form(rabbit, stance):
    """q = Q(th; p) to 1e-12 m/rad absolute (rtol 0); Phi = dQ/dth against central differences of the closed form
    (step 1e-6: truncation ~1e-13, rounding ~1e-10): rtol 0, atol 1e-8."""
    for th, _, _, rng in _states(10, seed=3):
        foot = rng.uniform(-1.0, 1.0, 2)
        np.testing.assert_allclose(rabbit.configuration(th, stance, foot), closed_form_configuration(th, stance, foot),
                                   rtol=0, atol=1e-12)
        phi, _ = rabbit.velocity_map(rabbit.configuration(th, stance, foot), stance)
        h, fd = 1e-6, np.zeros((7, 5))
        for j in range(5):
            step = np.zeros(5)
            step[j] = h
            fd[:, j] = (closed_form_configuration(th + step, stance, foot)
                        - closed_form_configuration(th - step, stance, foot)) / (2 * h)
        np.testing.assert_allclose(phi, fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("stance", ("left", "right"))
def test_pinned_inverse_dynamics_against_the_closed_form(rabbit, stance):
    """f (5,) [N m] at 20 random states: rtol 1e-10, atol 1e-9 N m (both exact up to rounding; |f| ~ 1e2..1e3)."""
    for th, thd, thdd, rng in _states(20, seed=4):
        foot = rng.uniform(-1.0, 1.0, 2)
        for full in (False, True):
            inv = rabbit.inverse_dynamics(th, thd, thdd, stance, foot, TORSO_ANGLE, full)
            np.testing.assert_allclose(inv.torque, closed_form_f(th, thd, thdd), rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("column", (2, 3, 4))
def test_pinned_jacobians_against_differences_of_the_closed_form(rabbit, column):
    """df/dth_ddot_j, df/dth_j, df/dth_dot_j of the swing femur, swing tibia and torso columns against central
    differences of the closed form f (step 1e-6; rounding ~ 1e-16 |f| / 1e-6 ~ 1e-7): rtol 1e-6, atol 1e-5."""
    h = 1e-6
    e = np.zeros(5)
    e[column] = h
    for th, thd, thdd, _ in _states(8, seed=5):
        inv = rabbit.inverse_dynamics(th, thd, thdd, "left", np.zeros(2), column, full=True)
        for got, diff in ((inv.d_acceleration, closed_form_f(th, thd, thdd + e) - closed_form_f(th, thd, thdd - e)),
                          (inv.d_position, closed_form_f(th + e, thd, thdd) - closed_form_f(th - e, thd, thdd)),
                          (inv.d_velocity, closed_form_f(th, thd + e, thdd) - closed_form_f(th, thd - e, thdd))):
            np.testing.assert_allclose(got, diff / (2 * h), rtol=1e-6, atol=1e-5)
    with pytest.raises(ValueError, match="stance column"):
        rabbit.inverse_dynamics(th, thd, thdd, "left", np.zeros(2), STANCE_TIBIA)


def test_actuators_on_the_angles_by_virtual_work(rabbit):
    """B_theta = Phi^T B_q: a joint torque tau does the work tau q_dot_joint, and q_dot_joint in the angles' rates is
    the joint's row of the closed form's Q (hip = femur - torso, knee = tibia - femur). Exact (integers)."""
    names = ("stance_hip", "stance_knee", "swing_hip", "swing_knee")
    want = np.array([[1, -1, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1], [-1, 0, -1, 0]], dtype=float)
    got = rabbit.actuator_torque_map(names)
    assert np.array_equal(got, want)
    assert np.array_equal(rabbit.actuator_torque_map(("stance_ankle",))[:, 0], np.eye(5)[STANCE_TIBIA])
    mapping = derived_mapping(got, rabbit.links)
    assert np.array_equal(mapping @ got, np.eye(4))  # every actuator's torque is its own
    delivered = got @ mapping
    rows = [0, 2, 3, 4]  # all but the stance tibia (the unactuated point foot) get exactly what is asked
    assert np.array_equal(delivered[rows], np.eye(5)[rows])


def test_a_foot_not_on_its_leg_and_a_broken_chain_are_refused(rabbit):
    model = rabbit.model
    with pytest.raises(WalkerModelError, match="foot frame 'right_foot' is not on leg 'left'"):
        PinnedStance(model, (0, 1, 2), {"left": (3, 4), "right": (5, 6)}, {"left": "right_foot", "right": "left_foot"})
    with pytest.raises(WalkerModelError, match="not a child"):
        PinnedStance(model, (0, 1, 2), {"left": (4, 3), "right": (5, 6)}, {"left": "left_foot", "right": "right_foot"})


# ---------------------------------------------------------------- YAML: the old form and the new

def _write(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _biped_new_form(tmp_path: Path, source: str, actuators: str) -> Path:
    text = (ROOT / source).read_text()
    text = text.replace("../robots/", f"{ROOT}/robots/")
    text = text.replace("left: {hip: left_hip, foot: left_foot}", "left: {joints: [left_hip], foot: left_foot}")
    text = text.replace("right: {hip: right_hip, foot: right_foot}", "right: {joints: [right_hip], foot: right_foot}")
    start = text.index("  actuators:\n")
    end = text.index("  fall:", start)
    text = text[:start] + f"  actuators: {actuators}\n" + text[end:]
    return _write(tmp_path, text, Path(source).name)


@pytest.mark.parametrize(("source", "actuators"), (("configs/biped.yaml", "[stance_ankle, left_hip, right_hip]"),
                                                   ("configs/biped_hip_only.yaml", "urdf")))
def test_the_new_form_gives_the_shipped_actuation(tmp_path, source, actuators):
    """The shipped configs' explicit T is what fel derives from their URDF joints (exactly)."""
    old = build_experiment(load_config(ROOT / source))
    new = build_experiment(load_config(_biped_new_form(tmp_path, source, actuators)))
    assert new.actuator_names == old.actuator_names
    assert np.array_equal(new.mapping, old.mapping)
    assert np.array_equal(new.actuator_torque_map, old.actuator_torque_map)
    assert new.angle_names == old.angle_names == ("stance", "swing", "torso")


def test_the_new_form_biped_runs_as_the_old(tmp_path):
    """Two cycles of 2 seeds: the same numbers to the bit."""
    old = build_experiment(load_config(ROOT / "configs/biped.yaml"))
    new = build_experiment(load_config(_biped_new_form(tmp_path, "configs/biped.yaml",
                                                       "[stance_ankle, left_hip, right_hip]")))
    a, b = old.run(seeds=[0, 1], cycles=2), new.run(seeds=[0, 1], cycles=2)
    assert np.array_equal(a.feedback_per_cycle, b.feedback_per_cycle)
    assert np.array_equal(a.theta_final, b.theta_final)


RABBIT_YAML = """
name: rabbit_build
robot: {{urdf: {root}/robots/rabbit.urdf, root_joint: null}}
primitive: {{period: 1.0, n_basis: 16, alpha_z: 25.0, beta_z: 6.25}}
joints:
  stance_femur: {{role: track, kp: 400.0, kd: 40.0,
                 init: {{imitate: {{sine: {{offset: 0.2, amplitude: 0.1, phase: 0}}}}}}}}
  stance_tibia: {{role: track, kp: 400.0, kd: 40.0, init: {{constant: {{baseline: 0.0}}}}}}
  swing_femur: {{role: track, kp: 400.0, kd: 40.0, init: {{constant: {{baseline: 0.0}}}}}}
  swing_tibia: {{role: stabilize, target: {{angle: -0.1}}, kp: 200.0, kd: 20.0, init: {{constant: {{baseline: 0.0}}}}}}
  torso: {{role: stabilize, target: {{angle: 0.1}}, kp: 400.0, kd: 40.0, init: {{random: {{std: 0.05, baseline: 0.0}}}},
          learn: true}}
control: {{rate_hz: 200, substeps: 1, feedforward: midpoint}}
learning: {{error: all, gradient: full, update: online, step: {{rule: gauss_newton, eta: 0.25, damping: 0.1}}}}
run: {{cycles: 2, seeds: 2, seed: 0}}
walker:
  base: {{x: base_x, z: base_z, pitch: base_pitch}}
  legs:
    left: {{joints: [left_hip, left_knee], foot: left_foot}}
    right: {{joints: [right_hip, right_knee], foot: right_foot}}
  first_stance: left
  contact: {{solver: kkt, impact: plastic}}
  actuators: {actuators}
  fall: {{min_hip_height: 0.4, max_torso_angle: 1.0}}
"""


@pytest.mark.parametrize("actuators", ("urdf", "[left_hip, left_knee, right_hip, right_knee]"))
def test_rabbit_builds_from_its_urdf_and_yaml(tmp_path, actuators):
    """RABBIT's walker: 5 angles named from its links, 4 actuators in roles read from the URDF (or listed), T
    derived; one cycle runs to its end (whether it stays up is not claimed: the PD stabilizer has no stance-foot
    torque)."""
    config = load_config(_write(tmp_path, RABBIT_YAML.format(root=ROOT, actuators=actuators), "rabbit.yaml"))
    experiment = build_experiment(config)
    assert experiment.angle_names == ("stance_femur", "stance_tibia", "swing_femur", "swing_tibia", "torso")
    assert experiment.primitive_names == ("left_femur", "left_tibia", "right_femur", "right_tibia", "torso")
    assert experiment.actuator_names == ("stance_hip", "stance_knee", "swing_hip", "swing_knee")
    assert not experiment.exact_actuation
    result = experiment.run(seeds=[0, 1], cycles=1)
    assert result.feedback_per_cycle.shape == (2, 1)


def test_rabbit_yaml_errors_name_the_key(tmp_path):
    bad = RABBIT_YAML.format(root=ROOT, actuators="[left_hip, right_knee]")
    with pytest.raises(ConfigError, match="walker.actuators"):
        build_experiment(load_config(_write(tmp_path, bad, "a.yaml")))
    bad = RABBIT_YAML.format(root=ROOT, actuators="urdf").replace("foot: left_foot", "foot: right_foot", 1)
    with pytest.raises(ConfigError, match="walker.legs"):
        build_experiment(load_config(_write(tmp_path, bad, "b.yaml")))
    bad = RABBIT_YAML.format(root=ROOT, actuators="urdf").replace("joints: [left_hip, left_knee]", "hip: left_hip")
    with pytest.raises(ConfigError, match="walker.legs"):
        load_config(_write(tmp_path, bad, "c.yaml"))
