"""The documentation stays true to itself and to the code.

- every relative link in README.md and docs/*.md reaches a file, and its ``#anchor`` a heading of that file;
- every key the config parsers accept is named in docs/configuration.md (the key list is read from the parsers);
- README.md stays short (under 15,000 bytes), and its Quick start block holds exactly the two commands CI runs.
"""

import ast
import inspect
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
QUICK_START = ["pip install . && fel run configs/arm.yaml", "pip install '.[test]' && pytest"]

FENCE = re.compile(r"^\s{0,3}(```|~~~)")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
INLINE_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^()\s<>]*)>?(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M)


# --------------------------------------------------------------------------------------------------------------------
# Markdown, as far as the checks need it


def _prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lowercase, punctuation except '-' and spaces dropped, spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading keeps its text
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings; a repeated heading gets -1, -2, ... as on GitHub."""
    found: set[str] = set()
    repeats: dict[str, int] = {}
    for line in _prose_lines(path.read_text(encoding="utf-8")):
        match = HEADING.match(line)
        if not match:
            continue
        base = slug(match.group(2))
        count = repeats.get(base, 0)
        repeats[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def links(path: Path) -> list[str]:
    """The link targets of a Markdown file, outside code blocks and code spans."""
    prose = "\n".join(_prose_lines(path.read_text(encoding="utf-8")))
    prose = CODE_SPAN.sub("code", prose)
    return INLINE_LINK.findall(prose) + REFERENCE_LINK.findall(prose)


def code_spans(path: Path) -> list[str]:
    """The inline code spans of a Markdown file (outside fenced blocks), stripped."""
    prose = "\n".join(_prose_lines(path.read_text(encoding="utf-8")))
    return [match.group(2).strip() for match in CODE_SPAN.finditer(prose)]


def test_slug_is_githubs():
    assert slug("5. The impact: plastic by default, the paper's relabeling measured") == \
        "5-the-impact-plastic-by-default-the-papers-relabeling-measured"
    assert slug("### `joints.<name>.init`".lstrip("# ")) == "jointsnameinit"
    assert slug("`fel view RUN_DIR`: a live meshcat server") == "fel-view-run_dir-a-live-meshcat-server"
    assert slug("Reproducing the paper's arm (Sec. III-A, Figs. 3 and 4a)") == \
        "reproducing-the-papers-arm-sec-iii-a-figs-3-and-4a"


# --------------------------------------------------------------------------------------------------------------------
# a. Relative links resolve


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc):
    broken = []
    for target in links(doc):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http(s), mailto: not checked
            continue
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / file_part).resolve() if file_part else doc
        if not dest.exists():
            broken.append(f"{target}: {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest} does not exist")
            continue
        if anchor:
            if dest.suffix != ".md" or not dest.is_file():
                broken.append(f"{target}: an anchor into {dest.name}, which is not a Markdown file")
            elif anchor not in anchors(dest):
                broken.append(f"{target}: no heading with the anchor #{anchor} in {dest.relative_to(ROOT)}")
    assert not broken, f"{doc.relative_to(ROOT)} has broken links:\n  " + "\n  ".join(broken)


# --------------------------------------------------------------------------------------------------------------------
# b. Every config key is in the reference


def _mapping_calls(module) -> list[tuple[Path, int, int]]:
    """The ``*.mapping(...)`` calls in a module's source: (file, first line, last line)."""
    path = Path(module.__file__).resolve()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [(path, node.lineno, node.end_lineno) for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "mapping"]


def _extra_configs(tmp_path: Path) -> list[Path]:
    """Configs for the parsers no shipped config reaches: a demonstration read from a CSV file, a plant section."""
    csv = tmp_path / "demo.csv"
    csv.write_text("t,shoulder\n" + "".join(f"{k / 10},{1.5 + 0.1 * (k % 5)}\n" for k in range(20)))
    urdf = (ROOT / "robots" / "two_link_arm.urdf").as_posix()
    config = tmp_path / "csv_demo.yaml"
    config.write_text(f"""\
robot: {{urdf: "{urdf}"}}
joints:
  shoulder: {{role: track, kp: 100.0, kd: 10.0, init: {{imitate: {{csv: {{path: demo.csv, column: shoulder}}}}}}}}
  elbow:
    role: stabilize
    target: {{frame: upper_link, axis: [0, -1, 0], angle: pi/2}}
    kp: 50.0
    kd: 10.0
    init: {{random: {{std: 0.3}}}}
    learn: true
""")
    plant = tmp_path / "plant.yaml"  # every key of the plant: section (no shipped config has one)
    plant.write_text(config.read_text() + """\
plant:
  engine: pinocchio
  mass_scale: {"*": 1.0}
  payload: {frame: upper_link, mass: 0.1, com: [1, 0, 0]}
  friction: {"*": {viscous: 0.01, coulomb: 0.0}}
  friction_smoothing: 0.01
  latency_steps: 0
  noise: {q_std: 0.0, v_std: 0.0}
  changes: [{cycle: 1, payload: null, friction: {elbow: {viscous: 0.02}}, mass_scale: {upper_link: 1.1}}]
""")
    walker = tmp_path / "walker_changes.yaml"  # the walker's changes list (no shipped config has one)
    data = yaml.safe_load((ROOT / "configs" / "biped_hip_only.yaml").read_text())
    data["robot"]["urdf"] = (ROOT / "robots" / "planar_biped.urdf").as_posix()
    data["walker"]["changes"] = [{"time": 30.0, "slope": 0.05}]
    data["walker"]["stabilizer"]["identify_slope"] = {"window_steps": 40, "tolerance": 3e-4, "max_change": 0.05}
    walker.write_text(yaml.safe_dump(data))
    return [config, plant, walker]


def schema_keys(tmp_path: Path, monkeypatch) -> set[str]:
    """Every dotted key the parsers accept, read off ``Reader.mapping(value, key, allowed)`` while every shipped
    config (and the extra ones) loads. Joint names become ``<name>``, ``plant.changes[i]`` ``plant.changes``."""
    import fel.config.core as config
    import fel.config.joints as joints_config
    import fel.config.plant as plant_config
    import fel.config.reader
    import fel.config.walker as walker_config

    original = fel.config.reader.Reader.mapping
    recorded: set[tuple[str, tuple[str, ...]]] = set()
    reached: set[tuple[Path, int]] = set()

    def recording(self, value, key, allowed):
        caller = inspect.currentframe().f_back
        reached.add((Path(caller.f_code.co_filename).resolve(), caller.f_lineno))
        recorded.add((key, tuple(allowed)))
        return original(self, value, key, allowed)

    monkeypatch.setattr(fel.config.reader.Reader, "mapping", recording)
    for path in [*sorted((ROOT / "configs").glob("*.yaml")), *_extra_configs(tmp_path)]:
        config.load_config(path)

    calls = (_mapping_calls(config) + _mapping_calls(joints_config) + _mapping_calls(walker_config)
             + _mapping_calls(plant_config))
    assert calls, "found no Reader.mapping(...) calls in fel/config/core.py, joints.py, walker.py and plant.py"
    unreached = [f"{path.relative_to(ROOT)}:{first}" for path, first, last in calls
                 if not any(p == path and first <= line <= last for p, line in reached)]
    assert not unreached, ("no config reaches these mapping() calls, so their keys are not checked; add a config that "
                           "does to _extra_configs in tests/test_docs.py: " + ", ".join(unreached))

    keys = set()
    for key, allowed in recorded:
        for name in allowed:
            dotted = f"{key}.{name}" if key else name
            dotted = re.sub(r"^plant\.changes\[\d+\]", "plant.changes", dotted)
            dotted = re.sub(r"\.friction\.[^.]+", ".friction.<name>", dotted)
            keys.add(re.sub(r"^joints\.[^.]+", "joints.<name>", dotted))
    return keys


def documented(key: str, spans: list[str]) -> bool:
    """A key is documented when a code span starts with it or with a dotted tail of it ending in its leaf name
    (``learning.step.eta``, ``step.eta`` or ``eta``; also ``eta: 0.5``), not followed by more of a name. A mapping
    is also documented by its sub-keys (``step.rule`` names ``learning.step``)."""
    parts = key.split(".")
    tails = [".".join(parts[i:]) for i in range(len(parts))]
    return any(span.startswith(tail) and not re.match(r"\w", span[len(tail):len(tail) + 1])
               for span in spans for tail in tails)


def test_every_config_key_is_in_the_reference(tmp_path, monkeypatch):
    keys = schema_keys(tmp_path, monkeypatch)
    assert {"name", "joints.<name>.kd", "walker.fall.max_torso_angle"} <= keys  # the recording works
    spans = code_spans(ROOT / "docs" / "configuration.md")
    missing = sorted(key for key in keys if not documented(key, spans))
    assert not missing, ("docs/configuration.md does not name these config keys in backticks: "
                         + ", ".join(missing))


# --------------------------------------------------------------------------------------------------------------------
# c, d. The README


def test_readme_is_short():
    size = (ROOT / "README.md").stat().st_size
    assert size < 15_000, f"README.md is {size} bytes; move detail into docs/ (limit 15,000)"


def test_quick_start_block_holds_the_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert "## Quick start" in lines, "README.md has no '## Quick start' section"
    start = lines.index("## Quick start") + 1
    end = next((i for i in range(start, len(lines)) if re.match(r"^#{1,2}\s", lines[i])), len(lines))
    fences = [i for i in range(start, end) if FENCE.match(lines[i])]
    assert len(fences) >= 2, "the Quick start section has no code block"
    block = [line.rstrip() for line in lines[fences[0] + 1:fences[1]]]
    assert block == QUICK_START, f"the Quick start block must hold exactly {QUICK_START}, has {block}"


def test_every_promise_in_errors_md_names_a_test_that_exists():
    """docs/errors.md states each promise about errors and run folders with the test that checks it: every test it
    names must exist (a renamed or deleted test would leave a promise unchecked)."""
    text = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`(test_\w+)`", text))
    files = set(re.findall(r"`(tests/test_\w+\.py)`", text))
    assert len(named) >= 10 and files
    defined = {node.name for path in (ROOT / "tests").glob("test_*.py")
               for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))) if isinstance(node, ast.FunctionDef)}
    assert named <= defined, f"docs/errors.md names tests that do not exist: {sorted(named - defined)}"
    assert all((ROOT / f).is_file() for f in files), files
