"""Bad input of every kind is a one-line error naming the file (and the key, row, column or link) with exit code 2,
no traceback and nothing written (docs/errors.md): values that pass a type check but crash later, demonstration
CSVs, files that are not what they claim, URDF inertias and joints, and what the environment refuses."""

from __future__ import annotations

import shutil

import pytest
import yaml

from fel.cli import main

FAST = ["--seeds", "1", "--cycles", "2", "--jobs", "1", "--no-progress", "--no-viewer-html"]


def fails_cleanly(capsys, tmp_path, argv, *expected):
    out = tmp_path / "out"
    code = main([*argv[:2], *FAST, "--out", str(out), *argv[2:]] if argv[0] == "run" else argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    for text in expected:
        assert text in err, err
    assert not out.exists()
    return err


@pytest.fixture
def arm(root):
    return str(root / "configs" / "arm.yaml")


@pytest.fixture
def arm_copy(root, tmp_path):
    """The arm config and URDF copied into tmp_path/cfg, to edit."""
    folder = tmp_path / "cfg"
    folder.mkdir()
    shutil.copy(root / "robots" / "two_link_arm.urdf", folder / "arm.urdf")
    data = yaml.safe_load((root / "configs" / "arm.yaml").read_text())
    data["robot"]["urdf"] = "arm.urdf"
    (folder / "arm.yaml").write_text(yaml.safe_dump(data))
    return folder


# ------------------------------------------------------------------ class 4: values that passed and crashed later

@pytest.mark.parametrize("override, key", [
    ("run.seed=1180591620717411303424", "run.seed"),  # 2**70
    ("run.seeds=1180591620717411303424", "run.seeds"),
    ("primitive.n_basis=1180591620717411303424", "primitive.n_basis"),
    ("joints.elbow.kp=(-1)**0.5", "joints.elbow.kp"),  # a complex number
    ("joints.elbow.kp=" + "9" * 400, "joints.elbow.kp"),  # an int too large for a float
    ('joints.elbow.target.frame="upper\\0link"', "joints.elbow.target.frame"),
    ('name="../escape"', "name"),
    ("name=/tmp/abs", "name"),
    ('name=".."', "name"),
    ('name="a\\0b"', "name"),
])
def test_values_that_used_to_crash_later_are_refused(arm, tmp_path, capsys, override, key):
    fails_cleanly(capsys, tmp_path, ["run", arm, "--set", override], key)


def test_a_nul_byte_in_a_joint_name_is_refused(arm, tmp_path, capsys):
    fails_cleanly(capsys, tmp_path, ["run", arm, "--set", 'joints={"a\\0b": {role: track}}'], "joints")


# ------------------------------------------------------------------ class 8: demonstration CSVs

@pytest.mark.parametrize("content, expected", [
    (b"t,elbow\n0,0\n0.1,nan\n", ["row 3", "'elbow'", "nan"]),
    (b"t,elbow\n0,0\n0.1,inf\n", ["row 3", "inf"]),
    (b"t,elbow\nnan,0\n0.1,1\n", ["row 2", "'t'"]),
    (b"t,elbow\n0,0\n0.1,abc\n", ["row 3", "abc"]),
    (b"t,elbow\n0,0\n0.1,1,2\n", ["row 3", "3 cells"]),
    (b"", ["empty"]),
    (b"\x00\x01\x02\x89PNG", ["binary"]),
    (b"t,elbow\n\xff\xfe0,1\n", ["not UTF-8"]),
    (b"time,elbow\n0,1\n", ["column 't'"]),
])
def test_a_bad_demonstration_csv_names_the_file_row_and_column(arm_copy, tmp_path, capsys, content, expected):
    (arm_copy / "demo.csv").write_bytes(content)
    err = fails_cleanly(capsys, tmp_path, ["run", str(arm_copy / "arm.yaml"), "--set",
                                           "joints.shoulder.init={imitate: {csv: {path: demo.csv, column: elbow}}}"],
                        *expected)
    assert "demo.csv" in err


# ------------------------------------------------------------------ class 9: files that are not what they claim

def test_a_config_that_is_not_utf8(tmp_path, capsys):
    config = tmp_path / "bad.yaml"
    config.write_bytes(b"name: \xff\xfe\n")
    fails_cleanly(capsys, tmp_path, ["run", str(config)], "not UTF-8", "bad.yaml")


@pytest.mark.parametrize("text", ["- a\n- b\n", "42\n", "just text\n"])
def test_a_config_whose_top_level_is_not_a_mapping_with_set(tmp_path, capsys, text):
    config = tmp_path / "bad.yaml"
    config.write_text(text)
    fails_cleanly(capsys, tmp_path, ["run", str(config), "--set", "run.cycles=3"], "not a mapping")


def test_a_duplicate_yaml_key_is_refused(arm_copy, tmp_path, capsys):
    text = (arm_copy / "arm.yaml").read_text() + "name: twice\nname: again\n"
    (arm_copy / "arm.yaml").write_text(text)
    fails_cleanly(capsys, tmp_path, ["run", str(arm_copy / "arm.yaml")], "duplicate key 'name'")


def test_fel_view_of_a_truncated_rollouts_file(arm, tmp_path, capsys):
    assert main(["run", arm, *FAST, "--out", str(tmp_path / "run")]) == 0
    npz = tmp_path / "run" / "rollouts.npz"
    npz.write_bytes(npz.read_bytes()[:2000])
    capsys.readouterr()
    assert main(["view", str(tmp_path / "run"), "--html", str(tmp_path / "v.html")]) == 2
    assert "truncated" in capsys.readouterr().err and not (tmp_path / "v.html").exists()


def test_fel_view_html_onto_a_folder_leaves_no_partial_file(arm, tmp_path, capsys):
    assert main(["run", arm, *FAST, "--out", str(tmp_path / "run")]) == 0
    (tmp_path / "dir").mkdir()
    assert main(["view", str(tmp_path / "run"), "--html", str(tmp_path / "dir")]) == 2
    assert list((tmp_path / "dir").iterdir()) == [] and not list(tmp_path.glob("*.partial"))


# ------------------------------------------------------------------ class 11: URDF inertias and joints

@pytest.mark.parametrize("old, new, expected", [
    ('<mass value="1.0"/>', '<mass value="nan"/>', ["lower_link", "not a finite number"]),
    ('<mass value="1.0"/>', '<mass value="inf"/>', ["lower_link", "not a finite number"]),
    ('iyy="0.08333333333" iyz="0" izz="0.08333333333"', 'iyy="-0.08" iyz="0" izz="0.08333333333"',
     ["lower_link", "negative principal moment"]),
    ('ixx="0.0002" ixy="0"', 'ixx="0.0002" ixy="0.5"', ["lower_link", "negative principal moment"]),
    ('<mass value="1.0"/>', '<mass value="0"/>', ["lower_link", "inertia but no mass"]),
])
def test_non_physical_inertia_names_the_link(arm_copy, tmp_path, capsys, old, new, expected):
    urdf = arm_copy / "arm.urdf"
    urdf.write_text(urdf.read_text().replace(old, new, 1))
    err = fails_cleanly(capsys, tmp_path, ["run", str(arm_copy / "arm.yaml")], *expected)
    assert "moves no mass" not in err


def test_a_mimic_joint_with_a_role_is_silent_and_inverted_limits_are_refused(arm_copy, tmp_path, capsys, caplog):
    """A <mimic> joint is modelled as independent. With a role of its own (the Panda's and Baxter's fingers have
    mimics; their configs hold them with one) nothing is said, on every command; without one, the missing role's
    error names the mimic. Limits with lower > upper are refused."""
    urdf = arm_copy / "arm.urdf"
    text = urdf.read_text()
    assert '<joint name="elbow" type="revolute">' in text
    urdf.write_text(text.replace('<joint name="elbow" type="revolute">',
                                 '<joint name="elbow" type="revolute"><mimic joint="shoulder"/>'))
    assert main(["check", str(arm_copy / "arm.yaml")]) == 0
    assert "mimic" not in caplog.text and "mimic" not in capsys.readouterr().err
    config = yaml.safe_load((arm_copy / "arm.yaml").read_text())
    config["joints"]["shoulder"]["learn"] = True
    del config["joints"]["elbow"]
    (arm_copy / "no_elbow.yaml").write_text(yaml.safe_dump(config))
    assert main(["check", str(arm_copy / "no_elbow.yaml")]) == 2
    assert "joint elbow has no role (in arm.urdf); 'elbow' mimics 'shoulder' in the URDF" in capsys.readouterr().err
    import re

    urdf.write_text(re.sub(r'lower="([^"]+)" upper="([^"]+)"', r'lower="3" upper="-3"', text, count=1))
    fails_cleanly(capsys, tmp_path, ["run", str(arm_copy / "arm.yaml")], "lower=3 > upper=-3")


def test_a_broken_triangle_inequality_is_warned_about(arm_copy, tmp_path, caplog):
    urdf = arm_copy / "arm.urdf"
    urdf.write_text(urdf.read_text().replace('ixx="0.0002"', 'ixx="0.5"', 1))
    main(["check", str(arm_copy / "arm.yaml")])
    assert "triangle inequality" in caplog.text and "lower_link" in caplog.text


# ------------------------------------------------------------------ class 10: what the environment refuses

def test_a_read_only_output_folder(arm, tmp_path, capsys, monkeypatch):
    import os
    import tempfile

    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o555)
    if os.access(parent, os.W_OK):  # root writes anywhere: make the file system refuse as a read-only one would
        def read_only(*args, **kwargs):
            raise OSError(30, "Read-only file system", str(parent))

        monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    try:
        err = fails_cleanly(capsys, tmp_path, ["run", arm, "--out", str(parent / "run")], "cannot write the run folder")
        assert str(parent) in err and ("Permission denied" in err or "Read-only" in err)
    finally:
        monkeypatch.undo()
        parent.chmod(0o755)
    assert list(parent.iterdir()) == []


@pytest.mark.parametrize("errno_, words", [(28, "No space left"), (30, "Read-only file system"),
                                           (13, "Permission denied")])
def test_an_environment_refusal_while_writing_is_reported_without_traceback(arm, tmp_path, capsys, monkeypatch,
                                                                            errno_, words):
    import os

    import fel.runs.results

    def refuse(self, name, data):
        raise OSError(errno_, os.strerror(errno_), str(self.file(name)))

    monkeypatch.setattr(fel.runs.results.RunFolder, "write_json", refuse)
    fails_cleanly(capsys, tmp_path, ["run", arm], words, "nothing written")
    assert list(tmp_path.iterdir()) == []


def test_a_world_angle_target_on_a_one_joint_robot(arm_copy, tmp_path, capsys):
    """Found by tests/test_fuzz.py: with one movable joint, Pinocchio's frame Jacobian came back as a vector and the
    world-angle target crashed (exit 3); now the fixed joint named in the config is the error."""
    urdf = arm_copy / "arm.urdf"
    urdf.write_text(urdf.read_text().replace('<joint name="shoulder" type="revolute">',
                                             '<joint name="shoulder" type="fixed">'))
    data = yaml.safe_load((arm_copy / "arm.yaml").read_text())
    data["joints"] = {"elbow": data["joints"]["elbow"], "shoulder": data["joints"]["shoulder"]}  # elbow first
    (arm_copy / "arm.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    fails_cleanly(capsys, tmp_path, ["run", str(arm_copy / "arm.yaml")], "joints.shoulder", "fixed joint")


def test_fel_view_of_a_truncated_summary_warns_and_plays(arm, tmp_path, capsys, caplog):
    """summary.json supplies only the period to the viewer: a truncated one is ignored with a warning."""
    assert main(["run", arm, *FAST, "--out", str(tmp_path / "run")]) == 0
    summary = tmp_path / "run" / "summary.json"
    summary.write_text(summary.read_text()[:40])
    assert main(["view", str(tmp_path / "run"), "--html", str(tmp_path / "v.html")]) == 0
    assert "ignoring unreadable" in caplog.text and (tmp_path / "v.html").is_file()


def test_a_config_error_survives_pickling_as_from_a_worker_process():
    """A ConfigError raised in a worker process reaches the parent whole (it once broke the process pool)."""
    import pickle

    from fel.errors import ConfigError

    error = ConfigError("arm.yaml", "plant.latency_steps", "too late", "lower it")
    back = pickle.loads(pickle.dumps(error))
    assert isinstance(back, ConfigError) and str(back) == str(error)
    assert (back.source, back.key, back.problem, back.fix) == ("arm.yaml", "plant.latency_steps", "too late",
                                                               "lower it")
