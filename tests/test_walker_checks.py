"""A walker's config is checked against its robot when it is built (``fel check``, ``fel run``): each problem below
exits 2 with one message naming the key and the fix, and ``fel run`` writes no run folder.

On tests/support/kneed_walker.urdf/.yaml (legs of 0.45 + 0.45 m), changed in tmp_path: a fall height at or above the
legs' straight height, or above the leg gait's lowest hip; the default fall height on shorter legs (0.8 of theirs); a
foot frame off its leg; a leg with no actuated joint. On configs/biped_hip_only.yaml (its orbit takes 2-4 s): a gait
the orbit search cannot follow, and LQR weights that leave the hybrid cycle unstable. The kneed walker's lqr build (its
orbit: 10 s) is in the default run only where it fails first; its unstable LQR is a slow test."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from fel.cli import main
from fel.config.core import load_config
from fel.runs.build import build_experiment

ROOT = Path(__file__).resolve().parent.parent
SUPPORT = ROOT / "tests" / "support"
HIP_ONLY = ROOT / "configs" / "biped_hip_only.yaml"


def kneed_walker(folder: Path, pd: bool = True, urdf=lambda text: text, walker=lambda section: None) -> Path:
    """tests/support/kneed_walker.yaml in ``folder``, its URDF edited by ``urdf`` (text to text) and its walker
    section by ``walker`` (in place); ``pd``: the pd stabilizer (no orbit to build: fast)."""
    (folder / "kneed_walker.urdf").write_text(urdf((SUPPORT / "kneed_walker.urdf").read_text()))
    data = yaml.safe_load((SUPPORT / "kneed_walker.yaml").read_text())
    for joint in data["joints"].values():
        csv = joint["init"].get("imitate", {}).get("csv")
        if csv:
            csv["path"] = str((SUPPORT / csv["path"]).resolve())
    if pd:
        del data["walker"]["stabilizer"], data["walker"]["torso_acceleration"]
        data["control"]["feedforward"] = "midpoint"
    walker(data["walker"])
    path = folder / "kneed_walker.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def refused(path: Path, capsys, *sets: str) -> str:
    """``fel check`` of ``path`` exits 2; its message (stderr), one error."""
    args = ["check", str(path)] + [item for s in sets for item in ("--set", s)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "Traceback" not in err, err
    return err


def shorter_legs(text: str, length: float = 0.2) -> str:
    """The kneed walker with thigh and shank ``length`` m each (0.45 in the URDF)."""
    assert text.count('xyz="0 0 -0.45"') == 4
    return text.replace('xyz="0 0 -0.45"', f'xyz="0 0 -{length}"')


def test_a_fall_height_at_or_above_the_straight_legs_is_refused(tmp_path, capsys):
    path = kneed_walker(tmp_path)
    for height in ("0.9", "0.95"):
        err = refused(path, capsys, f"walker.fall.min_hip_height={height}")
        assert f"walker.fall.min_hip_height: {height} m is at or above the hip's height on straight legs, 0.9 m" in err
        assert "fix: give a height below the hip's lowest while it walks, e.g. 'fall: {min_hip_height: 0.72}'" in err


def test_a_fall_height_above_the_gaits_lowest_hip_is_refused_and_the_fix_passes(tmp_path, capsys):
    path = kneed_walker(tmp_path)
    err = refused(path, capsys, "walker.fall.min_hip_height=0.89")
    assert "walker.fall.min_hip_height: the leg gait lowers the hip to 0.882 m above the stance foot at t = " in err
    assert "below walker.fall.min_hip_height = 0.89 m: every seed that tracks the gait would fall there" in err
    fix = re.search(r"'(fall: \{min_hip_height: [^']+\})'", err)
    assert fix, err
    height = yaml.safe_load(fix.group(1))["fall"]["min_hip_height"]
    assert main(["check", str(path), "--set", f"walker.fall.min_hip_height={height}"]) == 0


def test_the_fall_height_defaults_to_0_8_of_the_legs(tmp_path, capsys):
    """Left out, ``min_hip_height`` is 0.8 of the legs' straight height: 0.32 m on legs of 0.4 m (where the shipped
    legs' 0.8 m, given, is refused), 0.8 m exactly on the shipped biped's 1 m legs (its old fixed default)."""
    short = kneed_walker(tmp_path, urdf=shorter_legs, walker=lambda w: w.pop("fall"))
    assert build_experiment(load_config(short)).walker.fall.min_hip_height == pytest.approx(0.32, rel=0, abs=1e-12)
    err = refused(short, capsys, "walker.fall.min_hip_height=0.8")
    assert "0.8 m is at or above the hip's height on straight legs, 0.4 m" in err
    assert "'fall: {min_hip_height: 0.32}'" in err
    data = yaml.safe_load(HIP_ONLY.read_text())
    biped = load_config(ROOT / "configs" / "biped.yaml", ["walker.fall={max_torso_angle: pi/2}"])
    assert biped.walker.fall.min_hip_height is None
    assert build_experiment(biped).walker.fall.min_hip_height == 0.8 == data["walker"]["fall"]["min_hip_height"]


def test_a_foot_frame_off_its_leg_is_refused(tmp_path, capsys):
    swapped = kneed_walker(tmp_path, walker=lambda w: w["legs"]["left"].update(foot="right_foot"))
    err = refused(swapped, capsys)
    assert ("walker.legs.left.foot: frame 'right_foot' moves with joint 'right_knee', not with 'left_knee', the last "
            "joint of leg left's chain ['left_hip', 'left_knee']") in err
    thigh = kneed_walker(tmp_path, urdf=lambda text: text.replace(
        '<parent link="left_shank"/>\n    <child link="left_foot"/>',
        '<parent link="left_thigh"/>\n    <child link="left_foot"/>'))
    err = refused(thigh, capsys)
    assert "walker.legs.left.foot: frame 'left_foot' moves with joint 'left_hip', not with 'left_knee'" in err
    assert "fix: attach the foot below 'left_knee' (a fixed joint from 'left_shank' to the foot's link" in err


def test_a_leg_with_no_actuated_joint_is_refused(tmp_path, capsys):
    def unactuated_right(text: str) -> str:
        for joint in ("right_hip", "right_knee"):
            start = text.index(f'<joint name="{joint}"')
            end = text.index("</joint>", start)
            text = text[:start] + text[start:end].replace('effort="150"', 'effort="0"') + text[end:]
        return text

    err = refused(kneed_walker(tmp_path, urdf=unactuated_right), capsys)
    assert ("walker.actuators: leg right has no actuated joint (URDF <limit effort> 0 on right_hip, right_knee)"
            in err)
    assert "fix: actuate the same joints of both legs (the other leg's: left_hip, left_knee)" in err


def test_a_gait_without_an_orbit_is_refused_naming_the_stabilizer(capsys):
    err = refused(HIP_ONLY, capsys, "joints.stance.init.imitate.sine.amplitude=0.6")
    assert ("walker.stabilizer: the lqr stabilizer needs the zero-dynamics orbit of the leg gait, and its search "
            "failed: the zero-dynamics orbit did not converge") in err
    assert "fix: check the leg gait" in err and "RuntimeWarning" not in err


def test_lqr_weights_that_leave_the_cycle_unstable_are_refused(capsys):
    err = refused(HIP_ONLY, capsys, "walker.stabilizer.q=[0, 0, 0, 0, 0, 0]")
    assert re.search(r"walker.stabilizer.q: the periodic LQR leaves the hybrid walk cycle unstable: closed-loop "
                     r"monodromy spectral radius 1\.9\d*e\+04 >= 1", err), err
    assert "fix: raise the weights of walker.stabilizer.q" in err


def test_fel_run_of_a_refused_walker_writes_nothing(tmp_path, capsys):
    path, out = kneed_walker(tmp_path), tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--set", "walker.fall.min_hip_height=0.95", "--seeds", "1",
                 "--cycles", "2", "--no-progress"]) == 2
    assert "walker.fall.min_hip_height" in capsys.readouterr().err
    assert not out.exists()


def test_fel_check_reports_the_walker(capsys):
    assert main(["check", str(HIP_ONLY)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1:4] == [
        "  legs: 1 joint(s) each (left left_hip -> left_foot; right right_hip -> right_foot), 1 m from hip to foot "
        "straight; angles stance, swing, torso",
        "  fall: hip below 0.8 m (given; the leg gait's lowest 0.9848 m) or torso beyond 1.571 rad",
        "  actuators: stance_hip, swing_hip (underactuated: B_theta T != I)"]
    assert out[4].startswith("  stabilizer: lqr about the zero-dynamics orbit (torso -0.1248 .. 0.1248 rad), "
                             "closed-loop monodromy radius 0.23 (open loop 1.9e+04)")


@pytest.mark.slow
def test_the_kneed_walkers_unstable_lqr_is_refused(tmp_path, capsys):
    path = kneed_walker(tmp_path, pd=False)
    err = refused(path, capsys, "walker.stabilizer.q=[0, 0, 0, 0, 0, 0, 0, 0, 0, 0]")
    assert "walker.stabilizer.q: the periodic LQR leaves the hybrid walk cycle unstable" in err
