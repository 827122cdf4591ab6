"""Checks of a fixed-base config against its robot's model, made before anything is simulated.

1. Coverage (:mod:`fel.check.roles`): every movable joint of a fixed-base robot has a role and is actuated.
2. Sampled-loop stability of all PD roles together at the control rate (the coupled check, which decides), with a
   per-role estimate beside it (which explains).

The sampled loop they decide on (each role alone, all roles together, the latency, the gain margin) is
:mod:`fel.check.sampled_loop`.

**Coupled check.** The spectral radius of the sampled closed loop of all roles is computed at the nominal
configuration and at ``MOTION_SAMPLES`` configurations along one cycle of the initial motion. A radius >= 1 at any of
them is refused: the error names the roles whose coordinates move most in the unstable mode (the eigenvector's
``C dq``), the stable range of the most involved role's gain with the others fixed (bisection), and the control rate
at which the loop would be stable.

**Gain margin.** A margin below ``MARGIN_WARNING`` is logged as a warning (``fel check`` and ``fel run`` print it):
the learned motion leaves the initial one, and the model leaves out velocity terms, so a thin margin is not a safe
one.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from fel.check.sampled_loop import (
    LoopEstimate,
    SampledLoop,
    UnstableMode,
    estimate_loops,
    operating_configurations,
    sampled_loop,
    stable_kd_range,
    worst_configuration,
)
from fel.config.core import ExperimentConfig
from fel.control.feedback import FeedbackLaw
from fel.errors import ConfigError
from fel.model.robot import Robot
from fel.primitive.rhythmic import RhythmicPrimitive

log = logging.getLogger(__name__)

MARGIN_WARNING = 1.5  # a gain margin below this is warned about [1]


# ---------------------------------------------------------------------------------------------------------- the check


@dataclass(frozen=True)
class GainReport:
    """What the gain check found: the per-role estimates and the coupled sampled loop.

    loops: per-role estimates at the nominal configuration (:class:`LoopEstimate`).
    coupled: the sampled loop of all roles at the checked configurations.
    radius: its spectral radius, the largest over the configurations [1]; ``where``: that configuration's label.
    gain_margin: the factor all gains may grow by before it is unstable (:mod:`fel.check.sampled_loop`) [1].
    latency: the latency L [control steps] the loop was analysed with (``plant.latency_steps``).
    """

    loops: list[LoopEstimate]
    coupled: SampledLoop
    radius: float
    where: str
    gain_margin: float
    latency: int = 0


def _involved(mode: UnstableMode, share: float = 0.3) -> list[int]:
    """The roles whose coordinates move at least ``share`` as much as the most moved one, most moved first."""
    order = np.argsort(-mode.participation)
    return [int(j) for j in order if mode.participation[j] >= share]


def _drivers(mode: UnstableMode) -> list[int]:
    """The roles whose kd raises the mode's radius, the strongest first."""
    order = np.argsort(-mode.sensitivity)
    return [int(j) for j in order if mode.sensitivity[j] > 0]


def _describe(law: FeedbackLaw, mode: UnstableMode) -> str:
    moved = ", ".join(f"'{law.names[j]}' ({mode.participation[j]:.2f})" for j in _involved(mode))
    return f"a mode that moves {moved} (|C dq| of its eigenvector)"


def check_gains(config: ExperimentConfig, law: FeedbackLaw, robot: Robot, primitive: RhythmicPrimitive,
                theta: np.ndarray, g: np.ndarray) -> GainReport:
    """Refuse PD gains whose sampled closed loop is unstable at ``control.rate_hz`` (module docstring); warn when
    the gain margin is below ``MARGIN_WARNING``; return what was found.

    Args:
        config: The experiment (gains, control rate, source file for messages).
        law: Its feedback law.
        robot: The robot (mass matrix and gravity stiffness at each configuration).
        primitive, theta, g: The primitives and the initial weights (n_roles, n_basis) and baselines (n_roles,)
            [rad] of seed ``run.seed``, whose motion the check samples.
    """
    rate = config.control.rate_hz
    dt = 1.0 / rate
    labels, configurations = operating_configurations(law, primitive, theta, g, robot.nv)
    loops = estimate_loops(law, robot.mass_matrix(configurations[0]), dt)
    _check_directions(config, loops)
    latency = config.plant.latency_steps
    coupled = sampled_loop(law, robot, configurations, dt, labels, latency)
    radii = coupled.radii()
    worst = worst_configuration(radii)
    if radii[worst] >= 1.0:
        raise _unstable(config, coupled, loops)
    margin = coupled.gain_margin()
    report = GainReport(loops=loops, coupled=coupled, radius=float(radii[worst]), where=labels[worst],
                        gain_margin=margin, latency=latency)
    if margin < MARGIN_WARNING:
        edge = coupled.mode(margin * law.kp, margin * law.kd)
        drivers = _drivers(edge) or _involved(edge)
        log.warning("%s: the sampled loop of the PD gains at control.rate_hz = %g%s has a gain margin of only %.3g "
                    "(warned below %g): every kp and kd %.3g times larger makes it unstable at %s, in %s. The motion "
                    "may differ from the one checked; consider lowering joints.%s.kd (the kd that drives that mode "
                    "most) or raising control.rate_hz", config.source, rate, _latency_text(latency), margin,
                    MARGIN_WARNING, margin,
                    labels[edge.point], _describe(law, edge), law.names[drivers[0]])
    return report


def _latency_text(latency: int) -> str:
    """How a message says which latency the loop was analysed with."""
    if not latency:
        return ""
    return f" with a latency of {latency} control step{'s' if latency > 1 else ''} (plant.latency_steps)"


def _check_directions(config: ExperimentConfig, loops: list[LoopEstimate]) -> None:
    """A role whose feedback cannot move its coordinate, or moves it away from the target, is a config error
    whatever the gains (the first of :func:`direction_problems`)."""
    problems = direction_problems(config, loops)
    if problems:
        raise problems[0]


def direction_problems(config: ExperimentConfig, loops: list[LoopEstimate]) -> list[ConfigError]:
    """Every role whose feedback cannot move its coordinate (NaN inertia) or pushes it away from its target
    (negative inertia)."""
    problems = []
    for loop in loops:
        key = f"joints.{loop.name}"
        if not np.isfinite(loop.inertia):
            problems.append(ConfigError(config.source, f"{key}.target",
                                        f"the feedback of '{loop.name}' cannot move its coordinate: the controlled "
                                        "angle does not depend on this joint",
                                        "stabilize a frame (link) that this joint moves"))
        elif loop.inertia < 0:
            problems.append(ConfigError(config.source, f"{key}.target",
                                        f"the feedback of '{loop.name}' pushes its coordinate away from the target: "
                                        "turning the joint positive makes the controlled angle smaller (about the "
                                        "given axis)",
                                        "reverse target.axis and negate target.angle (the world angle measured "
                                        "about the opposite axis)"))
    return problems


def _unstable(config: ExperimentConfig, coupled: SampledLoop, loops: list[LoopEstimate]) -> ConfigError:
    """The refusal of an unstable sampled loop: where, which roles, and the nearest stable gain or rate."""
    law, rate = coupled.law, config.control.rate_hz
    mode = coupled.mode()
    where = (f"the sampled closed loop of the PD roles is unstable at control.rate_hz = {rate:g}"
             f"{_latency_text(coupled.latency)}: spectral radius "
             f"{mode.radius:.4g} >= 1 at {coupled.labels[mode.point]}, in {_describe(law, mode)}")
    fixes, key, problem = [], None, None
    candidates = list(dict.fromkeys(_drivers(mode) + _involved(mode)))
    for gain in ("kd", "kp"):  # the kd of the role that drives the mode, else of any role it moves; then a kp
        for j in candidates:
            interval = coupled.gain_interval(j, gain)
            if interval is None:
                continue
            low, high = interval
            value = float((law.kd if gain == "kd" else law.kp)[j])
            key = f"joints.{law.names[j]}.{gain}"
            if value >= high:
                problem = f"{gain} = {value:g} is too high: {where}"
                fixes.append(f"lower {key} below {high:.3g} (e.g. {0.5 * high:.3g})")
            else:
                problem = f"{gain} = {value:g} is too low: {where}"
                fixes.append(f"raise {key} above {low:.3g}" + (f" (and below {high:.3g})" if np.isfinite(high)
                                                                 else ""))
            problem += f"; with the other gains fixed it is stable for {low:.3g} < {gain} < {high:.4g}"
            if gain == "kd":
                low_1, high_1 = stable_kd_range(float(law.kp[j]), loops[j].inertia, coupled.dt)
                problem += (f" (the single-joint estimate at the nominal configuration"
                            f"{', without latency' if coupled.latency else ''}: {low_1:.3g} < kd < {high_1:.4g})")
            break
        if key is not None:
            break
    fixes.append("lower the kp and kd of these roles together (fel check --suggest-gains prints a patch)")
    needed = coupled.rate_needed(rate)
    if needed is not None:
        comfortable = coupled.rate_needed(needed, margin=MARGIN_WARNING)
        fixes.append(f"raise control.rate_hz above {needed:.4g}" + (
            f" ({comfortable:.4g} or more for a gain margin of {MARGIN_WARNING:g})" if comfortable is not None else ""))
    if key is None:
        key = f"joints.{law.names[candidates[0]]}"
        problem = f"{where}; no single gain of these joints makes it stable"
    return ConfigError(config.source, key, problem, ", or ".join(fixes))
