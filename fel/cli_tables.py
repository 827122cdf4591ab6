"""What the ``fel`` command line prints to stdout: the joints of a config, ``fel check``'s table of the sampled PD
loops and gain margin, ``fel run``'s table of the seeds (from the summary.json it wrote)."""

from __future__ import annotations

import numpy as np

from fel.config.core import ExperimentConfig


def joint_list(config: ExperimentConfig) -> str:
    return f"{len(config.joints)} joints: " + ", ".join(f"{j.name} {j.role}{' learn' if j.learn else ''}"
                                                        for j in config.joints)


def print_gain_report(report, config: ExperimentConfig) -> None:
    """Each role's sampled PD loop alone at the nominal configuration, and all roles together
    (fel.check.sampled_loop)."""
    from fel.check.sampled_loop import stable_kd_range
    from fel.check.validation import MARGIN_WARNING

    dt = 1.0 / config.control.rate_hz
    coupled = report.coupled
    print(f"sampled PD loops at {config.control.rate_hz:g} Hz: each role alone (nominal configuration) and all "
          f"roles together ({len(coupled.labels)} configurations: nominal and along the initial motion of seed "
          f"{config.run.seed})")
    print(f"  {'joint':<22} {'inertia':>10} {'unit':>6} {'kp':>9} {'kd':>9} {'stable kd range':>21} {'radius':>7}"
          f" {'coupled kd range':>21} {'kd margin':>9}")
    for j, (joint, loop) in enumerate(zip(config.joints, report.loops)):
        low, high = stable_kd_range(joint.kp, loop.inertia, dt)
        interval = coupled.gain_interval(j, "kd")
        together = "-" if interval is None else f"({interval[0]:.3g}, {interval[1]:.4g})"
        margin = "-" if interval is None or joint.kd == 0 else f"{interval[1] / joint.kd:.3g}"
        unit = "kg" if report.units[j] == "m" else "kg m^2"
        print(f"  {joint.name:<22} {loop.inertia:>10.4g} {unit:>6} {joint.kp:>9g} {joint.kd:>9g} "
              f"{f'({low:.3g}, {high:.4g})':>21} {loop.radius:>7.3f} {together:>21} {margin:>9}")
    print("  (inertia: kg m^2 for a revolute role, gains in N m/rad and N m s/rad; kg for a prismatic one, gains in "
          "N/m and N s/m; coupled kd range: each kd with the other gains fixed, at every configuration; kd margin: "
          "its upper end / kd)")
    worst = int(np.argmax(report.radii))
    gain = report.gain_report
    latency = config.plant.latency_steps
    if latency:
        print(f"  (assumed a latency of {latency} control step(s) (plant.latency_steps): the torque computed from step "
              f"k's measurement acts over step k + {latency}; the coupled columns and the frozen line below are of "
              "that delayed loop, the per-role columns and the periodic line without it)")
    if report.periodic is not None:
        p = report.periodic
        print(f"over the whole initial cycle (linearized, velocity terms included; this decides): monodromy spectral "
              f"radius {p.radius:.4g} over {p.steps} steps ({p.per_step:.4f} per step), a deviation grows at most "
              f"{p.amplification:.3g} times (refused above 1e3): " + ("stable" if p.stable else "UNSTABLE"))
    if gain is None:
        verdict = "UNSTABLE" if report.radii[worst] >= 1 else "not checked further (fix the roles first)"
        print(f"all roles together: spectral radius {report.radii[worst]:.4f} (the largest, at "
              f"{coupled.labels[worst]}); {verdict}")
        return
    if not np.isfinite(gain.gain_margin):
        print(f"all roles together, frozen: spectral radius {gain.radius:.4f} (the largest, at {gain.where}): "
              "unstable there, but the periodic loop is stable (see the warning)")
        return
    low_margin = " (LOW: see the warning)" if gain.gain_margin < MARGIN_WARNING else ""
    print(f"all roles together: spectral radius {gain.radius:.4f} (the largest, at {gain.where}); "
          f"gain margin {gain.gain_margin:.3g}{low_margin}: every kp and kd may grow {gain.gain_margin:.3g} "
          f"times before the loop is unstable (warned below {MARGIN_WARNING:g})")
    print_mass_range(coupled)


def print_mass_range(coupled) -> None:
    """The frozen loop's mass range (:meth:`fel.check.sampled_loop.SampledLoop.mass_range`) beside the one
    ``--suggest-gains`` asks for (:mod:`fel.check.gains`)."""
    from fel.check.gains import MASS_MARGIN, MASS_RANGE, mass_margin

    low, high = coupled.mass_range()
    margin = mass_margin((low, high))
    asked = f"x{MASS_RANGE[0]:g} to x{MASS_RANGE[1]:g}"
    flag = (f"{margin:.3g} beyond {asked}; --suggest-gains asks {MASS_MARGIN:g}" if margin >= 1 else
            f"LOW: it does not hold {asked}; fel check --suggest-gains sizes gains that do, with a margin of "
            f"{MASS_MARGIN:g}")
    print(f"mass margin: stable for masses x{low:.3g} to x{high:.3g} of the URDF's (every link's mass and inertia "
          f"together; {flag})")


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(summary: dict, config: ExperimentConfig) -> None:
    mass = summary.get("largest_mass_change_kg")  # learning.model: the largest change of a body's mass
    print(f"{'seed':>6} {'first [N m]':>12} {'last10 [N m]':>13} {'last10/first':>13} {'forward err [rad]':>18}"
          + ("" if mass is None else f" {'mass change [kg]':>17}") + "  status")
    for i, seed in enumerate(summary["seeds"]):
        status = _status_text(summary, i)
        print(f"{seed:>6} {_fmt(summary['first_cycle_feedback'][i], '12.3f')} "
              f"{_fmt(summary['last10_feedback'][i], '13.4g')} {_fmt(summary['reduction'][i], '13.3g')} "
              f"{_fmt(summary['target_error_rad'][i], '18.3g')}"
              + ("" if mass is None else f" {_fmt(mass[i], '+17.3f')}") + f"  {status}")
    ramp = (summary.get("walker") or {}).get("start_ramp_cycles") or 0
    if ramp > 1:
        print(f"last10/first: against the largest feedback of the first {ramp} cycles (walker.start_ramp brings the "
              "start's error in over them)")
    ratios = [r for r in summary["reduction"] if r is not None]
    if ratios:
        print(f"last10/first over seeds: median {np.median(ratios):.3g}, worst {max(ratios):.3g}")
    for seed, status, reason in zip(summary["seeds"], summary["status"], summary["status_reason"]):
        if status != "ok":
            print(f"seed {seed} {status}: {reason}")


def _status_text(summary: dict, i: int) -> str:
    """Seed ``i``'s status for the table (:func:`fel.experiment.result.status_label`: a stalled seed's level, a
    stopped seed's cycle), with a walker's contact failure's time, and that no cycle completed for a seed stopped in
    cycle 0."""
    from fel.experiment.result import STOPPED, status_label

    status, cycle = summary["status"][i], summary["diverged_cycle"][i]
    text = status_label(status, summary["reduction"][i], cycle)
    time = (summary.get("contact_failure_time_s") or [None] * (i + 1))[i]
    if status in STOPPED and time is not None:
        text += f" at t = {time:.3f} s"
    if status in STOPPED and cycle == 0:
        text += ", no cycle completed"
    return text
