"""The coupled sampled-loop check (fel.check.sampled_loop, fel.check.validation): the exact zero-order-hold plant
and closed loop against closed forms, its bounds against the single-joint closed form and against simulation, and
the refusals and warnings it gives on the three-link arm and the Panda.

Simulations here run with the check switched off (``no_check``), so that they are an independent witness.
"""

import logging
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import fel.experiment.fixed_base
from fel.check.sampled_loop import SampledLoop, sampled_pd_transition, sampled_plant, spectral_radius, stable_kd_range
from fel.check.validation import MARGIN_WARNING, check_gains
from fel.cli import main
from fel.config.core import load_config
from fel.control.feedback import FeedbackLaw
from fel.experiment import FixedBaseExperiment

ROOT = Path(__file__).resolve().parent.parent
ARM = ROOT / "configs" / "arm.yaml"
THREE_LINK = ROOT / "configs" / "three_link_arm.yaml"
PANDA = ROOT / "configs" / "panda.yaml"
G = 9.81  # [m/s^2]


def law_of(kp, kd, selection=None) -> FeedbackLaw:
    """A feedback law on ``n`` joint coordinates (C = B = I unless given), all tracking."""
    kp, kd = np.atleast_1d(np.asarray(kp, float)), np.atleast_1d(np.asarray(kd, float))
    n = len(kp)
    selection = np.eye(n) if selection is None else np.asarray(selection, float)
    return FeedbackLaw(names=tuple(f"j{i}" for i in range(n)), roles=("track",) * n, kp=kp, kd=kd,
                       selection=selection, offset=np.zeros(n), target=np.full(n, np.nan), actuation=np.eye(n),
                       error_mask=np.zeros(n), joints=np.arange(n))


def loop_of(law, mass, stiffness=None, dt=0.01) -> SampledLoop:
    mass = np.asarray(mass, float)[None]
    stiffness = np.zeros_like(mass) if stiffness is None else np.asarray(stiffness, float)[None]
    return SampledLoop(mass, stiffness, law, dt, ("here",))


@pytest.fixture
def no_check(monkeypatch):
    monkeypatch.setattr(fel.experiment.fixed_base, "check_gains_periodic",
                        lambda *args: (SimpleNamespace(loops=[]), None))


# ---------------------------------------------------------------------------------------------------- closed forms


def test_sampled_plant_of_a_double_integrator():
    """m qdd = u held over dt: q gains dt^2/2 u/m, v gains dt u/m (tolerance 1e-12)."""
    m, dt = 0.3, 0.01
    phi, gamma = sampled_plant(np.array([[[m]]]), np.zeros((1, 1, 1)), np.eye(1), dt)
    assert np.allclose(phi[0], [[1, dt], [0, 1]], rtol=0, atol=1e-12)
    assert np.allclose(gamma[0], [[dt**2 / (2 * m)], [dt / m]], rtol=0, atol=1e-12)


def test_sampled_plant_of_an_inverted_pendulum():
    """m qdd - k q = u (gravity stiffness -k): with w = sqrt(k/m), Phi = [[cosh, sinh/w], [w sinh, cosh]] (w dt) and
    Gamma = [(cosh - 1)/(m w^2), sinh/(m w)] (tolerance 1e-12)."""
    m, k, dt = 0.5, 4.0, 0.02
    w = np.sqrt(k / m)
    c, s = np.cosh(w * dt), np.sinh(w * dt)
    phi, gamma = sampled_plant(np.array([[[m]]]), np.array([[[-k]]]), np.eye(1), dt)
    assert np.allclose(phi[0], [[c, s / w], [w * s, c]], rtol=0, atol=1e-12)
    assert np.allclose(gamma[0], [[(c - 1) / (m * w**2)], [s / (m * w)]], rtol=0, atol=1e-12)


def test_a_single_joint_reproduces_the_single_joint_bound():
    """One joint, no gravity: the coupled loop is the single-joint loop. Its radius equals the closed-form
    transition's (1e-9), and its stable kd range found by search and bisection is Jury's (kp dt/2, 2 m/dt): the upper
    end to 1e-6; the lower end to 1e-3, as there |z| leaves 1 only by (kd - kp dt/2) dt / 2m, near the rounding of the
    eigenvalues."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        kp, m, dt = 10 ** rng.uniform(-1, 3), 10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-4, -1.5)
        low, high = stable_kd_range(kp, m, dt)
        kd = np.sqrt(low * high)
        loop = loop_of(law_of(kp, kd), [[m]], dt=dt)
        assert loop.radii()[0] == pytest.approx(spectral_radius(sampled_pd_transition(kp, kd, m, dt)), rel=0, abs=1e-9)
        found = loop.gain_interval(0, "kd")
        assert found[0] == pytest.approx(low, rel=1e-3, abs=0) and found[1] == pytest.approx(high, rel=1e-6, abs=0)


def test_a_decoupled_pair_is_as_stable_as_its_worse_joint():
    """Diagonal M: the closed loop is block diagonal, its radius the larger of the two single-joint radii (1e-9),
    stable or not."""
    m, kp, dt = np.array([0.2, 0.05]), np.array([40.0, 10.0]), 0.01
    for kd in ([5.0, 2.0], [5.0, 9.0], [39.0, 2.0]):
        loop = loop_of(law_of(kp, kd), np.diag(m), dt=dt)
        single = max(spectral_radius(sampled_pd_transition(kp[i], kd[i], m[i], dt)) for i in range(2))
        assert loop.radii()[0] == pytest.approx(single, rel=0, abs=1e-9)


def test_gravity_sets_the_lowest_stiffness_that_holds():
    """An inverted pendulum (gravity stiffness -k) under PD holds only with kp > k: the low end of the kp range is k
    (5e-3 relative; the sampling shifts it by O(dt^2))."""
    m, k = 0.25, 4.905
    loop = loop_of(law_of(20.0, 1.0), [[m]], [[-k]], dt=0.01)
    low, high = loop.gain_interval(0, "kp")
    assert low == pytest.approx(k, rel=5e-3, abs=0) and high > 20.0


def test_two_coaxial_joints_share_their_damping():
    """Two joints on one axis (the Panda's first and third when the shoulder is straight): inner inertia I1, outer
    I2, M = [[I1 + I2, I2], [I2, I2]]. The fast mode sees both dampings: with kd on both it is stable only for
    kd < 2 / (dt lambda_max(M^-1)), well below what each joint allows alone (2 m_j / dt, the others free; the ratio
    tends to 1/2 as I1 / I2 -> 0).
    For kp -> 0 the closed-loop matrix is diagonalized by M^-1 Kd; the bound is exact to O(kp dt^2)."""
    i1, i2, dt = 0.04, 0.1, 1e-3
    mass = np.array([[i1 + i2, i2], [i2, i2]])
    bound = 2.0 / (dt * np.linalg.eigvalsh(np.linalg.inv(mass)).max())
    alone = 2.0 / (dt * np.diag(np.linalg.inv(mass)))
    assert bound < 0.7 * alone.min()
    kp = np.array([1e-3, 1e-3])
    assert loop_of(law_of(kp, [0.98 * bound] * 2), mass, dt=dt).radii()[0] < 1
    assert loop_of(law_of(kp, [1.02 * bound] * 2), mass, dt=dt).radii()[0] > 1
    assert loop_of(law_of(kp, [0.98 * alone.min()] * 2), mass, dt=dt).radii()[0] > 1  # each alone would pass


# ------------------------------------------------------------------------------------------ against the simulation


def held(q: dict[str, float], *overrides: str) -> list[str]:
    """Overrides that hold the tracking joints still at ``q`` (no learning in the short runs below)."""
    return [f"joints.{name}.init={{constant: {{baseline: {value}}}}}" for name, value in q.items()] + \
        ["learning.skip_cycles=5", *overrides]


def coupled_report(config):
    """The real gain check of a config (callable while the experiment's own check is switched off)."""
    experiment = FixedBaseExperiment(config)
    return check_gains(config, experiment.law, experiment.robot, experiment.primitive,
                       *experiment.initial_weights(config.run.seed))


def last_feedback(config_path: Path, overrides: list[str], cycles: int = 3) -> float:
    """The stabilizing feedback [N m] of the last of ``cycles`` cycles, simulated for one seed."""
    run = FixedBaseExperiment(load_config(config_path, overrides)).run([0], cycles)
    return float(run.feedback_per_cycle[0, -1])


def test_the_arms_coupled_bound_agrees_with_the_simulation(no_check):
    """The arm held at its nominal configuration: the coupled bound on the elbow's kd is 19.95 (the single-joint
    estimate says 21.21). Simulated, kd = 0.97 x bound stays calm and kd = 1.03 x bound shakes: in the third cycle
    its stabilizing feedback is more than 20 times the calm one's."""
    hold = held({"shoulder": np.pi / 2})
    bound = coupled_report(load_config(ARM, hold)).coupled.gain_interval(1, "kd")[1]
    assert bound == pytest.approx(19.95, rel=0, abs=0.01)
    calm = last_feedback(ARM, hold + [f"joints.elbow.kd={0.97 * bound}"])
    assert last_feedback(ARM, hold + [f"joints.elbow.kd={1.03 * bound}"]) > 20 * calm


def test_an_undamped_role_can_borrow_damping(capsys):
    """The arm's elbow with kd = 0: alone, a pure P loop under a zero-order hold is unstable, but the elbow's mode
    moves the shoulder too, whose kd damps it. The coupled check accepts it (fel check exits 0) and the simulation
    runs 4 cycles without diverging; with the shoulder's kd at 0 as well it is refused, and diverges."""
    assert main(["check", str(ARM), "--set", "joints.elbow.kd=0"]) == 0
    result = FixedBaseExperiment(load_config(ARM, ["joints.elbow.kd=0", "learning.skip_cycles=5"])).run([0], 4)
    assert not result.diverged.any()
    assert main(["check", str(ARM), "--set", "joints.elbow.kd=0", "--set", "joints.shoulder.kd=0"]) == 2
    assert "raise joints.elbow.kd above" in capsys.readouterr().err


def test_gravity_too_strong_for_kp_is_refused(capsys):
    """The upper link (1 kg, 1 m) held vertical needs kp > m g l / 2 = 4.905 N m/rad on its world angle (the
    gravity stiffness; the single-joint estimate, which leaves gravity out, accepted kp = 2)."""
    assert main(["check", str(ARM), "--set", "joints.elbow.kp=2"]) == 2
    err = capsys.readouterr().err
    assert "joints.elbow.kp: kp = 2 is too low" in err and "raise joints.elbow.kp above 4.9" in err
    assert main(["check", str(ARM), "--set", "joints.elbow.kp=5.2"]) == 0


def test_gravity_too_strong_for_kp_falls(no_check):
    """Simulated, kp = 2 on the elbow lets the upper link fall within 20 cycles (measured: cycles 13 and 16)."""
    result = FixedBaseExperiment(load_config(ARM, ["joints.elbow.kp=2", "learning.skip_cycles=19"])).run([0], 20)
    assert result.diverged.all() and "stabilized coordinate of 'elbow'" in result.divergence_reason[0]


# ---------------------------------------------------------------------------------------------------- three-link arm


def test_three_link_arm_refuses_the_light_end_links_kd(capsys):
    """configs/three_link_arm.yaml with the elbow's kd at the arm's 10: the end link alone allows kd < 3.17 at the
    nominal configuration, but where the elbow straightens the frozen coupled loop is unstable for kd > 1.81. The
    periodic test decides (tests/test_periodic_check.py): kd = 2 crosses that window and runs (passed, with the frozen
    numbers kept); kd = 2.5 grows a deviation 2.7e6 times there and is refused, naming the wrist, the frozen bound,
    the rate and the periodic test; kd = 1 passes."""
    sets = ["--set", "joints.elbow.kd=10"]
    assert main(["check", str(THREE_LINK), *sets, "--set", "joints.wrist.kd=2"]) == 0
    assert main(["check", str(THREE_LINK), *sets, "--set", "joints.wrist.kd=2.5"]) == 2
    err = capsys.readouterr().err
    assert "joints.wrist.kd: kd = 2.5 is too high" in err and "'wrist' (1.00)" in err
    assert "lower joints.wrist.kd below 1.81" in err and "raise control.rate_hz above 1" in err
    assert "or lower the kp and kd of these roles together (fel check --suggest-gains prints a patch)" in err
    assert "0.1 < kd < 3.167" in err  # the single-joint estimate it overrules
    assert "a deviation grows at most 2.72e+06 times" in err
    assert main(["check", str(THREE_LINK), *sets, "--set", "joints.wrist.kd=1"]) == 0


def test_three_link_arms_bound_agrees_with_the_simulation(no_check):
    """The three-link arm held where the check finds its worst configuration (shoulder 1.378, elbow 0.221, the end
    link vertical): kd = 0.95 x the coupled bound stays calm; at 1.1 x the bound the arm shakes, its stabilizing
    feedback in the third cycle more than 20 times the calm one's."""
    hold = held({"shoulder": 1.378, "elbow": 0.221}, "joints.elbow.kd=10")
    bound = coupled_report(load_config(THREE_LINK, hold)).coupled.gain_interval(2, "kd")[1]
    assert 1.7 < bound < 1.9
    calm = last_feedback(THREE_LINK, hold + [f"joints.wrist.kd={0.95 * bound}"])
    assert last_feedback(THREE_LINK, hold + [f"joints.wrist.kd={1.1 * bound}"]) > 20 * calm


# ---------------------------------------------------------------------------------------------------- Panda


def test_panda_refuses_damping_shared_by_its_roll_joints(capsys):
    """configs/panda.yaml, upright: joints 1, 3 and 5 turn about nearly one axis. With kd = 25 on joints 1 and 3,
    each far below its single-joint bound (74.7 and 62.7 at 1000 Hz), the coupled loop is unstable (refused, joint 3
    named with the bound with joint 1's kd as given); the shipped kd = 5 passes with a gain margin above the warning."""
    sets = ["--set", "joints.panda_joint1.kd=25", "--set", "joints.panda_joint3.kd=25"]
    assert main(["check", str(PANDA), *sets]) == 2
    err = capsys.readouterr().err
    assert "joints.panda_joint3.kd: kd = 25 is too high" in err and "'panda_joint3' (1.00)" in err
    assert "lower joints.panda_joint3.kd below 22.7" in err
    assert main(["check", str(PANDA)]) == 0
    assert coupled_report(load_config(PANDA)).gain_margin > MARGIN_WARNING


def test_panda_refused_gains_diverge_in_simulation(no_check):
    """Simulated (PD and feedforward, no learning), kd = 25 on joints 1 and 3 diverges in cycle 0; kd = 20 (accepted,
    with a warning: margin 1.10) and the shipped kd = 5 do not."""
    def run(kd):
        overrides = [f"joints.panda_joint1.kd={kd}", f"joints.panda_joint3.kd={kd}", "learning.skip_cycles=5"]
        return FixedBaseExperiment(load_config(PANDA, overrides)).run([0], 1)

    assert run(25).diverged.all()
    assert not run(20).diverged.any() and not run(5).diverged.any()


def test_a_thin_margin_is_warned_about(caplog, capsys):
    """kd = 20 on the Panda's joints 1 and 3 passes (margin 1.10 < 1.5): a warning names the margin and the kd to
    lower, and `fel check` marks the margin."""
    with caplog.at_level(logging.WARNING, logger="fel.check.validation"):
        code = main(["check", str(PANDA), "--set", "joints.panda_joint1.kd=20", "--set", "joints.panda_joint3.kd=20"])
    assert code == 0
    warning = " ".join(r.getMessage() for r in caplog.records if r.levelno == logging.WARNING)
    assert "gain margin of only 1.1" in warning and "consider lowering joints.panda_joint" in warning
    assert "gain margin 1.1 (LOW" in capsys.readouterr().out

