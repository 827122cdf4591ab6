"""Everything ``fel check`` finds about a fixed-base config at once, and the table it prints even when it refuses.

:mod:`fel.check.validation` stops at the first problem (``fel run`` needs one reason to refuse); this module runs every
check and keeps every finding, so a new robot's config is fixed in one pass rather than one joint per run:

1. roles (:func:`fel.check.roles.role_problems`): unactuated joints, joints without a role;
2. directions (:func:`fel.check.validation.direction_problems`):
   feedback that cannot move, or pushes away from, its target;
3. the coupled checks as ``fel run`` makes them (:func:`fel.check.periodic.check_gains_periodic`: the frozen
   check of :func:`fel.check.validation.check_gains`
   beside the periodic loop over the initial cycle, which decides): the
   refusal, or the warnings (a thin gain margin, frozen windows that are unstable); only once the roles and
   directions are right (a joint without a role is free in the model, and a role pushing the wrong way is unstable
   at any gain: neither says anything about the gains);
4. when the coupled check refuses, every role whose own sampled loop (``m_j yddot = -kp y - kd ydot`` held over
   ``dt``) is unstable too, outside ``kp dt / 2 < kd < 2 m_j / dt``
   (:func:`fel.check.sampled_loop.stable_kd_range`), each named with the fix of lowering ``kp`` and ``kd`` together
   (``fel check --suggest-gains``) beside raising the control rate. (Alone such a role does not refuse: another
   role's damping may stabilize its mode.)

The per-role and coupled numbers of the table come from the same functions whether or not the check refuses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fel.check.periodic import PeriodicLoop, check_gains_periodic, check_latency_size, cycle_motion, periodic_loop
from fel.check.roles import role_problems
from fel.check.sampled_loop import (
    LoopEstimate,
    SampledLoop,
    estimate_loops,
    operating_configurations,
    sampled_loop,
    stable_kd_range,
)
from fel.check.validation import GainReport, direction_problems
from fel.config.core import ExperimentConfig
from fel.control.feedback import FeedbackLaw
from fel.errors import ConfigError
from fel.model.robot import Robot
from fel.primitive.rhythmic import RhythmicPrimitive


@dataclass(frozen=True)
class CheckReport:
    """What ``fel check`` found.

    loops: each role's sampled loop alone at the nominal configuration.
    coupled: all roles together at the checked configurations (nominal and along the initial motion).
    radii: (P,) the coupled loop's spectral radius at each configuration [1].
    refusals: every problem that refuses the config (each a :class:`ConfigError`, one line).
    gain_report: the coupled check's report when it passed (its gain margin), else ``None``.
    units: (n_roles,) ``"rad"`` or ``"m"``: a prismatic role's inertia is in kg and its gains in N/m, N s/m.
    """

    loops: list[LoopEstimate]
    coupled: SampledLoop
    radii: np.ndarray
    refusals: list[ConfigError] = field(default_factory=list)
    gain_report: GainReport | None = None
    units: tuple[str, ...] = ()
    periodic: PeriodicLoop | None = None  # the loop over the whole initial cycle (fel.check.periodic)

    @property
    def refused(self) -> bool:
        return bool(self.refusals)

    def combined(self, source: str | None) -> ConfigError:
        """All refusals as one error (``fel run`` refuses once, naming every problem)."""
        if len(self.refusals) == 1:
            return self.refusals[0]
        keys = [e.key or "config" for e in self.refusals]
        problem = f"{len(self.refusals)} problems: " + "; ".join(f"[{k}] {e.problem}" for k, e in
                                                                  zip(keys, self.refusals))
        fixes = "; ".join(f"[{k}] {e.fix}" for k, e in zip(keys, self.refusals) if e.fix)
        return ConfigError(source, ", ".join(dict.fromkeys(keys)), problem, fixes or None)


def role_units(law: FeedbackLaw, robot: Robot) -> tuple[str, ...]:
    """``"m"`` for a role on a prismatic joint (its coordinate is a length), else ``"rad"``."""
    return tuple("m" if robot.is_prismatic(int(j)) else "rad" for j in law.joints)


def single_loop_problems(config: ExperimentConfig, law: FeedbackLaw, loops: list[LoopEstimate], dt: float
                         ) -> list[ConfigError]:
    """Every role whose own sampled loop (the others free, nominal configuration) is unstable, with its stable kd
    range and the two fixes: lower kp and kd together, or raise the control rate above
    ``max(kd / (2 m), kp / (2 kd))`` [Hz] (the Jury bounds solved for ``1 / dt``)."""
    problems = []
    for j, loop in enumerate(loops):
        if not (np.isfinite(loop.inertia) and loop.inertia > 0) or loop.radius < 1.0:
            continue
        kp, kd = float(law.kp[j]), float(law.kd[j])
        low, high = stable_kd_range(kp, loop.inertia, dt)
        rate = max(kd / (2.0 * loop.inertia), kp / (2.0 * kd) if kd > 0 else np.inf)
        side = "too high" if kd >= high else "too low"
        problems.append(ConfigError(
            config.source, f"joints.{loop.name}.kd",
            f"kd = {kd:g} is {side} for the joint's own sampled loop at control.rate_hz = {1 / dt:g} (effective "
            f"inertia {loop.inertia:.4g}, spectral radius {loop.radius:.4g} >= 1): stable for {low:.3g} < kd < "
            f"{high:.4g}",
            "lower kp and kd together (fel check --suggest-gains prints a patch)"
            + (f", or raise control.rate_hz above {rate:.4g}" if np.isfinite(rate) else "")))
    return problems


def inspect(config: ExperimentConfig, law: FeedbackLaw, robot: Robot, primitive: RhythmicPrimitive,
            theta: np.ndarray, g: np.ndarray) -> CheckReport:
    """Run every check of a fixed-base config and keep every finding (module docstring).

    Args:
        config, law, robot, primitive: as :func:`fel.check.validation.check_gains` takes them.
        theta, g: seed ``run.seed``'s initial weights (n_roles, n_basis) and baselines (n_roles,) [rad].
    """
    check_latency_size(config, law, robot.nv)  # a loop too large to analyse in bounded time: refused first
    dt = 1.0 / config.control.rate_hz
    roles = role_problems(config, robot)
    labels, configurations = operating_configurations(law, primitive, theta, g, robot.nv)
    loops = estimate_loops(law, robot.mass_matrix(configurations[0]), dt)
    directions = direction_problems(config, loops)
    refusals = roles + directions
    coupled = sampled_loop(law, robot, configurations, dt, labels, config.plant.latency_steps)
    report, periodic = None, None
    if not roles and not directions:
        try:
            report, periodic = check_gains_periodic(config, law, robot, primitive, theta, g)
        except ConfigError as exc:
            refusals += single_loop_problems(config, law, loops, dt) + [exc]
    if periodic is None and not directions:
        periodic = periodic_loop(law, robot, *cycle_motion(law, primitive, theta, g, robot.nv), dt)
    return CheckReport(loops=loops, coupled=coupled, radii=coupled.radii(), refusals=refusals, gain_report=report,
                       units=role_units(law, robot), periodic=periodic)
