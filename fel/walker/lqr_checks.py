"""The lqr stabilizer's build, refused as the user's problem: the orbit search and the Riccati recursion failing, and a
hybrid cycle the LQR leaves unstable, each a ConfigError naming the key and a fix (``fel check``, ``fel run``).

The zero-dynamics orbit (:func:`fel.walker.orbit.zero_dynamics_orbit`) is a Newton search on the torso's return map;
it fails when the leg gait admits no periodic torso motion near the search's start (the torso falls over in the zero
dynamics, or the gait's steps do not repeat), and raises WalkerModelError. The periodic LQR's closed loop over one walk
cycle, ``Psi = prod_k (A_k - B_k K_k)`` through both impacts (:class:`fel.walker.lqr.PeriodicLQR`), must contract a
deviation from the orbit: a closed-loop monodromy spectral radius ``rho >= 1`` means every seed drifts off it (with
``q``'s weights zero on an unstable mode, ``K`` leaves that mode as the open loop has it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fel.errors import ConfigError, WalkerModelError
from fel.walker.lqr import PeriodicLQR
from fel.walker.orbit import Orbit

__all__ = ["check_latency", "checked_lqr", "found_orbit"]

GAIT_FIX = ("check the leg gait (the legs' joints init, e.g. their imitate CSV): its steps must repeat, the swing foot "
            "clear the ground and land at each step's end, and a torso that falls over under the gait has no orbit; "
            "slower or shorter steps (primitive.period, the CSV's amplitudes) bring the gait nearer one that has, or "
            "use 'stabilizer: {kind: pd}'")


def found_orbit(source: Any, search: Callable[[], Orbit]) -> Orbit:
    """``search()``'s orbit, or a ConfigError naming ``walker.stabilizer`` when the search fails."""
    try:
        with np.errstate(all="ignore"):  # a shot that diverges is the search's to judge (it checks for NaN/inf)
            return search()
    except (WalkerModelError, np.linalg.LinAlgError) as exc:  # no convergence; a singular Newton step
        raise ConfigError(source, "walker.stabilizer", f"the lqr stabilizer needs the zero-dynamics orbit of the "
                          f"leg gait, and its search failed: {exc}", GAIT_FIX) from exc


def checked_lqr(source: Any, build: Callable[[], PeriodicLQR]) -> PeriodicLQR:
    """``build()``'s LQR, refused (ConfigError naming ``walker.stabilizer.q``) when its Riccati recursion does not
    converge or its closed-loop monodromy radius is at least 1."""
    fix = ("raise the weights of walker.stabilizer.q (every angle and rate > 0, e.g. 'q: [1e4, 1e4, 1e3, 10, 10, "
           "10]' for three angles) or lower walker.stabilizer.r")
    try:
        lqr = build()
    except WalkerModelError as exc:
        raise ConfigError(source, "walker.stabilizer.q", f"the periodic LQR could not be computed: {exc}",
                          fix) from exc
    if not lqr.spectral_radius < 1.0:
        raise ConfigError(source, "walker.stabilizer.q", f"the periodic LQR leaves the hybrid walk cycle unstable: "
                          f"closed-loop monodromy spectral radius {lqr.spectral_radius:.4g} >= 1 (open loop "
                          f"{lqr.open_loop_radius:.4g}), so every seed would drift off the orbit", fix)
    return lqr


def check_latency(source: Any, lqr: PeriodicLQR, latency: int, rate_hz: float) -> float:
    """The delayed closed loop's monodromy radius (:func:`fel.walker.lqr.delayed_monodromy`) under ``latency``
    control steps of torque latency (``plant.latency_steps``); a ConfigError naming that key when it is at least 1
    (the LQR was designed for the undelayed plant: as the arms' gain check refuses a latency its loop cannot take).
    A stable delayed loop may still fail at the legs' switches, where the old stance's torque acts on the new one
    (docs/robustness.md)."""
    radius = lqr.delayed_radius(latency)
    if latency and not radius < 1.0:
        raise ConfigError(source, "plant.latency_steps", f"with {latency} control step(s) of torque latency "
                          f"({1e3 * latency / rate_hz:.3g} ms) the periodic LQR leaves the hybrid walk cycle unstable: "
                          f"delayed closed-loop monodromy spectral radius {radius:.4g} >= 1 (undelayed "
                          f"{lqr.spectral_radius:.4g})", "lower plant.latency_steps (or, for a robot whose delay is "
                          "fixed in time, raise control.rate_hz and the steps with it)")
    return radius
