"""A walker that would count as fallen at once is refused when built (``fel check`` and ``fel run``), naming the key of
``walker.fall`` and the fix: a user's biped with legs shorter than the shipped ones, given the shipped legs'
``walker.fall.min_hip_height`` (0.8 m), could never hold its hip that high (fel.walker.sizing); a fall height above
the gait's hip, or above the initial state's, is refused as well (tests/test_walker_checks.py has the knee'd cases)."""

import dataclasses
import re
from pathlib import Path

import pytest
import yaml

from fel.cli import main
from fel.config.core import load_config
from fel.errors import ConfigError
from fel.runs.build import build_experiment, check_start_standing

ROOT = Path(__file__).resolve().parent.parent


def short_legged_biped(folder: Path, leg: float = 0.6) -> Path:
    """configs/biped.yaml on robots/planar_biped.urdf with legs of ``leg`` m instead of 1 m (foot frames and the
    legs' centres of mass moved up; inertias kept: only the start's geometry matters here)."""
    urdf = (ROOT / "robots" / "planar_biped.urdf").read_text()
    assert urdf.count('xyz="0 0 -1.0"') == 2 and urdf.count('xyz="0 0 -0.5"') == 6
    urdf = urdf.replace('xyz="0 0 -1.0"', f'xyz="0 0 -{leg}"').replace('xyz="0 0 -0.5"', f'xyz="0 0 -{leg / 2}"')
    (folder / "biped.urdf").write_text(urdf)
    data = yaml.safe_load((ROOT / "configs" / "biped.yaml").read_text())
    data["robot"]["urdf"] = "biped.urdf"
    path = folder / "biped.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_short_legged_biped_given_the_shipped_fall_height_is_refused_naming_the_key(tmp_path, capsys):
    path = short_legged_biped(tmp_path)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "walker.fall.min_hip_height: 0.8 m is at or above the hip's height on straight legs, 0.6 m" in err
    assert "every seed would fall at once" in err
    fix = re.search(r"'(fall: \{min_hip_height: [^']+\})'", err)
    assert fix, err
    height = yaml.safe_load(fix.group(1))["fall"]["min_hip_height"]
    assert height == 0.48  # 80 % of the straight legs
    assert main(["check", str(path), "--set", f"walker.fall.min_hip_height={height}"]) == 0  # the fix passes


def test_the_shipped_bipeds_start_standing(root):
    for name in ("biped", "biped_hip_only"):
        build_experiment(load_config(root / "configs" / f"{name}.yaml"))
    biped = root / "configs" / "biped.yaml"
    with pytest.raises(ConfigError, match="1 m is at or above the hip's height on straight legs, 1 m"):
        build_experiment(load_config(biped, ["walker.fall.min_hip_height=1.0"]))
    with pytest.raises(ConfigError, match="the leg gait lowers the hip to 0.985 m above the stance foot at t = 0 s"):
        build_experiment(load_config(biped, ["walker.fall.min_hip_height=0.99"]))
    walker = build_experiment(load_config(biped))  # the start's own check, behind the gait's
    walker.walker = dataclasses.replace(walker.walker, fall=dataclasses.replace(walker.walker.fall,
                                                                                 min_hip_height=0.99))
    with pytest.raises(ConfigError, match="hip starts 0.985 m above the stance foot"):
        check_start_standing(walker)
