"""docs/add-your-walker.md stays true: its URDF blocks are elements of tests/support/kneed_walker.urdf (less their
``<visual>``), its YAML blocks pieces of tests/support/kneed_walker.yaml, and each ``$ fel ...`` command of its
console blocks prints exactly the lines shown. The refused commands fail before the walker's orbit (fast); the one
that builds it (10 s) is slow."""

from __future__ import annotations

import re
import shlex
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from fel.cli import main
from fel.config.core import load_config

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "add-your-walker.md"
URDF = ROOT / "tests" / "support" / "kneed_walker.urdf"
CONFIG = ROOT / "tests" / "support" / "kneed_walker.yaml"
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)


def blocks(language: str) -> list[str]:
    return [body for lang, body in BLOCK.findall(PAGE.read_text(encoding="utf-8")) if lang == language]


def _shape(element: ET.Element):
    """An element as nested tuples (tag, attributes, text, children), ``<visual>`` left out."""
    return (element.tag, sorted(element.attrib.items()), (element.text or "").strip(),
            [_shape(child) for child in element if child.tag != "visual"])


def _subset(piece, whole, path: str = "") -> None:
    if isinstance(piece, dict):
        assert isinstance(whole, dict), path
        for key, value in piece.items():
            assert key in whole, f"{path}.{key} is not in {CONFIG.name}"
            _subset(value, whole[key], f"{path}.{key}")
    else:
        assert piece == whole, f"{path}: {piece!r} in the page, {whole!r} in {CONFIG.name}"


def test_the_pages_urdf_blocks_are_the_kneed_walkers():
    urdf = ET.parse(URDF).getroot()
    found = 0
    for body in blocks("xml"):
        for element in ET.fromstring(f"<robot>{body}</robot>"):
            match = urdf.find(f"{element.tag}[@name='{element.get('name')}']")
            assert match is not None, f"{element.tag} {element.get('name')} is not in {URDF.name}"
            assert _shape(element) == _shape(match), element.get("name")
            found += 1
    assert found >= 12


def test_the_pages_yaml_blocks_are_pieces_of_the_kneed_walkers_config():
    assert load_config(CONFIG).walker is not None  # the whole config loads
    config = yaml.safe_load(CONFIG.read_text())
    pieces = blocks("yaml")
    assert len(pieces) >= 6
    for body in pieces:
        _subset(yaml.safe_load(body), config)


def _commands() -> list:
    found = []
    for body in blocks("console"):
        for chunk in re.split(r"^\$ ", body, flags=re.M)[1:]:
            command, *expected = chunk.rstrip("\n").split("\n")
            refused = any(line.startswith("error:") for line in expected)
            found.append(pytest.param(command, expected, id=command,
                                      marks=() if refused else pytest.mark.slow))
    return found


@pytest.mark.parametrize(("command", "expected"), _commands())
def test_the_pages_commands_print_what_it_shows(command, expected, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    words = shlex.split(command)
    assert words[0] == "fel"
    code = main(words[1:])
    captured = capsys.readouterr()
    assert code == (2 if expected[0].startswith("error:") else 0)
    assert (captured.out + captured.err).splitlines() == expected
