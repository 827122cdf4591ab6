"""Every YAML snippet fel prints in its errors and hints parses as YAML (``yaml.safe_load``): the snippets quoted in
the fix texts of the errors that a set of bad configs raise (``fel check``'s stderr), and the patch that
``fel check --suggest-gains`` prints. A snippet is a single-quoted text with ``key: value`` in it."""

import copy
import re
from pathlib import Path

import pytest
import yaml

from fel.cli import main

ROOT = Path(__file__).resolve().parent.parent
SNIPPET = re.compile(r"'([^'\n]*: [^'\n]*)'")  # 'key: value ...' quoted in a message or a fix


def _arm() -> dict:
    data = yaml.safe_load((ROOT / "configs" / "arm.yaml").read_text())
    data["robot"]["urdf"] = str((ROOT / "robots" / "two_link_arm.urdf").resolve())
    return data


def _biped() -> dict:
    data = yaml.safe_load((ROOT / "configs" / "biped.yaml").read_text())
    data["robot"]["urdf"] = str((ROOT / "configs" / data["robot"]["urdf"]).resolve())
    return data


def _drop(path: str):
    def change(data: dict) -> None:
        *parents, last = path.split(".")
        for key in parents:
            data = data[key]
        del data[last]
    return change


def _put(path: str, value):
    def change(data: dict) -> None:
        *parents, last = path.split(".")
        for key in parents:
            data = data.setdefault(key, {})
        data[last] = value
    return change


BAD_CONFIGS = {  # name: (config, change); each must be refused with a YAML snippet in its message or fix
    "a joint without a role": (_arm, _drop("joints.shoulder")),
    "no init": (_arm, _drop("joints.elbow.init")),
    "two inits": (_arm, _put("joints.elbow.init", {"random": {"std": 0.3}, "constant": {"baseline": 0.0}})),
    "an imitation without a demonstration": (_arm, _put("joints.shoulder.init", {"imitate": {}})),
    "a stabilizing joint without a target": (_arm, _drop("joints.elbow.target")),
    "a tracking joint with a target": (_arm, _put("joints.shoulder.target", {"angle": 0.0})),
    "no joints": (_arm, _put("joints", {})),
    "nothing learns": (_arm, _put("joints.elbow.learn", False)),
    "model bodies not a list": (_arm, _put("learning.model", {"learn": True, "bodies": "upper_link"})),
    "plant changes not a list": (_arm, _put("plant", {"changes": {"cycle": 3}})),
    "plant mass scale not a mapping": (_arm, _put("plant", {"mass_scale": 1.3})),
    "a walker without legs": (_biped, _drop("walker.legs")),
    "a walker without a base": (_biped, _drop("walker.base")),
    "a walker's slope changes not a list": (_biped, _put("walker.changes", 3)),
}


def snippets(text: str) -> list[str]:
    return SNIPPET.findall(text)


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_the_yaml_snippets_of_errors_and_hints_parse(name, tmp_path, capsys):
    make, change = BAD_CONFIGS[name]
    data = copy.deepcopy(make())
    change(data)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["check", str(path)]) == 2
    printed = capsys.readouterr().err
    found = snippets(printed)
    assert found, f"no YAML snippet in: {printed}"
    for snippet in found:
        try:
            yaml.safe_load(snippet)
        except yaml.YAMLError as exc:
            pytest.fail(f"{name}: the printed snippet {snippet!r} is not YAML ({exc})")


def test_the_missing_role_hint_is_the_yaml_it_means(tmp_path, capsys):
    """The hint of a joint without a role (fel/check/roles.py) once kept doubled braces: four closing braces."""
    data = _arm()
    del data["joints"]["shoulder"]
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["check", str(path)]) == 2
    hint = [yaml.safe_load(s) for s in snippets(capsys.readouterr().err) if s.startswith("shoulder:")]
    assert hint == [{"shoulder": {"role": "track", "kp": 10, "kd": 1, "init": {"constant": {"baseline": 0.0}}}}]


def test_the_suggested_gains_patch_parses(tmp_path, capsys):
    """``fel check --suggest-gains``'s patch, the indented ``joints:`` block it prints, is YAML with a kp and kd per
    joint."""
    assert main(["check", str(ROOT / "configs" / "arm.yaml"), "--suggest-gains"]) in (0, 2)
    out = capsys.readouterr().out
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "joints:")
    block = [lines[start]]
    for line in lines[start + 1:]:
        if not line.startswith("  "):
            break
        block.append(line)
    patch = yaml.safe_load("\n".join(block))
    assert all({"kp", "kd"} <= set(gains) for gains in patch["joints"].values())
