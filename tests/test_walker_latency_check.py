"""A torque latency the walker's LQR cannot take is refused, naming ``plant.latency_steps`` (as the arms' gain check
refuses one their loop cannot take): the delayed loop's monodromy (fel/walker/lqr.py ``delayed_monodromy``) against
the delayed loop stepped by hand, and the refusal of the hip-only walker at 4 steps (measured radius 1.46; 3 steps:
0.176)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import fel
from fel.cli import main
from fel.runs.build import build_experiment
from fel.walker.lqr import delayed_monodromy, monodromy

PRODUCT_RTOL = 1e-12  # products of ~10 matrices of order 1, summed in the same order: round-off only


@pytest.mark.parametrize("latency", [1, 2, 3])
def test_the_delayed_monodromy_is_the_delayed_loop_stepped(latency):
    """From a random state and torque history, the monodromy times it is the state after a cycle of
    ``x_{k+1} = A_k x_k + B_k u_{k-L}``, ``u_k = -K_k x_k`` stepped one step at a time."""
    rng = np.random.default_rng(latency)
    steps, n, m = 7, 4, 2
    transition, inputs, gains = rng.normal(size=(steps, n, n)), rng.normal(size=(steps, n, m)), rng.normal(
        size=(steps, m, n))
    x = rng.normal(size=n)
    history = [rng.normal(size=m) for _ in range(latency)]  # u_{k-1}, ..., u_{k-L}
    z0 = np.concatenate([x, *history])
    for k in range(steps):
        applied = history[-1]
        history = [-gains[k] @ x] + history[:-1]
        x = transition[k] @ x + inputs[k] @ applied
    expected = np.concatenate([x, *history])
    got = delayed_monodromy(transition, inputs, gains, latency) @ z0
    np.testing.assert_allclose(got, expected, rtol=PRODUCT_RTOL, atol=PRODUCT_RTOL * np.abs(expected).max())
    np.testing.assert_array_equal(delayed_monodromy(transition, inputs, gains, 0), monodromy(transition, inputs, gains))


def test_a_latency_the_lqr_cannot_take_is_refused(root, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(root)
    config = "configs/biped_hip_only.yaml"
    build_experiment(fel.load_config(config, ["plant.latency_steps=3"]))  # radius 0.176: built
    assert main(["run", config, "--seeds", "1", "--cycles", "2", "--no-progress", "--set", "plant.latency_steps=4",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"plant\.latency_steps: with 4 control step\(s\) of torque latency .* radius 1\.46", err), err
    assert list(tmp_path.iterdir()) == []
