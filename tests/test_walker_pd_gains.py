"""A PD walker's gains on its linearized hybrid walk cycle (fel/walker/pd_gains.py): configs/biped.yaml's own gains
judged stable with their mass margin, gains 100 times softer refused by ``fel check`` naming every angle's kp and kd
and the patch that fixes them (and such a walker falls), and the gains ``--suggest-gains`` prints walk and learn."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

import fel
from fel.check.gains import MASS_MARGIN, required_masses
from fel.cli import main
from fel.config.core import load_config
from fel.experiment.result import STOPPED
from fel.runs.build import build_experiment
from fel.walker.pd_gains import RADIUS_LIMIT, hybrid_cycle

ROOT = Path(__file__).resolve().parents[1]
BIPED = ROOT / "configs" / "biped.yaml"
SOFT = {"stance": (200.0, 15.0), "swing": (30.0, 1.0), "torso": (100.0, 5.0)}  # configs/biped.yaml's kp, kd / 100


def _sets(gains: dict[str, tuple[float, float]]) -> list[str]:
    return [f"joints.{name}.{key}={value:g}" for name, pair in gains.items() for key, value in zip(("kp", "kd"), pair)]


def _patch(out: str) -> dict[str, tuple[float, float]]:
    """The ``joints:`` block ``--suggest-gains`` prints, parsed as YAML."""
    lines = out.splitlines()
    start = lines.index("joints:")
    block = [lines[start]] + [line for line in lines[start + 1:start + 4] if line.startswith("  ")]
    joints = yaml.safe_load("\n".join(block))["joints"]
    return {name: (float(g["kp"]), float(g["kd"])) for name, g in joints.items()}


def test_the_biped_s_own_gains_are_judged_stable(capsys):
    """configs/biped.yaml's gains: monodromy radius 1.2e-4 at the URDF's masses, stable for x0.40 to x10 (the
    search's end), a mass margin of 1.73 beyond x0.7 to x1.3; ``fel check`` passes and prints it."""
    cycle = hybrid_cycle(build_experiment(load_config(BIPED, []), check=False))
    loop = cycle.loop()
    assert loop.stable and loop.radius < 1e-3
    low, high = cycle.mass_range()
    assert low < required_masses()[0] and high > required_masses()[1]
    assert main(["check", str(BIPED)]) == 0
    out = capsys.readouterr().out
    assert "hybrid cycle: the PD's linearized monodromy radius 0.000124" in out
    assert "1.73 beyond x0.7 to x1.3 (holds the 1.2" in out


def test_soft_gains_are_refused_naming_the_gains_and_the_patch(capsys):
    """kp and kd 100 times below the biped's: radius 63 > 1, refused (exit 2) under ``joints`` naming each angle's kp
    and kd and the ``--set`` patch; the patch passes ``fel check``; and the soft walker falls in cycle 2 (measured:
    both seeds' torsos past 90 deg at t = 2.19-2.22 s)."""
    soft = [arg for s in _sets(SOFT) for arg in ("--set", s)]
    assert main(["check", str(BIPED), *soft]) == 2
    captured = capsys.readouterr()
    assert "REFUSED" in captured.out and "unstable at the URDF's masses" in captured.out
    err = captured.err
    assert "joints: the PD stabilizer's gains (stance kp 200 kd 15, swing kp 30 kd 1, torso kp 100 kd 5" in err
    assert "monodromy spectral radius is 63.1" in err
    fix = err.split("fel check --suggest-gains prints: ", 1)[1].split()
    assert fix[::2] == ["--set"] * 6
    assert [s.split("=")[0] for s in fix[1::2]] == [f"joints.{n}.{k}" for n in SOFT for k in ("kp", "kd")]
    assert main(["check", str(BIPED), *soft, *fix]) == 0
    result = fel.run(load_config(BIPED, _sets(SOFT)), seeds=[0, 1], cycles=4)
    assert list(result.status) == ["fell", "fell"]


def test_the_suggested_gains_walk_and_learn(capsys):
    """``--suggest-gains`` on configs/biped.yaml: w = 15.7 rad/s, zeta = 1 (kp 5620, 551, 1060; kd 635, 70.1, 114),
    stable for masses x0.143 to x6.29 (a margin of 4.84, 1.2 asked), radius 0.046 at x1. With them 2 seeds x 10 cycles
    walk (none falls or slips; friction ratio at most 0.71) and learn: the feedback peaks at 14-16 N m in cycle 2 as
    the start ramp brings in the random torso primitive, and is 0.049 N m in cycle 10 (0.3 % of the peak)."""
    assert main(["check", str(BIPED), "--suggest-gains"]) == 0
    out = capsys.readouterr().out
    patch = _patch(out)
    assert set(patch) == {"stance", "swing", "torso"}
    margin = float(out.split(" beyond x0.7 to x1.3, 1.2 asked")[0].rsplit("; ", 1)[1])
    assert margin >= MASS_MARGIN
    cycle = hybrid_cycle(build_experiment(load_config(BIPED, _sets(patch)), check=False))
    kp, kd = np.array([patch[n][0] for n in cycle.names]), np.array([patch[n][1] for n in cycle.names])
    assert cycle.loop(kp, kd).radius <= RADIUS_LIMIT
    result = fel.run(load_config(BIPED, _sets(patch)), seeds=[0, 1], cycles=10)
    assert not set(result.status) & set(STOPPED)
    feedback = result.feedback_per_cycle
    assert np.isfinite(feedback).all()
    assert (feedback[:, -1] < 0.01 * feedback.max(axis=1)).all()


def test_an_lqr_walker_s_gains_are_not_suggested(capsys):
    """The lqr walker's gains come from its Riccati weights: ``--suggest-gains`` refuses (exit 2), saying why."""
    assert main(["check", str(ROOT / "configs" / "biped_hip_only.yaml"), "--suggest-gains"]) == 2
    assert "not this walker: its stabilizer is the lqr" in capsys.readouterr().err
