"""Every URDF example-robot-data installs resolves by name (both of its layouts, */urdf/ and */robots/); an ambiguous
name says which to pick; `fel robots` lists them with their joints; `fel check` finds the URDF of a robot that lives
under */robots/ (kinova, talos_left_arm, solo)."""

from pathlib import Path

import pytest
import yaml

from fel.cli import main
from fel.errors import ConfigError

robot_library = pytest.importorskip("fel.model.library")
try:
    SHARE = robot_library.example_robot_data_root()
except Exception:  # noqa: BLE001 - the package is missing: nothing to resolve
    pytest.skip("example-robot-data is not installed", allow_module_level=True)
ROBOTS = SHARE / "example-robot-data" / "robots"


def test_every_installed_urdf_has_a_name_that_resolves_to_it():
    """Independent of the lookup: every *.urdf file found anywhere under robots/ is reached by one of its names."""
    files = sorted(ROBOTS.rglob("*.urdf"))
    assert len(files) > 60 and any(f.parent.name == "robots" for f in files)
    names = robot_library.example_robot_data_urdfs()
    for path in files:
        by_stem = names.get(path.stem)
        by_folder = names[f"{path.parent.parent.name.removesuffix('_description')}/{path.stem}"]
        assert by_folder == path
        assert by_stem in (path, None)


@pytest.mark.parametrize("name, folder", [("kinova", "kinova_description"), ("talos_left_arm", "talos_data"),
                                          ("solo", "solo_description"), ("solo12", "solo_description"),
                                          ("bolt", "bolt_description"), ("z1", "z1_description")])
def test_robots_of_both_layouts_resolve(name, folder):
    path = robot_library.lookup(name)
    assert path == ROBOTS / folder / path.parent.name / f"{name}.urdf" and path.is_file()


def test_an_ambiguous_name_says_which_to_pick():
    with pytest.raises(ConfigError, match=r"(?s)2 robots named 'anymal'.*pick one: "
                                          r"'example-robot-data:anymal_b_simple/anymal' or "
                                          r"'example-robot-data:anymal_c_simple/anymal'"):
        robot_library.lookup("anymal", "config.yaml")
    assert robot_library.lookup("anymal_c_simple/anymal") == ROBOTS / "anymal_c_simple_description/urdf/anymal.urdf"


def test_an_unknown_name_suggests_a_close_one():
    with pytest.raises(ConfigError, match=r"no robot 'talos_left_am' \(did you mean 'talos_left_arm'\?\)"):
        robot_library.lookup("talos_left_am")


def test_fel_robots_lists_names_and_joints(capsys):
    assert main(["robots", "solo"]) == 0
    out = capsys.readouterr().out
    assert "example-robot-data:solo  (8 revolute)" in out and "example-robot-data:solo12  (12 revolute)" in out
    assert "joints: FL_HFE, FL_KFE, FR_HFE" in out and "2 robots" in out


def _config(tmp_path: Path, name: str) -> Path:
    """Every movable joint of the robot tracks a constant at kp = 10, kd = 1; the second one is stabilized and
    learns: the gains need not be stable, the URDF must be found."""
    robot = next(r for r in robot_library.library_robots() if r.name == name)
    track = {"role": "track", "kp": 10.0, "kd": 1.0, "init": {"constant": {"baseline": 0.0}}}
    joints = {j: dict(track) for j in robot.joints}
    joints[robot.joints[1]] = {"role": "stabilize", "target": {"angle": 0.0}, "kp": 10.0, "kd": 1.0, "learn": True,
                               "init": {"random": {"std": 0.1, "baseline": 0.0}}}
    config = {"name": "robot", "robot": {"urdf": f"example-robot-data:{name}"}, "primitive": {"period": 1.0},
              "joints": joints, "control": {"rate_hz": 100}, "learning": {"error": "stabilizing"}}
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


@pytest.mark.parametrize("name", ["kinova", "talos_left_arm", "solo"])
def test_fel_check_finds_the_urdf(tmp_path, capsys, name):
    """The check gets past the URDF: it loads the model and reaches the joints (kinova's continuous joints) or the
    gains (unstable at 100 Hz here), never 'has no robot'."""
    main(["check", str(_config(tmp_path, name))])
    err = capsys.readouterr().err
    assert "has no robot" not in err and "not found" not in err
    assert "robot.urdf:" not in err and err.startswith(("error", "WARNING"))
