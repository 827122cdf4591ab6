"""Demonstrations for imitation (paper Sec. II-B): a generated sine or a CSV file, and the period they imply.

A demonstration of joint ``i`` is a time series ``t`` (n,) [s], ``q`` (n,) [rad]. The primitive's period ``T`` [s] is
the config's ``primitive.period`` or, when that is null, estimated by Fourier analysis from the first demonstration
(:func:`fel.imitation.estimate_period`), then rounded to a whole number of control steps.
"""

from __future__ import annotations

import logging

import numpy as np

from fel.config import CsvDemo, ExperimentConfig, JointConfig, SineDemo
from fel.errors import ConfigError
from fel.imitation import estimate_period

log = logging.getLogger(__name__)

DEMO_PERIODS = 4  # periods of a generated (sine) demonstration


def resolve_period(config: ExperimentConfig, rng: np.random.Generator | None = None) -> float:
    """The primitive period [s]: the config's, or estimated by Fourier analysis from the first demonstration;
    rounded to a whole number of control steps."""
    dt = 1.0 / config.control.rate_hz
    period = config.primitive.period
    if period is None:
        demos = [j for j in config.joints if j.init.kind == "imitate"]
        if not demos:
            raise ConfigError(config.source, "primitive.period", "no period given and no demonstration to estimate "
                                                                 "it from", "set 'primitive.period' in seconds")
        t, q = sample_demonstration(demos[0], None, dt, rng or np.random.default_rng(0), config.source)
        try:
            period = estimate_period(q, float(np.mean(np.diff(t))))  # the demonstration's own sampling interval
        except ValueError as exc:
            raise ConfigError(config.source, f"joints.{demos[0].name}.init.imitate",
                              f"cannot estimate the period from this demonstration: {exc}",
                              "give primitive.period, or a demonstration that oscillates") from None
        log.info("estimated period %.6f s from the demonstration of %s", period, demos[0].name)
    steps = period * config.control.rate_hz
    if abs(steps - round(steps)) > 1e-6:
        if config.primitive.period is not None:
            raise ConfigError(config.source, "primitive.period",
                              f"{period} s is not a whole number of control steps at {config.control.rate_hz} Hz "
                              f"({steps:.4f} steps)", "choose period and control.rate_hz with period*rate_hz whole")
        log.info("rounding the estimated period %.6f s to %d control steps", period, round(steps))
    if round(steps) < 8:
        raise ConfigError(config.source, "control.rate_hz", f"only {round(steps)} control steps per period",
                          "raise control.rate_hz to at least 8 steps per period")
    return round(steps) / config.control.rate_hz


def sample_demonstration(joint: JointConfig, period: float | None, dt: float, rng: np.random.Generator,
                         source: str) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) [s] and angles (n,) [rad] of a joint's demonstration."""
    demo = joint.init.demo
    if isinstance(demo, SineDemo):
        demo_period = demo.period or period
        if demo_period is None:
            raise ConfigError(source, f"joints.{joint.name}.init.imitate.sine.period",
                              "the sine demonstration has no period and primitive.period is null",
                              "give the demonstration's period, or primitive.period")
        t = np.arange(int(round(DEMO_PERIODS * demo_period / dt))) * dt
        q = demo.offset + demo.amplitude * np.sin(2.0 * np.pi * t / demo_period + demo.phase)
        return t, q + demo.noise_std * rng.standard_normal(t.shape)
    assert isinstance(demo, CsvDemo)
    table = np.genfromtxt(demo.path, delimiter=",", names=True)
    names = table.dtype.names or ()
    for column in ("t", demo.column):
        if column not in names:
            raise ConfigError(demo.path, f"joints.{joint.name}.init.imitate.csv.column",
                              f"column '{column}' not in the CSV header {list(names)}",
                              "the CSV needs a 't' column [s] and the named joint column [rad]")
    t = np.atleast_1d(np.asarray(table["t"], dtype=float))
    steps = np.diff(t)
    if len(t) < 8 or np.any(steps <= 0) or np.ptp(steps) > 1e-6 * max(1.0, steps.mean()):
        raise ConfigError(demo.path, None, "the demonstration must be at least 8 uniformly spaced samples in time",
                          "resample it at a constant rate")
    return t - t[0], np.atleast_1d(np.asarray(table[demo.column], dtype=float))
