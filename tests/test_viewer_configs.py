"""Every shipped config makes a run folder that the viewer opens: `fel run` writes viewer.html, `fel view --html` too.

Real (tiny) runs through the CLI, in process: one seed, as few cycles as the config allows. New configs in configs/
are picked up by the glob. The run folders' figures are placeholder files (tests/support/fuzz_sweeps.py): nothing here
looks at them, and tests/test_configs.py draws the real ones for every config.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fel.cli import main
from fel.config.core import load_config
from fel.viewer import ROOT, RobotScene, load_run
from tests.support.fuzz_sweeps import placeholder_figures

CONFIGS = sorted((Path(__file__).resolve().parent.parent / "configs").glob("*.yaml"))


@pytest.fixture(scope="module", autouse=True)
def _placeholder_figures():
    with placeholder_figures():
        yield


def _fewest_cycles(config: Path) -> int:
    """At least 2 (first and last differ), one past the cycles that learning skips and past every saved index."""
    loaded = load_config(str(config))
    saved = [int(c) for c in loaded.run.save_cycles if c not in ("first", "last")]
    return max(2, loaded.learning.skip_cycles + 1, *(c + 1 for c in saved))


def _check_page(html_path: Path, run_dir: Path, scene_commands) -> None:
    """A self-contained page holding the run's robot (every URDF visual, solid and ghost) and its animation."""
    html = html_path.read_text()
    assert "http://" not in html.replace("http://www.w3.org", "") and "https://" not in html  # nothing to fetch
    assert "<script src=" not in html
    commands = scene_commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    run = load_run(run_dir)
    robot = RobotScene(run.urdf, run.package_dirs, run.root_joint)
    assert robot.geometry_names, f"{run.urdf} has no visuals to check"
    for name in ("actual", "desired"):
        assert {f"{ROOT}/{name}/{g}" for g in robot.geometry_names} <= objects, f"{name} robot missing"
    if run.is_walker:
        assert {f"{ROOT}/floor/slab", f"{ROOT}/stance_foot"} <= objects
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    n_samples = run.t.shape[2] * len({int(run.cycles[0].min()), int(run.cycles[0].max())})  # first and last cycle
    for item in animations[0]["animations"]:
        for track in item["clip"]["tracks"]:
            assert len(track["keys"]) == n_samples


# RABBIT's orbit search and the Panda's 1 kHz run make theirs the two longest (10-13 s each): in the slow run only; the
# default run's walkers in the viewer are biped and biped_hip_only.
SLOW_IN_THE_VIEWER = {"rabbit", "panda"}


@pytest.mark.parametrize("config", [pytest.param(p, marks=pytest.mark.slow) if p.stem in SLOW_IN_THE_VIEWER else p
                                    for p in CONFIGS], ids=lambda path: path.stem)
def test_a_run_of_each_config_opens_in_the_viewer(config, tmp_path, capsys, scene_commands):
    run_dir = tmp_path / "run"
    cycles = _fewest_cycles(config)
    code = main(["run", str(config), "--seeds", "1", "--cycles", str(cycles), "--out", str(run_dir), "--no-progress"])
    err = capsys.readouterr().err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert code == (1 if any(summary["diverged"]) else 0), err  # 1: a seed fell or diverged (biped_hip_only falls)
    assert "no viewer.html" not in err
    _check_page(run_dir / "viewer.html", run_dir, scene_commands)

    target = tmp_path / "view" / f"{config.stem}.html"
    assert main(["view", str(run_dir), "--html", str(target)]) == 0, capsys.readouterr().err
    assert f"wrote {target}" in capsys.readouterr().out
    _check_page(target, run_dir, scene_commands)
