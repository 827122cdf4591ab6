"""Demonstrations for imitation (paper Sec. II-B): a generated sine or a CSV file, and the period they imply.

A demonstration of joint ``i`` is a time series ``t`` (n,) [s], ``q`` (n,) [rad]. The primitive's period ``T`` [s] is
the config's ``primitive.period`` or, when that is null, estimated by Fourier analysis from the first demonstration
(:func:`fel.primitive.imitation.estimate_period`), then rounded to a whole number of control steps.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from pathlib import Path

import numpy as np

from fel.config.core import ExperimentConfig
from fel.config.joints import CsvDemo, JointConfig, SineDemo
from fel.errors import ConfigError
from fel.primitive.imitation import estimate_period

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
    t, q = read_csv_columns(demo.path, demo.column, f"joints.{joint.name}.init.imitate.csv.column")
    steps = np.diff(t)
    if len(t) < 8 or np.any(steps <= 0) or np.ptp(steps) > 1e-6 * max(1.0, steps.mean()):
        raise ConfigError(demo.path, None, "the demonstration must be at least 8 uniformly spaced samples in time",
                          "resample it at a constant rate")
    return t - t[0], q


def read_csv_columns(path: str, column: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``t`` and ``column`` columns of a demonstration CSV, every cell checked: a file that is empty, binary or
    not UTF-8, a row with a different number of cells, a cell that is not a finite number is an error naming the
    file, the row (1 = the header) and the column."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(path, key, f"cannot read the demonstration: {exc.strerror or exc}") from None
    if b"\0" in raw:
        raise ConfigError(path, None, "the demonstration is a binary file, not a CSV (it holds NUL bytes)",
                          "give a text CSV with a header line, e.g. 't,elbow'")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(path, None, f"the demonstration is not UTF-8 text (byte {exc.start})",
                          "save the CSV as UTF-8") from None
    rows = [(number, row) for number, row in enumerate(csv.reader(io.StringIO(text)), start=1)
            if any(cell.strip() for cell in row)]
    if not rows:
        raise ConfigError(path, None, "the demonstration CSV is empty", "give a header line 't,<column>' and rows")
    header = [cell.strip() for cell in rows[0][1]]
    for name in ("t", column):
        if name not in header:
            raise ConfigError(path, key, f"column '{name}' not in the CSV header {header}",
                              "the CSV needs a 't' column [s] and the named joint column [rad]")
    wanted = {name: header.index(name) for name in ("t", column)}
    values: dict[str, list[float]] = {name: [] for name in wanted}
    for number, row in rows[1:]:
        if len(row) != len(header):
            raise ConfigError(path, None, f"row {number} has {len(row)} cells, the header {len(header)}",
                              "give every row one cell per header column")
        for name, index in wanted.items():
            cell = row[index].strip()
            try:
                value = float(cell)
            except ValueError:
                value = None
            if value is None or not math.isfinite(value):
                raise ConfigError(path, None, f"row {number}, column '{name}': {cell!r} is not a finite number",
                                  "give every cell of 't' and the joint column as a finite number")
            values[name].append(value)
    return np.array(values["t"]), np.array(values[column])
