"""A walker learns its model (``learning.model.learn``, fel/walker/model_plans.py): the pinned stance's regressor rows,
the identification of a load the model was not told of, the re-plan on the learned model, and the refusals.

The reference for "the true body" is written here by hand: the hip-only walker's ``hip`` body (10 kg at the hip and
the 40 kg torso, merged by Pinocchio) with a 5 kg point mass added at its origin, ``m += 5`` and nothing else (its
first moment and its inertia about the origin are unchanged), independently of fel's payload code."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fel
from fel.cli import main
from fel.errors import ConfigError
from fel.runs.build import build_experiment

HIP_ONLY = "configs/biped_hip_only.yaml"
LEARN = ["learning.model.learn=true", "walker.stabilizer.identify_slope=null", "learning.model.bodies=[hip]"]
PAYLOAD = ["plant.payload={frame: hip, mass: 5.0}"]
HIP_BODY = 2  # the hip body's index among the walker's bodies (base_x_link, base_z_link, hip, left_leg, right_leg)
ROW_RTOL = 1e-10  # regressor rows against RNEA through Phi^T: round-off of sums of ~50 N m terms


@pytest.fixture()
def at_root(root, monkeypatch):
    monkeypatch.chdir(root)
    return root


def _experiment(overrides):
    return build_experiment(fel.load_config(HIP_ONLY, overrides))


def _run_keeping_rows(experiment, cycles, seeds=(0,)):
    """Run ``seeds`` for ``cycles`` cycles, keeping every cycle's regressor rows and torques."""
    planner, kept = experiment.planner, {}
    end_cycle = planner.end_cycle

    def keep(cycle, active):
        kept[cycle] = (planner._rows.copy(), planner._targets.copy())  # noqa: SLF001 - the data are the point
        end_cycle(cycle, active)

    planner.end_cycle = keep
    return experiment.run(list(seeds), cycles), kept


def test_a_steps_rows_are_the_pinned_inverse_dynamics(at_root):
    """For random angles, rates, accelerations and either stance: the learned columns' rows times the URDF's
    parameters, plus the fixed bodies' share, give ``Phi^T f(q, v, a)`` by RNEA on the pinned state."""
    experiment = _experiment(LEARN)
    planner, pinned = experiment.planner, experiment.pinned
    planner.start(2, 1)
    planner.begin_cycle(4)
    rng = np.random.default_rng(3)
    dt = planner.dt
    for k, stance in enumerate(["left", "right", "left", "right"]):
        th0, th1 = rng.uniform(-0.3, 0.3, (2, 2, 3)) + [0.0, 0.0, 0.0]
        rate0, rate1 = rng.uniform(-1.5, 1.5, (2, 2, 3))
        foot = rng.uniform(-1, 1, (2, 2))
        expected = np.empty((2, 3))
        for s in range(2):
            state = pinned.state(0.5 * (th0[s] + th1[s]), 0.5 * (rate0[s] + rate1[s]), (rate1[s] - rate0[s]) / dt,
                                 stance, foot[s])
            expected[s] = state.phi.T @ pin.rnea(pinned.model, pinned.data, state.q, state.v, state.a)
        torque = rng.uniform(-50, 50, (2, 3))
        planner.observe_step(k, [0, 1], (th0, rate0), (th1, rate1), torque, stance, foot)
        rows, targets = planner._rows[:, k], planner._targets[:, k]  # noqa: SLF001 - the rows are the point
        predicted = torque - targets + rows @ experiment.robot.body_parameters()[HIP_BODY]
        np.testing.assert_allclose(predicted, expected, rtol=ROW_RTOL, atol=ROW_RTOL * np.abs(expected).max())


def test_the_loaded_walkers_data_are_its_true_bodys(at_root):
    """Cycle 0 of the hip-only walker carrying 5 kg at the hip that its model does not know: the data explain the
    true body (URDF + 5 kg at the origin, by hand) to 1e-3 of the torques' rms (measured 1.8e-4: the midpoint rule's
    O(dt^2)); the URDF's body leaves 0.2 or more (measured 0.35). Then the model learns that body: after cycle 0
    its mass within 0.05 kg of 55 kg (measured 0.003) and its first moment within 0.02 kg m of 20 kg m, and the seed
    re-plans on it once (its plan's model is the learned one); a second seed, learning the same body, takes that plan
    (one orbit search for both)."""
    experiment = _experiment(LEARN + PAYLOAD)
    _, kept = _run_keeping_rows(experiment, 2, seeds=(0, 1))
    rows, targets = kept[0]
    used = np.abs(rows[0]).sum(axis=(1, 2)) > 0
    assert used.sum() >= 0.9 * len(used)  # every step of the clock-switched walker is a pinned stance
    urdf = experiment.robot.body_parameters()[HIP_BODY]
    true = urdf.copy()
    true[0] += 5.0
    scale = np.sqrt(np.mean(targets[0][used] ** 2))

    def rms(parameters):
        return np.sqrt(np.mean((rows[0][used] @ parameters - targets[0][used]) ** 2))

    assert rms(true) < 1e-3 * scale, rms(true) / scale
    assert rms(urdf) > 0.2 * scale, rms(urdf) / scale
    planner = experiment.planner
    learned = planner.models.copies[0].body_parameters()[HIP_BODY]
    assert abs(learned[0] - 55.0) < 0.05 and abs(learned[3] - 20.0) < 0.02, learned[:4]
    assert planner.replans == [[0], [0]] and planner.of_seed[0] is planner.of_seed[1]
    assert len(planner._built) == 1  # noqa: SLF001 - one orbit search
    plan_model = planner.of_seed[0].pinned.model
    np.testing.assert_array_equal(plan_model.inertias[HIP_BODY + 1].toDynamicParameters(),
                                  planner.planned[0][HIP_BODY])


def test_with_its_model_learned_the_loaded_walker_learns_its_gait(at_root):
    """One seed, 5 kg at the hip: learning the model, cycle 7's feedback is at most 10 % of the first two cycles'
    (measured 6.6 %); with the model not learning cycle 4's is above 30 % (measured 54 %; 44 % by cycle 8: the orbit
    is the lighter walker's)."""
    ratios = {}
    for learn in (True, False):
        overrides = LEARN + PAYLOAD if learn else ["walker.stabilizer.identify_slope=null"] + PAYLOAD
        result = fel.run(fel.load_config(HIP_ONLY, overrides), seeds=[0], cycles=7 if learn else 4)
        feedback = result.feedback_per_cycle[0]
        ratios[learn] = feedback[-1] / feedback[:2].mean()
        if learn:  # every body's mass per cycle, for model_masses.png: the hip's the loaded one from cycle 0 on
            masses = result.extras.rollouts_per_seed["model_mass"]
            assert masses.shape == (1, 7, 5) and np.all(np.abs(masses[0, :, HIP_BODY] - 55.0) < 0.05), masses
    assert ratios[True] < 0.10 and ratios[False] > 0.30, ratios


@pytest.mark.parametrize("config, overrides, key", [
    ("configs/biped.yaml", ["learning.model.learn=true"], "learning.model.learn"),
    (HIP_ONLY, LEARN + ["learning.model.harmonics=10"], "learning.model.harmonics"),
    (HIP_ONLY, LEARN + ["learning.model.friction=true"], "learning.model.friction"),
    (HIP_ONLY, ["learning.model.learn=true"], "learning.model.learn"),  # with the shipped identify_slope
    (HIP_ONLY, LEARN + ["learning.model.bodies=[base_x_link]"], "learning.model.bodies"),  # massless: no parameters
])
def test_what_a_walkers_model_learning_does_not_do_is_refused(at_root, tmp_path, capsys, config, overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        build_experiment(fel.load_config(config, overrides))
    argv = ["run", config, "--seeds", "1", "--cycles", "2", "--no-progress", "--out", str(tmp_path / "run")]
    for override in overrides:
        argv += ["--set", override]
    assert main(argv) == 2
    assert key in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_acceptance_hip_only_with_a_5_kg_load_20_seeds(at_root):
    """Issue 28: the hip-only walker with 5 kg on its torso in the plant, the model not told, 20 seeds x 30 cycles:
    with learning.model.learn every seed's cycles 28-30 at most 5 % of its first two and the torso's forward
    trajectory within 0.02 rad of its target; none falls."""
    result = fel.run(fel.load_config(HIP_ONLY, LEARN + PAYLOAD), seeds=20, cycles=30)
    feedback = result.feedback_per_cycle
    ratio = feedback[:, 27:30].mean(axis=1) / feedback[:, :2].mean(axis=1)
    assert not result.diverged.any(), result.divergence_reason
    assert (ratio <= 0.05).all(), ratio
    assert (result.target_error <= 0.02).all(), result.target_error


def test_on_mujocos_ground_the_soft_impacts_are_left_out(at_root):
    """On MuJoCo's ground the landing foot's soft impact spreads over the step after the clock's switch (a residual of
    thousands of N m where the median step's is 0.5 N m): those steps are dropped as outliers, and with no model error
    the learned hip body stays within 1 kg of the URDF's 50 kg (measured 50.0-50.3 kg; keeping them it was learned at
    0.13 kg with its centre of mass 6 m away, and the walker fell)."""
    pytest.importorskip("mujoco")
    experiment = _experiment(LEARN + ["plant.engine=mujoco"])
    experiment.run([0], 2)
    planner = experiment.planner
    mass = planner.models.copies[0].body_parameters()[HIP_BODY, 0]
    assert abs(mass - 50.0) < 1.0, mass
    assert planner.dropped_steps[0] >= 3  # at least the switches' steps (two per cycle, the first cycle's one)


def test_fel_check_says_what_the_walkers_model_learns(at_root, capsys):
    assert main(["check", HIP_ONLY, "--set", "learning.model.learn=true", "--set",
                 "walker.stabilizer.identify_slope=null"]) == 0
    out = capsys.readouterr().out
    assert "model: learns hip, left_leg, right_leg from every step without a touchdown" in out, out


def test_a_failed_re_plan_keeps_the_plan_and_waits_for_the_model_to_move(at_root, monkeypatch):
    """An orbit not found on the learned model: the seed keeps its plan, the failure is counted, and the next cycle
    does not search again for the same model (it waits for another REPLAN_CHANGE)."""
    import fel.walker.model_plans as model_plans
    from fel.errors import WalkerModelError

    experiment = _experiment(LEARN)
    planner = experiment.planner
    planner.start(1, 2)

    def no_orbit(*args, **kwargs):
        raise WalkerModelError("no orbit here")

    monkeypatch.setattr(model_plans, "zero_dynamics_orbit", no_orbit)
    learned = planner.models.copies[0].body_parameters()
    learned[HIP_BODY, 0] += 5.0
    planner.models.copies[0].set_body_parameters(learned)
    before = planner.of_seed[0]
    assert planner._gravity_change(before, planner.planned[0], learned) > model_plans.REPLAN_CHANGE  # noqa: SLF001
    planner._replan(0, learned, 0)  # noqa: SLF001 - the failure path is the point
    assert planner.of_seed[0] is before and planner.failed_replans == [1] and planner.replans == [[]]
    assert planner._gravity_change(before, planner.planned[0], learned) == 0.0  # noqa: SLF001 - no retry
