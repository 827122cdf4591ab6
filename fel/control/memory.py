"""The memory a run will take, estimated from its config before anything is allocated (:func:`check_memory`).

The estimate counts the arrays that grow with the run's sizes: control steps per cycle ``N = period * rate_hz``,
velocity coordinates ``nv``, basis functions ``B``, seeds ``S``, cycles and saved cycles. It is an upper bound of
the right order, not a measurement; a run over the limit is refused with the figure, before the robot is built.
The limit is half the machine's memory, or ``FEL_MAX_MEMORY_GB`` [GiB] when set.
"""

from __future__ import annotations

import os

from fel.config.core import ExperimentConfig
from fel.config.joints import SineDemo
from fel.errors import ConfigError

GIB = 1024 ** 3
DEMO_PERIODS = 4  # a sine demonstration is sampled over this many periods (fel.primitive.demonstration.DEMO_PERIODS)


def memory_limit() -> tuple[float, str]:
    """The limit [bytes] and where it comes from."""
    text = os.environ.get("FEL_MAX_MEMORY_GB")
    if text:
        try:
            return float(text) * GIB, "FEL_MAX_MEMORY_GB"
        except ValueError:
            pass
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 * GIB
    return total / 2, "half of this machine's memory; set FEL_MAX_MEMORY_GB to change it"


def _steps(config: ExperimentConfig) -> tuple[float, float]:
    """Control steps per cycle and samples of the demonstration (an estimated period: the demonstration's)."""
    rate = config.control.rate_hz
    period = config.primitive.period
    demo_samples = 0.0
    for joint in config.joints:
        demo = joint.init.demo
        if isinstance(demo, SineDemo):
            demo_period = demo.period or period
            if demo_period is not None:
                demo_samples = max(demo_samples, DEMO_PERIODS * demo_period * rate)
    if period is None:
        demo_period = demo_samples / DEMO_PERIODS / rate if demo_samples else 0.0
        period = demo_period
    return period * rate, demo_samples


def estimate_bytes(config: ExperimentConfig, seeds: int, cycles: int) -> tuple[float, str]:
    """Bytes a run of ``seeds`` x ``cycles`` needs, and its largest term in words (the terms count float64s)."""
    n, demo = _steps(config)
    nv = len(config.joints) + (3 if config.walker is not None else 0)
    basis = config.primitive.n_basis
    learn = sum(j.learn for j in config.joints) * basis
    saved = len(config.run.save_cycles)
    terms = {
        "the per-step logs of every seed": 40.0 * seeds * n * nv,
        "the saved cycles": 16.0 * seeds * saved * n * nv,
        "the basis functions": 8.0 * n * basis,
        "the demonstration": 4.0 * demo,
        "the per-cycle records": 6.0 * seeds * cycles,
    }
    learning = config.learning
    if learning.method == "ilc" and learning.ilc.model == "lifted":
        terms["the lifted ILC model (N nv x N nv per seed)"] = 6.0 * seeds * (n * nv) ** 2
    elif learning.method == "fel":
        terms["the closed loop's sensitivity to the weights"] = seeds * n * (4.0 * nv * max(learn, 1) + 8.0 * nv ** 2)
        terms["the learning rule's curvature (weights x weights per seed)"] = 3.0 * seeds * max(learn, 1) ** 2
    total = 8.0 * sum(terms.values())  # float64
    largest = max(terms, key=lambda k: terms[k])
    return total, largest


def check_memory(config: ExperimentConfig, seeds: int | None = None, cycles: int | None = None) -> None:
    """Refuse (ConfigError, exit 2) a run whose estimated memory is over the limit, with both figures."""
    seeds = seeds or config.run.seeds
    cycles = cycles or config.run.cycles
    need, largest = estimate_bytes(config, seeds, cycles)
    limit, origin = memory_limit()
    if need > limit:
        n, _ = _steps(config)
        raise ConfigError(config.source, None,
                          f"this run would need about {need / GIB:,.1f} GiB of memory, more than the limit of "
                          f"{limit / GIB:,.1f} GiB ({origin}); most of it for {largest} ({n:,.0f} control steps "
                          f"per cycle, {config.primitive.n_basis} basis functions, {seeds} seeds, {cycles} cycles)",
                          "lower primitive.period, control.rate_hz, primitive.n_basis, the seeds or the cycles")
