"""The outside probe's other faults (issue 29, item 6): each is refused with the key and the fix, or reported as what
it is (docs/errors.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import fel.plant.mujoco_plant  # noqa: F401  (imported before any test patches it: _fresh_mujoco_plant)
from tests.support.waiting import read_until

ROOT = Path(__file__).resolve().parent.parent
ARM = ROOT / "configs" / "arm.yaml"


def _fel(*argv: str) -> subprocess.Popen:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-m", "fel", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, cwd=ROOT)


# ---------------------------------------------------------------------------------------------------- latency


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_latency_too_long_to_check_is_refused_in_bounded_time(command, tmp_path):
    """plant.latency_steps: 1000 is inside the config's range, but the delayed loop of the arm would have 2004 states:
    refused (exit 2) naming the key and the largest latency that is checked, within a minute (it ran for hours)."""
    extra = ["--out", str(tmp_path / "out"), "--cycles", "2", "--seeds", "1"] if command == "run" else []
    process = _fel(command, str(ARM), "--set", "plant.latency_steps=1000", *extra)
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail("no verdict within 60 s")
    text = err.decode()
    assert process.returncode == 2, text
    assert "plant.latency_steps" in text and "2004 states" in text and "give at most 30 steps" in text, text
    assert "Traceback" not in text
    assert not (tmp_path / "out").exists()


def test_the_largest_latency_checked_is_checked_and_the_next_refused():
    """The arm (nv = 2, 2 roles): L = 30 makes 64 states, analysed; L = 31 makes 66, refused before the check."""
    from fel.check.periodic import MAX_DELAYED_STATE, check_latency_size
    from fel.config.core import load_config
    from fel.errors import ConfigError
    from fel.experiment import FixedBaseExperiment

    assert MAX_DELAYED_STATE == 64
    with pytest.raises(ConfigError) as caught:
        FixedBaseExperiment(load_config(ARM, ["plant.latency_steps=31"]))
    assert caught.value.key == "plant.latency_steps" and "66 states" in caught.value.problem
    experiment = FixedBaseExperiment(load_config(ARM), check=False)
    check_latency_size(load_config(ARM, ["plant.latency_steps=30"]), experiment.law, experiment.robot.nv)


# `python -m fel` with one line more: "searching" on stderr at the gain check's first eigenvalue search (the first
# SampledLoop.radii), the moment the test waits for before it signals.
SEARCH_MARKED = """
import sys
from fel.check.sampled_loop import SampledLoop
radii = SampledLoop.radii
def marked(self, *args, **kwargs):
    if not getattr(SampledLoop, "marked", False):
        SampledLoop.marked = True
        print("searching", file=sys.stderr, flush=True)
    return radii(self, *args, **kwargs)
SampledLoop.radii = marked
from fel.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.skipif(sys.platform != "linux", reason="signals as on Linux")
def test_sigterm_stops_the_longest_gain_check_at_once():
    """The longest check allowed (the arm with a latency of 30 steps, about 30 s of eigenvalue searches), signalled
    inside its searches, ends with exit 130 ("at once": well within the 30 s it had left; one search is 30 ms)."""
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    process = subprocess.Popen([sys.executable, "-c", SEARCH_MARKED, "check", str(ARM), "--set",
                                "plant.latency_steps=30"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                               cwd=ROOT)
    try:
        read_until(process.stderr, "searching", 60, "the gain check's first search")
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=15)  # the check had about 30 s left
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, err.decode()
    assert "interrupted; nothing written" in err.decode()


# ---------------------------------------------------------------------------------------------------- MuJoCo


class _BrokenMujoco:
    """A meta path finder under which ``import mujoco`` fails as an installed MuJoCo without its libraries does."""

    def find_spec(self, name, path=None, target=None):
        if name == "mujoco":
            raise ImportError("libGL.so.1: cannot open shared object file: No such file or directory")
        return None


def _fresh_mujoco_plant(monkeypatch, mujoco_module: object = "unset"):
    """``fel.plant.mujoco_plant`` imported again (restored after the test), under the import system as it is now;
    ``sys.modules["mujoco"]`` set to ``mujoco_module`` first (None: import mujoco raises ModuleNotFoundError)."""
    import importlib

    import fel.plant

    # The real modules must be in sys.modules before they are patched away: monkeypatch restores only what it removed,
    # and a first import here (under a broken import system) would leave the broken module for the tests after this one.
    assert "fel.plant.mujoco_plant" in sys.modules and getattr(fel.plant, "mujoco_plant", None) is not None
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    if mujoco_module != "unset":
        monkeypatch.setitem(sys.modules, "mujoco", mujoco_module)
    monkeypatch.delitem(sys.modules, "fel.plant.mujoco_plant", raising=False)
    monkeypatch.delattr(fel.plant, "mujoco_plant", raising=False)
    return importlib.import_module("fel.plant.mujoco_plant")


def test_a_mujoco_that_fails_to_import_is_reported_with_its_error(monkeypatch):
    """Installed but broken is not "not installed": the error names plant.engine and the import's own error."""
    import fel
    from fel.errors import ConfigError

    monkeypatch.setattr(sys, "meta_path", [_BrokenMujoco(), *sys.meta_path])
    _fresh_mujoco_plant(monkeypatch)
    config = fel.load_config(ARM, ["plant.engine=mujoco", "run.cycles=2"])
    with pytest.raises(ConfigError) as caught:
        fel.run(config, seeds=1)
    assert caught.value.key == "plant.engine"
    assert "fails to import" in caught.value.problem and "libGL.so.1" in caught.value.problem
    assert "not installed" not in str(caught.value)


def test_a_mujoco_that_is_not_installed_is_still_named_so(monkeypatch):
    from fel.errors import ConfigError

    module = _fresh_mujoco_plant(monkeypatch, None)  # import mujoco raises ModuleNotFoundError(name="mujoco")
    with pytest.raises(ConfigError, match="MuJoCo is not installed"):
        module.require_mujoco("arm.yaml")


# ---------------------------------------------------------------------------------------------------- plant URDF


def test_a_plant_urdf_whose_joint_types_differ_is_refused(tmp_path, capsys):
    """The arm's elbow prismatic in the plant's URDF, revolute in the model's: exit 2 naming plant.urdf, the joint and
    both types (it ran with status ok)."""
    from fel.cli import main

    urdf = (ROOT / "robots" / "two_link_arm.urdf").read_text()
    elbow = '<joint name="elbow" type="revolute">'
    assert elbow in urdf
    (tmp_path / "plant.urdf").write_text(urdf.replace(elbow, '<joint name="elbow" type="prismatic">'))
    out = tmp_path / "out"
    code = main(["run", str(ARM), "--cycles", "2", "--seeds", "1", "--out", str(out),
                 "--set", f"plant.urdf={(tmp_path / 'plant.urdf').as_posix()}"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "plant.urdf" in err and "joint 'elbow' is prismatic" in err and "revolute in the model's" in err, err
    assert "fix:" in err and not out.exists()


# ---------------------------------------------------------------------------------------------------- walker.changes


@pytest.mark.parametrize("argv", [
    ["run", "--cycles", "2", "--seeds", "1"],  # the run ends at 2 s: a change at 2 s never happens
    ["check"],  # run.cycles = 60: a change at 60 s never happens
])
def test_walker_changes_at_or_after_the_end_are_refused(argv, tmp_path, capsys):
    from fel.cli import main

    end = "2" if argv[0] == "run" else "60"
    out = tmp_path / "out"
    code = main([argv[0], str(ROOT / "configs" / "biped.yaml"), *argv[1:],
                 *(["--out", str(out)] if argv[0] == "run" else []),
                 "--set", f"walker.changes=[{{time: 0.5, slope: 0.02}}, {{time: {end}, slope: 0.05}}]"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "walker.changes" in err and f"changes at {end} s" in err and "never happen" in err and "fix:" in err, err
    assert not out.exists()


# ---------------------------------------------------------------------------------------------------- learning.model


def test_model_harmonics_beyond_a_cycles_samples_are_refused(tmp_path, capsys):
    """The arm: 1 s at 100 Hz is 100 samples, which hold 50 harmonics; 51 are refused, 50 are built."""
    from fel.cli import main
    from fel.config.core import load_config
    from fel.runs.build import build_experiment

    code = main(["run", str(ARM), "--cycles", "2", "--seeds", "1", "--out", str(tmp_path / "out"),
                 "--set", "learning.model={learn: true, harmonics: 51}"])
    err = capsys.readouterr().err
    assert code == 2 and "learning.model.harmonics" in err and "the 50 that a cycle's 100 samples hold" in err, err
    assert not (tmp_path / "out").exists()
    build_experiment(load_config(ARM, ["learning.model={learn: true, harmonics: 50}"]))


def test_model_bodies_are_checked_also_when_learning_is_off(tmp_path, capsys):
    from fel.cli import main

    code = main(["check", str(ARM), "--set", "learning.model={learn: false, bodies: [uper_link]}"])
    err = capsys.readouterr().err
    assert code == 2 and "learning.model.bodies" in err and "did you mean 'upper_link'" in err, err


# ---------------------------------------------------------------------------------------------------- slip at t = 0


def test_a_walker_that_slips_at_once_reports_no_first_cycle(tmp_path, capsys):
    """mu = 0.01: the biped's foot slips at t = 0. No cycle completed: summary.json's first_cycle_feedback is null
    (it read 0.000, as perfect control), and the table says slipped and no cycle completed."""
    import json

    from fel.cli import main

    out = tmp_path / "out"
    code = main(["run", str(ROOT / "configs" / "biped.yaml"), "--cycles", "3", "--seeds", "1", "--no-progress",
                 "--no-viewer-html", "--out", str(out), "--set", "walker.contact.friction=0.01"])
    table = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert code == 1
    assert summary["first_cycle_feedback"] == [None] and summary["contact_failure"] == ["slipped"]
    assert summary["status"] == ["slipped"] and summary["status_reason"][0].startswith("slipped at t = 0.000 s")
    row = next(line for line in table.splitlines() if line.strip().startswith("0 "))
    assert "0.000" not in row.split("slipped")[0], row
    assert "slipped in cycle 0 at t = 0.000 s, no cycle completed" in row, row


# ---------------------------------------------------------------------------------------------------- write_run_folder


def test_write_run_folder_refuses_a_config_the_result_was_not_run_with(tmp_path):
    """The result records its config's hash; another config would write a config.yaml that does not describe the
    run: a FelError, nothing written. The config it was run with (and its seeds and cycles overridden) is written."""
    import fel
    from fel.errors import FelError

    config = fel.load_config(ARM, ["run.cycles=2"])
    result = fel.run(config, seeds=1, cycles=2)
    other = fel.load_config(ARM, ["run.cycles=2", "joints.elbow.kp=40"])
    with pytest.raises(FelError, match="not the one the result was run with"):
        fel.write_run_folder(result, other, tmp_path / "other")
    assert not (tmp_path / "other").exists()
    assert (fel.write_run_folder(result, config, tmp_path / "same") / "config.yaml").is_file()
