"""fel.Controller as a Hypothesis state machine (issue 29, item 7): good and bad samples, time stamps, close, a second
with block, a new controller, calls from a second thread, in any order. The invariants: a good sample gives a finite
torque and advances the step count by one; a bad sample raises MeasurementError and changes nothing (the step count,
the weights); a closed controller or another thread raises ControllerError at once.

Examples: 4 in the default run (about 6 s), 8 times as many with ``FEL_FUZZ_PROFILE=ci`` (as tests/test_fuzz.py).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

import fel

ROOT = Path(__file__).resolve().parents[1]
SCALE = {"default": 1, "ci": 8}.get(os.environ.get("FEL_FUZZ_PROFILE", "default"), 1)
CONFIG = fel.load_config(ROOT / "configs" / "arm.yaml", ["primitive.period=0.3", "primitive.n_basis=6"])

BAD = st.sampled_from([
    (np.array([np.nan, 0.0]), np.zeros(2)), (np.zeros(2), np.array([np.inf, 0.0])), (np.zeros(3), np.zeros(2)),
    (np.zeros((1, 2)), np.zeros(2)), ("q", np.zeros(2)), (None, None), ([0.0, object()], np.zeros(2)),
])


class ControllerMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.controllers: list[fel.Controller] = []
        self.new(synchronous=True)

    def new(self, synchronous: bool) -> None:
        self.controller = fel.Controller(CONFIG, seed=0, cycles=3, synchronous=synchronous)
        self.controllers.append(self.controller)
        self.steps, self.closed, self.t, self.stamp = 0, False, 0.0, None
        self.q, self.v = self.controller.initial_state()

    def _position(self) -> int:
        return self.controller.cycle * self.controller.steps_per_cycle + self.controller._k  # noqa: SLF001 - the step within the cycle: not exposed

    @rule(synchronous=st.booleans())
    def build_a_new_controller(self, synchronous):
        self.controller.close()
        self.new(synchronous)

    @precondition(lambda self: not self.closed)
    @rule(noise=st.floats(-0.05, 0.05), stamped=st.booleans())
    def good_sample(self, noise, stamped):
        self.t += self.controller.dt
        tau = self.controller.command(self.q + noise, self.v - noise, self.t if stamped else None)
        self.stamp = self.t if stamped else self.stamp
        assert tau.shape == (2,) and np.isfinite(tau).all()
        self.steps += 1

    @rule(bad=BAD)
    def bad_sample(self, bad):
        before, theta = self._position(), self.controller.theta
        error = fel.ControllerError if self.closed else fel.MeasurementError
        with pytest.raises(error):
            self.controller.command(*bad)
        assert self._position() == before and np.array_equal(self.controller.theta, theta)

    @precondition(lambda self: not self.closed and self.stamp is not None)
    @rule()
    def stale_time_stamp(self):
        before = self._position()
        with pytest.raises(fel.MeasurementError, match="does not advance"):
            self.controller.command(self.q, self.v, self.stamp)
        assert self._position() == before

    @rule()
    def close(self):
        self.controller.close()
        self.closed = True

    @precondition(lambda self: self.closed)
    @rule()
    def use_or_reenter_after_close(self):
        with pytest.raises(fel.ControllerError, match="closed"):
            self.controller.command(self.q, self.v)
        with pytest.raises(fel.ControllerError, match="closed"), self.controller:
            pass

    @precondition(lambda self: self.steps > 0)
    @rule()
    def call_from_a_second_thread(self):
        before, errors = self._position(), []

        def other():
            try:
                self.controller.command(self.q, self.v)
            except fel.FelError as exc:
                errors.append(exc)

        thread = threading.Thread(target=other)
        thread.start()
        thread.join()
        assert len(errors) == 1 and isinstance(errors[0], fel.ControllerError)
        assert self._position() == before

    @invariant()
    def steps_count_the_good_samples(self):
        assert self._position() == self.steps

    def teardown(self):
        for controller in self.controllers:
            controller.close()


ControllerMachine.TestCase.settings = settings(max_examples=4 * SCALE, stateful_step_count=30, deadline=None,
                                               derandomize=True, database=None,
                                               suppress_health_check=[HealthCheck.too_slow])
test_controller_state_machine = ControllerMachine.TestCase
