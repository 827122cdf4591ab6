"""fel.Controller, the step API for a real robot: the same numbers as fel run when synchronous, learning at cycle
boundaries off the control path by default, driven by a loop that is not fel's (examples/real_robot_loop.py)."""

from __future__ import annotations

import importlib.util
import threading
from pathlib import Path

import numpy as np
import pytest

import fel
from fel.plant.pinocchio_plant import PinocchioEngine

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "configs" / "arm.yaml"
ONLINE = ["learning.update=online", "learning.step.rule=normalized", "learning.step.eta=0.5"]


def _drive(controller: fel.Controller, cycles: int, on_call=None) -> None:
    """An external loop around fel's own engine (one copy): measure, command, hold the torque for dt."""
    config = controller.config
    engine = PinocchioEngine(controller.experiment.robot.model, 1, None, None, config.plant.friction_smoothing)
    q, v = (x[None].copy() for x in controller.initial_state())
    for n in range(cycles * controller.steps_per_cycle + 1):  # the last call closes the last cycle
        tau = controller.command(q[0].copy(), v[0].copy())
        if on_call is not None:
            on_call(n)
        engine.step(q, v, tau[None], controller.dt, config.control.substeps)


@pytest.mark.parametrize("name, overrides", [("arm.yaml", []), ("arm_ilc.yaml", []),
                                             ("arm.yaml", ONLINE)])
def test_synchronous_controller_matches_fel_run(name, overrides):
    """Synchronous updates: the controller under an external loop is fel run's experiment, to 1e-12 relative (the
    second-order rule, the ILC baseline's learned torque, and an online rule learning inside command)."""
    config = fel.load_config(ROOT / "configs" / name, overrides)
    cycles = 8
    with fel.Controller(config, seed=3, cycles=cycles, synchronous=True) as controller:
        _drive(controller, cycles)
        feedback = controller.feedback_per_cycle
        theta = controller.theta
    result = fel.run(config, seeds=[3], cycles=cycles)
    assert feedback.shape == (cycles,)
    assert feedback[-1] < 0.5 * feedback[0]  # it learned (so the comparison compares something)
    np.testing.assert_allclose(feedback, result.feedback_per_cycle[0], rtol=1e-12, atol=0)
    np.testing.assert_allclose(theta, result.theta_final[0], rtol=1e-12, atol=1e-14)


def test_asynchronous_updates_apply_only_at_cycle_boundaries():
    """The default: the weights change only in a call that starts a cycle, never within one. This loop runs a cycle
    in milliseconds, a robot in a period; before each call that starts a cycle it waits for the worker
    (``Controller.wait_for_worker``), as a paced loop leaves the worker the time, so updates land whatever the
    machine's load."""
    config = fel.load_config(ARM)
    cycles = 10
    with fel.Controller(config, seed=0, cycles=cycles) as controller:
        n_steps = controller.steps_per_cycle
        seen = []

        def record(n):
            seen.append((n, controller.theta))
            if (n + 1) % n_steps == 0:  # the next call closes the cycle and applies what has landed
                assert controller.wait_for_worker(timeout=60)

        _drive(controller, cycles, record)
        changes = [n for (n, a), (_, b) in zip(seen, seen[1:]) if not np.array_equal(a, b)]
        assert changes, "the weights never changed"
        assert all((n + 1) % n_steps == 0 for n in changes), changes  # call n + 1 starts a cycle
        # every update lands at the next boundary but one: cycle 1 (after skip_cycles) learned from, its update
        # applied as cycle 3 starts; cycle 2 ran while it was computed (measured only); then cycles 3, 5, 7
        assert changes == [3 * n_steps - 1, 5 * n_steps - 1, 7 * n_steps - 1, 9 * n_steps - 1], changes
        assert controller.updates == 4


def test_arm_learns_under_the_example_loop():
    """The issue's acceptance: a loop that is not fel's (the example's own RK4 on pin.aba) makes the arm learn to
    1 % of the first cycle's feedback within 20 cycles, with asynchronous learning. The loop waits for the worker
    before each cycle boundary (the example's ``lockstep``), as a robot paced at the control rate leaves it the time:
    the update of a cycle lands at the next boundary but one, and the run is the same whatever the machine's load
    (twice the same here). It gets there in cycle 9."""
    spec = importlib.util.spec_from_file_location("real_robot_loop", ROOT / "examples" / "real_robot_loop.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    cycles = 20
    feedback, times = example.run(ARM, cycles=cycles, substeps=4, realtime=False, lockstep=True)
    assert feedback.shape == (cycles,) and times.shape == (cycles * 100 + 1,)
    below = np.flatnonzero(feedback <= 0.01 * feedback[0])
    assert below.size and below[0] < cycles, feedback / feedback[0]
    again, _ = example.run(ARM, cycles=cycles, substeps=4, realtime=False, lockstep=True)
    assert np.array_equal(feedback, again)


def test_initial_state_is_on_the_control_law():
    """The start: the tracking joint at the primitive's q_d(0), the stabilized world angle of the upper link at its
    target pi/2 at rest (for the two-link arm the upper link's world angle is q_shoulder + q_elbow)."""
    with fel.Controller(ARM, seed=0) as controller:
        q, v = controller.initial_state()
        theta, g = controller.theta[None], controller._g  # noqa: SLF001 - the primitive's goal: not exposed
        primitive = controller.experiment.primitive
        desired = primitive.cycle(theta, g, primitive.settle(theta, g))
    assert q.shape == v.shape == (2,)
    assert q[0] + q[1] == pytest.approx(np.pi / 2, rel=0, abs=1e-12)
    assert v[0] + v[1] == pytest.approx(0.0, rel=0, abs=1e-12)
    assert q[0] == pytest.approx(desired.q[0, 0, 0], rel=0, abs=1e-9)


def test_walker_is_refused():
    with pytest.raises(fel.ConfigError, match="fixed-base robots only"):
        fel.Controller(ROOT / "configs" / "biped.yaml")


def test_command_checks_the_state_shape():
    with fel.Controller(ARM) as controller, pytest.raises(fel.MeasurementError, match=r"shape \(3,\), not \(2,\)"):
        controller.command(np.zeros(3), np.zeros(2))


def test_command_does_not_wait_for_a_slow_update():
    """An update that cannot finish (the learner held on purpose until the loop is over) never holds up a command
    call: once the worker is inside the first update, the loop's remaining 5 cycles all run, on the current weights,
    while it is still computing."""
    with fel.Controller(ARM, seed=0, cycles=6) as controller:
        learner = controller._learner  # noqa: SLF001 - slows or breaks the learner on purpose
        finish = learner.finish_cycle
        started, release, returned = threading.Event(), threading.Event(), []

        def held(*args):
            started.set()
            returned.append(release.wait(timeout=60))  # False: the loop waited for it (command blocked)
            finish(*args)

        def first_update_begun(n):
            if n == controller.steps_per_cycle:  # the call that handed cycle 0 to the worker
                assert started.wait(timeout=60)  # the rest of the loop runs while that update is held

        learner.finish_cycle = held
        try:
            _drive(controller, 6, first_update_begun)
            assert not returned  # no update had returned when the loop ended: no call waited for one
            assert controller.updates == 0
        finally:
            release.set()
        assert np.isfinite(controller.feedback_per_cycle).all() and returned == [True]


def test_an_error_on_the_worker_surfaces_in_command():
    with fel.Controller(ARM, seed=0, cycles=6) as controller:
        def broken(*args):
            raise RuntimeError("the update failed")

        controller._learner.finish_cycle = broken  # noqa: SLF001 - slows or breaks the learner on purpose
        with pytest.raises(RuntimeError, match="the update failed"):
            _drive(controller, 6, lambda n: _wait_before_boundary(controller, n))


def _wait_before_boundary(controller: fel.Controller, n: int) -> None:
    """Let the worker finish before each boundary (so the failed job is done when the next one starts)."""
    if (n + 1) % controller.steps_per_cycle == 0:
        assert controller.wait_for_worker(timeout=60)


def test_fels_mujoco_plant_driven_through_the_controller_is_fel_run_on_mujoco():
    """fel's MuJoCo engine as the robot behind fel.Controller (synchronous), on a plant that is not the model (a
    payload at the arm's tip): the same feedback per cycle as ``fel run`` with ``plant.engine: mujoco`` and that
    payload, to 1e-9 relative."""
    from fel.plant.world import engine_factory

    plant = ["plant.engine=mujoco", "plant.payload={frame: tip, mass: 0.3}"]
    config = fel.load_config(ARM, plant)
    cycles = 5
    with fel.Controller(fel.load_config(ARM), seed=1, cycles=cycles, synchronous=True) as controller:
        engine = engine_factory(config, controller.experiment.robot, 1)(config.plant.initial)
        q, v = (x[None].copy() for x in controller.initial_state())
        for _ in range(cycles * controller.steps_per_cycle + 1):
            tau = controller.command(q[0].copy(), v[0].copy())
            engine.step(q, v, tau[None], controller.dt, config.control.substeps)
        feedback = controller.feedback_per_cycle
    result = fel.run(config, seeds=[1], cycles=cycles)
    np.testing.assert_allclose(feedback, result.feedback_per_cycle[0], rtol=1e-9, atol=0)
    model_plant = fel.run(fel.load_config(ARM), seeds=[1], cycles=cycles)  # the comparison compares something:
    assert np.abs(model_plant.feedback_per_cycle[0] / feedback - 1).max() > 0.01  # the payload shows


def test_diverged_is_none_until_a_cycle_leaves_the_meaningful_region():
    """``controller.diverged``: None while learning (before any cycle and after normal ones), the reason once a cycle
    has left the meaningful region (here: the measured elbow held 2 rad past its target, beyond run.max_angle_error)."""
    with fel.Controller(ARM, seed=0, synchronous=True) as controller:
        assert controller.diverged is None
        _drive(controller, 1)
        assert controller.diverged is None
        q, v = controller.initial_state()
        q[1] += 2.0
        for _ in range(controller.steps_per_cycle + 1):
            controller.command(q, v)
        assert isinstance(controller.diverged, str) and controller.diverged
