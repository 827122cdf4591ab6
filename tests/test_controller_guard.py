"""fel.Controller as a real robot can trust it (issue 29): its arguments checked as fel.run's, bad measurements
refused without a trace, one owner and one life, torque limits, missed ticks, model learning, and the soak and
payload acceptance runs. docs/real-robot.md and docs/errors.md state each promise tested here."""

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


def _example():
    spec = importlib.util.spec_from_file_location("real_robot_loop", ROOT / "examples" / "real_robot_loop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


EXAMPLE = _example()


# ---------------------------------------------------------------------------------------------------- arguments

@pytest.mark.parametrize("kwargs, words", [
    (dict(seed=None), "seed=None would draw fresh entropy"), (dict(seed=-1), "seed: -1 is not a seed"),
    (dict(seed="a"), "seed: 'a' is not a seed"), (dict(seed=1.5), "seed: 1.5 is not a seed"),
    (dict(seed=True), "seed: True is not a seed"), (dict(seed=2 ** 32), "is not a seed"),
    (dict(cycles=0), "cycles must be at least 1"), (dict(cycles=-3), "cycles must be at least 1"),
    (dict(cycles=2.5), "cycles must be a whole number"), (dict(cycles="4"), "cycles must be a whole number"),
    (dict(cycles=1), "leaves no cycle to learn in"), (dict(cycles=10 ** 12), "memory"),
    (dict(synchronous="no"), "synchronous must be True or False"), (dict(synchronous=1), "True or False"),
])
def test_bad_arguments_are_fel_errors_naming_the_argument(kwargs, words):
    with pytest.raises(fel.FelError, match=words):
        fel.Controller(ARM, **kwargs)


def test_a_config_that_is_neither_a_config_nor_a_path_is_refused():
    with pytest.raises(fel.FelError, match="config must be an ExperimentConfig"):
        fel.Controller(3)


# ---------------------------------------------------------------------------------------------------- measurements

BAD_SAMPLES = [
    (np.array([np.nan, 0.0]), np.zeros(2)), (np.zeros(2), np.array([0.0, np.inf])),
    (np.array([-np.inf, 1.0]), np.zeros(2)), (np.zeros(3), np.zeros(2)), (np.zeros(2), np.zeros((1, 2))),
    (np.zeros((2, 1)), np.zeros(2)), ("ab", np.zeros(2)), (None, np.zeros(2)), ([1.0, "x"], np.zeros(2)),
]


def _loop(controller: fel.Controller, cycles: int, bad_every: int = 0, lockstep: bool = False,
          t0: float | None = None, on_call=None) -> tuple[list[np.ndarray], int]:
    """The example's own robot (RK4 on pin.aba, 4 substeps) around the controller; every ``bad_every``-th tick a
    bad sample comes first (a failed sensor read), is refused, and the read is repeated. ``lockstep``: wait for the
    worker before each boundary (as a paced loop leaves it the time); ``on_call(n)`` after call n. Returns the
    torques and the number of refusals."""
    robot = EXAMPLE.Robot(controller.config.robot.urdf, *controller.initial_state(), substeps=4)
    torques, refused = [], 0
    for n in range(cycles * controller.steps_per_cycle + 1):
        q, v = robot.measure()
        t = None if t0 is None else t0 + n * controller.dt
        if bad_every and n % bad_every == bad_every // 2:
            bad = BAD_SAMPLES[(n // bad_every) % len(BAD_SAMPLES)]
            with pytest.raises(fel.MeasurementError):
                controller.command(*bad, t)
            refused += 1
        tau = controller.command(q, v, t)
        assert np.isfinite(tau).all()
        torques.append(tau.copy())
        robot.hold(tau, controller.dt)
        if on_call is not None:
            on_call(n)
        if lockstep and (n + 1) % controller.steps_per_cycle == 0:
            assert controller.wait_for_worker(timeout=60)  # as a paced loop: the update lands at the next boundary
    return torques, refused


def test_bad_samples_change_nothing_bit_for_bit():
    """A run with bad samples interleaved (NaN, inf, wrong shapes, not numbers; each refused with MeasurementError,
    then the good read) gives the torques and feedback of the run without them, bit for bit (synchronous learning,
    so that the two runs are deterministic)."""
    runs = []
    for bad_every in (0, 7):
        with fel.Controller(ARM, seed=2, cycles=4, synchronous=True) as controller:
            torques, refused = _loop(controller, 4, bad_every)
            runs.append((np.array(torques), controller.feedback_per_cycle, controller.theta, refused))
    (clean, fb_clean, theta_clean, _), (dirty, fb_dirty, theta_dirty, refused) = runs
    assert refused > 50
    assert np.array_equal(clean, dirty) and np.array_equal(fb_clean, fb_dirty)
    assert np.array_equal(theta_clean, theta_dirty)
    with fel.Controller(ARM, seed=2) as controller:
        assert not np.array_equal(theta_clean, controller.experiment.initial_weights(2)[0])  # it learned


def test_a_time_stamp_that_does_not_advance_is_refused_and_changes_nothing():
    with fel.Controller(ARM, synchronous=True) as controller:
        q, v = controller.initial_state()
        controller.command(q, v, 1.0)
        for t in (1.0, 0.5, float("nan"), "1.1", True):
            with pytest.raises(fel.MeasurementError, match="time stamp"):
                controller.command(q, v, t)
        controller.command(q, v, 1.01)  # goes on


def test_a_non_finite_torque_is_never_returned_it_is_a_fault():
    """A finite measurement so far out of range that the torque overflows: ControllerError, and the controller
    refuses every later call (it cannot take that step back)."""
    with fel.Controller(ARM, synchronous=True) as controller:
        q, v = controller.initial_state()
        controller.command(q, v)
        with pytest.raises(fel.ControllerError, match="came out"), np.errstate(all="ignore"):
            controller.command(np.array([1e308, -1e308]), v)
        with pytest.raises(fel.ControllerError, match="fault"):
            controller.command(q, v)


# ---------------------------------------------------------------------------------------------------- lifecycle

def test_use_after_close_and_a_second_with_block_raise_at_once():
    controller = fel.Controller(ARM, seed=0, cycles=3)
    with controller:
        q, v = controller.initial_state()
        controller.command(q, v)
        with pytest.raises(fel.ControllerError, match="already open"), controller:
            pass
    with pytest.raises(fel.ControllerError, match="closed"):
        controller.command(q, v)
    with pytest.raises(fel.ControllerError, match="closed"), controller:
        pass
    controller.close()  # a second close does nothing
    assert controller.feedback_per_cycle.shape == (0,) and controller.theta.shape == (2, 10)


def test_a_second_thread_is_refused_at_once_and_the_owner_goes_on():
    """The thread of the first command owns the controller; another thread's call raises ControllerError (before
    and during the owner's calls: the owner waits for a refusal before its loop and again mid-loop) and changes
    nothing: the owner's run is the run without the intruder."""
    runs = []
    for intrude in (False, True):
        with fel.Controller(ARM, seed=1, cycles=3, synchronous=True) as controller:
            q, v = controller.initial_state()
            controller.command(q, v)
            errors: list[BaseException] = []
            stop, refused = threading.Event(), threading.Event()

            def intruder():
                while not stop.is_set():
                    try:
                        controller.command(q, v)
                    except fel.ControllerError as exc:
                        errors.append(exc)
                        refused.set()
                    stop.wait(1e-4)  # not a hot spin: leave the owner the interpreter

            def mid_loop(n):
                if intrude and n == controller.steps_per_cycle:
                    refused.clear()
                    assert refused.wait(timeout=60)  # refused while the owner is in its loop

            thread = threading.Thread(target=intruder)
            if intrude:
                thread.start()
                assert refused.wait(timeout=60)  # refused before the owner's loop
            torques, _ = _loop(controller, 3, on_call=mid_loop)
            stop.set()
            if intrude:
                thread.join()
                assert len(errors) >= 2 and all("thread" in str(e) for e in errors)
            runs.append(np.array(torques))
    assert np.array_equal(runs[0], runs[1])


def test_close_from_another_thread_stops_the_owner_at_its_next_call():
    controller = fel.Controller(ARM, seed=0, cycles=3)
    q, v = controller.initial_state()
    controller.command(q, v)
    closer = threading.Thread(target=controller.close)
    closer.start()
    closer.join()
    with pytest.raises(fel.ControllerError, match="closed"):
        controller.command(q, v)


# ---------------------------------------------------------------------------------------------------- limits, ticks

def _arm_with_effort(tmp_path: Path, effort: float) -> fel.ExperimentConfig:
    urdf = (ROOT / "robots" / "two_link_arm.urdf").read_text().replace('effort="500"', f'effort="{effort}"')
    (tmp_path / "arm.urdf").write_text(urdf)
    return fel.load_config(ARM, [f"robot.urdf={tmp_path / 'arm.urdf'}"])


def test_torques_are_clipped_to_the_urdf_effort_limits_and_saturated_cycles_are_not_learned(tmp_path):
    config = _arm_with_effort(tmp_path, 8.0)
    with fel.Controller(config, seed=0, cycles=4, synchronous=True) as controller:
        torques, _ = _loop(controller, 4)
        reports = controller.reports
        theta0 = controller.experiment.initial_weights(0)[0]
        assert np.array_equal(controller.theta, theta0)  # every cycle saturated: no update
    assert np.abs(np.array(torques)).max() <= 8.0
    assert len(reports) == 4 and all(r.saturated > 0 and not r.learned for r in reports)
    assert "clipped to the effort limits" in reports[1].skipped


def test_a_cycle_with_a_missed_tick_is_reported_and_not_learned():
    """Time stamps on the control period: each cycle spans N ticks and is learned from (after skip_cycles); a loop
    that misses a tick (the next sample comes 2 dt later) makes that cycle's report say so, and it is not learned."""
    with fel.Controller(ARM, seed=0, cycles=4, synchronous=True) as controller:
        robot = EXAMPLE.Robot(controller.config.robot.urdf, *controller.initial_state(), substeps=4)
        t = 0.0
        for n in range(4 * controller.steps_per_cycle + 1):
            t += controller.dt * (2 if n == 150 else 1)  # one tick missed in cycle 1
            tau = controller.command(*robot.measure(), t)
            robot.hold(tau, controller.dt * (2 if n == 149 else 1))
        reports = controller.reports
    assert [r.ticks for r in reports] == [100, 101, 100, 100]
    assert [r.learned for r in reports] == [True, False, True, True]
    assert "spanned 101 ticks" in reports[1].skipped and reports[0].samples == 100


def test_without_time_stamps_the_ticks_are_unknown():
    with fel.Controller(ARM, seed=0, cycles=2, synchronous=True) as controller:
        _loop(controller, 2)
        assert [r.ticks for r in controller.reports] == [None, None]


# ---------------------------------------------------------------------------------------------------- model learning

MUJOCO_PAYLOAD = ["plant.engine=mujoco", "plant.payload={frame: tip, mass: 0.3}"]


def _mujoco_loop(controller: fel.Controller, plant: fel.ExperimentConfig, cycles: int, lockstep: bool = False) -> None:
    """fel's MuJoCo engine (MuJoCo's own model, built from the URDF with the payload) as the robot, outside fel;
    ``lockstep``: wait for the worker before each boundary, as a paced loop leaves it the time."""
    from fel.plant.world import engine_factory

    engine = engine_factory(plant, controller.experiment.robot, 1)(plant.plant.initial)
    q, v = (x[None].copy() for x in controller.initial_state())
    for n in range(cycles * controller.steps_per_cycle + 1):
        tau = controller.command(q[0].copy(), v[0].copy())
        engine.step(q, v, tau[None], controller.dt, plant.control.substeps)
        if lockstep and (n + 1) % controller.steps_per_cycle == 0:
            assert controller.wait_for_worker(timeout=60)


def test_synchronous_model_learning_is_fel_run_with_model_learning():
    """learning.model.learn with fel.Controller (synchronous) on MuJoCo with a payload the model does not know: the
    feedback per cycle of fel run with the same plant and model learning, to 1e-9 relative."""
    pytest.importorskip("mujoco")
    learn = ["learning.model.learn=true"]
    cycles = 5
    plant = fel.load_config(ARM, MUJOCO_PAYLOAD)
    with fel.Controller(fel.load_config(ARM, learn), seed=1, cycles=cycles, synchronous=True) as controller:
        _mujoco_loop(controller, plant, cycles)
        feedback = controller.feedback_per_cycle
    result = fel.run(fel.load_config(ARM, MUJOCO_PAYLOAD + learn), seeds=[1], cycles=cycles)
    np.testing.assert_allclose(feedback, result.feedback_per_cycle[0], rtol=1e-9, atol=0)


def test_the_payload_is_learned_through_the_controller_within_20_cycles():
    """The acceptance: the arm with 0.3 kg at its tip that the model does not know, driven by an outside MuJoCo loop
    through fel.Controller with learning.model.learn (asynchronous, the default; the loop waits for the worker
    before each boundary, as a paced loop leaves it the time): 1 % of the first cycle's feedback within 20 cycles, and
    the model's tip body gained mass. Latency: benchmarks/controller_latency.py (not timed here)."""
    pytest.importorskip("mujoco")
    cycles = 20
    with fel.Controller(fel.load_config(ARM, ["learning.model.learn=true"]), seed=0, cycles=cycles) as controller:
        _mujoco_loop(controller, fel.load_config(ARM, MUJOCO_PAYLOAD), cycles, lockstep=True)
        feedback = controller.feedback_per_cycle
        learned = controller._model.learner.models.parameters()[0, :, 0].sum()  # noqa: SLF001 - the model learner's parameters: not exposed
        urdf = controller.experiment.robot.body_parameters()[:, 0].sum()
    below = np.flatnonzero(feedback <= 0.01 * feedback[0])
    assert below.size and below[0] < cycles, feedback / feedback[0]
    assert learned > urdf + 0.1, (learned, urdf)


# ---------------------------------------------------------------------------------------------------- soak

def _soak(cycles: int, clean_cycles: int) -> None:
    """1 % of the samples bad (NaN, inf, wrong shapes), each refused with a FelError; no non-finite torque; the
    feedback of the same loop without bad samples, bit for bit, over its ``clean_cycles`` (asynchronous learning, the
    loop waiting for the worker before each boundary, so that both runs are the same whatever the machine's load),
    which reaches 1 % of its first cycle's feedback."""
    results = []
    for bad_every, n in ((0, clean_cycles), (100, cycles)):
        with fel.Controller(ARM, seed=0, cycles=cycles) as controller:
            torques, refused = _loop(controller, n, bad_every, lockstep=True)
            results.append((controller.feedback_per_cycle, refused, len(torques)))
    (clean, _, _), (soak, refused, calls) = results
    assert refused == calls // 100 and soak.shape == (cycles,) and np.isfinite(soak).all()
    assert np.array_equal(soak[:clean_cycles], clean)
    assert (clean <= 0.01 * clean[0]).any(), clean / clean[0]


def test_soak_30_cycles_with_bad_samples():
    _soak(30, 30)


@pytest.mark.slow
def test_soak_1000_cycles_with_bad_samples():
    _soak(1000, 30)


def test_feedback_of_the_engine_loop_is_unchanged_by_the_guards():
    """The guards (checks, limits, report) leave the synchronous controller's numbers fel run's (the arm's torques
    stay far below its 500 N m limits)."""
    config = fel.load_config(ARM)
    with fel.Controller(config, seed=3, cycles=3, synchronous=True) as controller:
        engine = PinocchioEngine(controller.experiment.robot.model, 1, None, None, config.plant.friction_smoothing)
        q, v = (x[None].copy() for x in controller.initial_state())
        for _ in range(3 * controller.steps_per_cycle + 1):
            tau = controller.command(q[0].copy(), v[0].copy())
            engine.step(q, v, tau[None], controller.dt, config.control.substeps)
        assert all(r.saturated == 0 for r in controller.reports)
        feedback = controller.feedback_per_cycle
    np.testing.assert_allclose(feedback, fel.run(config, seeds=[3], cycles=3).feedback_per_cycle[0], rtol=1e-12, atol=0)
