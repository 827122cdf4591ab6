"""The input files of tests/test_fuzz.py (demonstration CSVs, URDFs), each drawn with the exit code it must give.

An :class:`Expect` is what a drawn case must do: ``names`` non-empty: it is invalid, exits 2 and the message names one
of them; empty: it is valid and exits 0 or 1 as the run folder's statuses say (:func:`check_exit`), except that a
check of the dynamics that cannot be decided up front (``dynamics``: the sampled loop's gain check, a mass matrix
that is singular in floating point) may refuse it with exit 2 and its own message.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from fel.experiment.result import PASSING

ROOT = Path(__file__).resolve().parent.parent.parent
ARM_URDF = (ROOT / "robots" / "two_link_arm.urdf").read_text()
GAIN_CHECK = "sampled closed loop of the PD roles"  # fel.check.sampled_loop / periodic: exit 2 naming "joints..."
SINGULAR = "the mass matrix is singular"  # fel.model.robot: exit 2 naming the URDF


@dataclass(frozen=True)
class Expect:
    """What a drawn case must do: ``names``: invalid, exit 2 naming one of them; else valid (see the module)."""

    names: tuple[str, ...] = ()
    dynamics: tuple[str, ...] = ()  # valid: exit 2 allowed only with one of these phrases in the message
    why: str = ""  # for the assertion message


def expect_exit(out: Path, code: int, err: str, broken: list[str]) -> None:
    """The exit code the classification says: 2 naming a broken key, else the run's own (0 when every seed's
    status passes, 1 otherwise, from the run folder ``out``'s summary.json)."""
    if broken:
        assert code == 2, f"expected exit 2 for {broken}, got {code}: {err}"
        assert any(key.split(".")[-1] in err for key in broken), f"the message names none of {broken}: {err}"
        return
    statuses = json.loads((out / "summary.json").read_text())["status"]
    assert code == (0 if all(s in PASSING for s in statuses) else 1), f"exit {code} for {statuses}: {err}"


def check_exit(out: Path, code: int, err: str, expect: Expect) -> None:
    """``expect`` held by a run's exit ``code`` and stderr ``err`` (the run folder ``out`` on 0 or 1)."""
    if expect.names:
        assert code == 2, f"expected exit 2 naming {expect.names} ({expect.why}), got {code}: {err}"
        assert any(name in err for name in expect.names), f"the message names none of {expect.names}: {err}"
    elif code == 2 and expect.dynamics:
        assert any(phrase in err for phrase in expect.dynamics), f"valid ({expect.why}) but refused: {err}"
    else:
        assert code != 2, f"valid ({expect.why}) but refused: {err}"
        expect_exit(out, code, err, [])


# ---------------------------------------------------------------------------------------- demonstration CSVs

CELLS = ["nan", "inf", "-inf", "", "abc", "1e400", "0x10", " 1 ", "1,5", '"2"']


def csv_cells(draw, rows: int) -> list[list[str]]:
    """A demonstration table 't,joint' of ``rows`` samples at 0.05 s of a 0.3 rad sine, with 0-2 cells replaced
    and perhaps one row given an extra cell."""
    table = [["t", "joint"]] + [[f"{k * 0.05:.6f}", f"{0.3 * math.sin(k * 0.5):.6f}"] for k in range(rows)]
    for _ in range(draw(st.integers(0, 2))):
        r = draw(st.integers(0, len(table) - 1))
        table[r][draw(st.integers(0, 1))] = draw(st.sampled_from(CELLS))
    if draw(st.booleans()) and len(table) > 2:
        table[draw(st.integers(1, len(table) - 1))].append("9")
    return table


def csv_problem(content: bytes) -> str | None:
    """Why the demonstration CSV ``content`` is refused, or None: the format of
    fel.primitive.demonstration.read_csv_columns's docstring (UTF-8 text, a header with 't' and 'joint', every
    non-blank row one cell per header column, 't' and 'joint' finite numbers) and at least 8 samples uniformly
    spaced in time (to 1e-6 of the step)."""
    if b"\0" in content:
        return "binary"
    try:
        text = content.decode("utf-8-sig")
    except UnicodeDecodeError:
        return "not UTF-8"
    rows = [row for row in csv.reader(io.StringIO(text)) if any(cell.strip() for cell in row)]
    if not rows:
        return "empty"
    header = [cell.strip() for cell in rows[0]]
    if "t" not in header or "joint" not in header:
        return f"header {header}"
    columns = [header.index("t"), header.index("joint")]
    values = []
    for row in rows[1:]:
        if len(row) != len(header):
            return f"a row of {len(row)} cells"
        try:
            numbers = [float(row[c].strip()) for c in columns]
        except ValueError:
            return f"row {row}"
        if not all(math.isfinite(x) for x in numbers):
            return f"row {row}"
        values.append(numbers)
    t = np.array([v[0] for v in values])
    steps = np.diff(t)
    if len(t) < 8 or (steps <= 0).any() or np.ptp(steps) > 1e-6 * max(1.0, steps.mean()):
        return f"{len(t)} samples, not uniform in time"
    return None


@st.composite
def csv_files(draw) -> tuple[bytes, Expect]:
    """A demonstration CSV and what it must do: invalid, exit 2 naming demo.csv; valid, the run's own code. A valid
    one with the period estimated from it (``primitive.period: null``) may also be refused by the estimate (a
    demonstration too short to show one period: no oscillation, or fewer than 8 control steps per period), naming
    its key: the period is found by Fourier analysis, not decided here."""
    kind = draw(st.integers(0, 5))
    if kind == 0:
        content = draw(st.binary(max_size=64))
    elif kind == 1:
        content = draw(st.text(max_size=60)).encode("utf-8", "surrogatepass")
    else:
        table = csv_cells(draw, draw(st.one_of(st.integers(0, 90), st.integers(26, 90))))
        content = "\n".join(",".join(row) for row in table).encode()
    problem = csv_problem(content)
    if problem:
        return content, Expect(names=("demo.csv",), why=problem)
    return content, Expect(why="a valid demonstration")


# ---------------------------------------------------------------------------------------------------- URDFs

LINKS = ("lower_link", "upper_link")
JOINTS = ("shoulder", "elbow")
ORIGINAL = {"mass": "1.0", "ixx": "0.0002", "ixy": "0", "iyy": "0.08333333333", "izz": "0.08333333333",
            "type": "revolute", "lower": "-6.2832", "upper": "6.2832", "effort": "500"}
LINK_FIELDS, JOINT_FIELDS = ("mass", "ixx", "ixy", "iyy"), ("type", "lower", "upper", "effort")
URDF_VALUES = ["nan", "inf", "-1", "0", "1e308", "abc", "", "mimic", "fixed", "prismatic", "continuous", "0.5",
               "-0.5", "3", "-3"]
TYPES = {"revolute", "continuous", "prismatic", "fixed", "mimic"}  # "mimic": revolute, mimicking the shoulder


def render_urdf(fields: dict[tuple[str, str], str]) -> str:
    """The arm's URDF with ``fields`` ((link or joint, attribute): text) put in."""
    def element(match: re.Match) -> str:
        block, name = match.group(0), match.group(2)
        for (owner, key), value in fields.items():
            if owner != name:
                continue
            if key == "mass":
                block = block.replace('<mass value="1.0"/>', f'<mass value="{value}"/>')
            elif key == "type":
                typed = 'type="revolute"><mimic joint="shoulder"/' if value == "mimic" else f'type="{value}"'
                block = block.replace('type="revolute"', typed, 1)
            else:
                block = re.sub(rf'{key}="[^"]*"', f'{key}="{value}"', block, count=1)
        return block
    return re.sub(r'<(link|joint) name="(\w+)"(?: [^>/]*)?>.*?</\1>', element, ARM_URDF, flags=re.DOTALL)


def _number(text: str) -> float | None:
    """``text`` as Python's float reads it (the URDF checks' reading), or None."""
    try:
        return float(text)
    except ValueError:
        return None


def _link_valid(get) -> bool:
    """A physical inertial: a finite mass > 0 (the inertia izz is never 0 here) and a finite symmetric inertia
    matrix with no principal moment below -1e-9 of the largest (positive semi-definite)."""
    numbers = [_number(get(k)) for k in ("mass", "ixx", "ixy", "iyy", "izz")]
    if any(x is None or not math.isfinite(x) for x in numbers):
        return False
    mass, ixx, ixy, iyy, izz = numbers
    with np.errstate(over="ignore", invalid="ignore"):
        moments = np.linalg.eigvalsh(np.array([[ixx, ixy, 0.0], [ixy, iyy, 0.0], [0.0, 0.0, izz]]))
        return bool(mass > 0 and not moments.min() < -1e-9 * np.abs(moments).max())


def urdf_expect(fields: dict[tuple[str, str], str], truncated: bool) -> Expect:
    """What the URDF of ``fields`` (truncated before ``</robot>``, or not) must do.

    Invalid, naming robot.urdf: malformed XML; a mass or inertia that is not a finite number, a mass <= 0 (mass 0
    with the untouched izz > 0 is "inertia but no mass"), a negative principal moment; a limit that is not a finite
    number, lower > upper; an effort that is not a finite number or negative (urdfdom's min_effort > max_effort);
    an unknown joint type. Invalid, naming the joint's config key (the file is fine, the config does not fit it): a
    fixed joint (no degree of freedom to control), an effort 0 (unactuated), a prismatic elbow (its stabilized
    world angle does not depend on it). Valid otherwise; an edited mass, inertia or joint type changes the dynamics,
    so the gain check or the mass matrix's conditioning may refuse it (``Expect.dynamics``)."""
    def get(owner: str, key: str) -> str:
        return fields.get((owner, key), ORIGINAL[key])

    file_problems = ["truncated"] if truncated else []
    file_problems += [f"{link} inertial" for link in LINKS if not _link_valid(lambda k, link=link: get(link, k))]
    for joint in JOINTS:
        lower, upper, effort = (_number(get(joint, k)) for k in ("lower", "upper", "effort"))
        if lower is None or upper is None or not math.isfinite(lower) or not math.isfinite(upper) or lower > upper:
            file_problems.append(f"{joint} limits")
        if effort is None or not math.isfinite(effort) or effort < 0:
            file_problems.append(f"{joint} effort")
        if get(joint, "type") not in TYPES:
            file_problems.append(f"{joint} type")
    if file_problems:
        return Expect(names=("robot.urdf",), why=", ".join(file_problems))
    config_problems = [f"joints.{j}" for j in JOINTS if get(j, "type") == "fixed" or _number(get(j, "effort")) == 0]
    config_problems += ["joints.elbow"] if get("elbow", "type") == "prismatic" else []
    if config_problems:
        return Expect(names=tuple(config_problems), why="the config does not fit the URDF")
    dynamics = any(key in ("mass", "ixx", "ixy", "iyy", "type") for _, key in fields)
    return Expect(dynamics=(GAIN_CHECK, SINGULAR) if dynamics else (), why=f"a valid URDF {fields}")


@st.composite
def urdf_texts(draw) -> tuple[str, Expect]:
    """The arm's URDF with 1-3 attributes of its links and joints changed, 1 in 6 of them cut short."""
    fields: dict[tuple[str, str], str] = {}
    for _ in range(draw(st.integers(1, 3))):
        owner, keys = draw(st.sampled_from([(LINKS, LINK_FIELDS), (JOINTS, JOINT_FIELDS)]))
        key = (draw(st.sampled_from(owner)), draw(st.sampled_from(keys)))
        fields[key] = draw(st.one_of(st.sampled_from(URDF_VALUES), st.floats(-1e3, 1e3).map(repr)))
    text = render_urdf(fields)
    if draw(st.integers(0, 5)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    return text, urdf_expect(fields, "</robot>" not in text)


# -------------------------------------------------------------------------------------------------- walkers

def wild_number(value) -> float | None:
    """``value`` as a config number (fel.config.reader.Reader.to_float: an int or float, or a string of arithmetic;
    not a bool), or None. Strings: an ASCII float literal, or the two expressions of ``wild``'s samples that are
    numbers ('pi/2', '2*pi'); ``wild``'s other strings are not numbers, nor is random text that float() refuses."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            return None
    if isinstance(value, str):
        if value.strip() in ("pi/2", "2*pi"):
            return {"pi/2": math.pi / 2, "2*pi": 2 * math.pi}[value.strip()]
        if value.isascii():
            try:
                return float(value.strip())
            except ValueError:
                return None
    return None


def _positive(value) -> bool:
    number = wild_number(value)
    return number is not None and math.isfinite(number) and number > 0


WALKER_CHOICES = {"walker.first_stance": ("left", "right"), "walker.contact.solver": ("kkt", "proximal"),
                  "walker.contact.impact": ("plastic", "relabel"), "walker.stabilizer.kind": ("pd", "lqr"),
                  "joints.torso.role": ("stabilize",), "learning.update": ("per_cycle",)}


def walker_expect(key: str, value) -> Expect:
    """What one edit of the biped (``key``: one of test_fuzz.WALKER_PATHS, ``value``: drawn from ``wild``) must do,
    from fel/config/walker.py's keys: invalid, exit 2 naming ``key`` (or the section it leaves incomplete), or
    valid. None means the default for walker.fall.min_hip_height (the legs' height), walker.push and
    walker.stabilizer (none, pd) and robot.root_joint (none, as biped.yaml): those are valid; None elsewhere is
    refused. A valid gain (joints.stance.kp), actuator row or fall threshold changes the walk: exit 0 or 1 as the
    statuses say, or the gain check's refusal."""
    invalid = Expect(names=(key,), why=f"{key}: {value!r}")
    if key in WALKER_CHOICES:  # the only valid wild values would be these strings (learning.update's online is
        return Expect(why=f"{key}: {value!r}") if value in WALKER_CHOICES[key] else invalid  # refused: rest_below)
    if key in ("walker.push", "walker.stabilizer", "robot.root_joint"):
        return Expect(why=f"{key}: None, the default") if value is None else invalid
    if key.startswith("walker.push."):  # a push of this one key: the other two are missing
        return Expect(names=("walker.push",), why=f"{key} alone")
    if key == "walker.fall.min_hip_height":
        ok = value is None or _positive(value)
        return Expect(dynamics=(GAIN_CHECK,), why=f"{key}: {value!r}") if ok else invalid
    if key in ("walker.fall.max_torso_angle", "joints.stance.kp"):
        return Expect(dynamics=(GAIN_CHECK,), why=f"{key}: {value!r}") if _positive(value) else invalid
    if key.startswith("walker.actuators."):  # a row of T other than biped.yaml's breaks B_theta T = I, which the
        if not (isinstance(value, list) and len(value) == 3):  # per-cycle rule's cycle model needs (learning.update)
            return invalid
        same = value == {"walker.actuators.stance_ankle": [1, 1, 1], "walker.actuators.swing_hip": [0, 1, 0]}[key]
        return Expect(why=f"{key}: {value!r}") if same else Expect(names=("learning.update",), why=f"{key}: {value}")
    if key == "walker" and value is None:  # no walker section: the config's angles are no joints of the URDF
        return Expect(names=("joints.stance", "joints.swing", "joints.torso"), why="walker: null")
    # the URDF's joint and frame names (no wild value is one), walker.bogus (unknown key), walker (not a mapping),
    # learning.method (fel or ilc, and ilc has no walker)
    return invalid


@st.composite
def walker_edits(draw, paths: list[str], plausible, wild) -> list[tuple[str, object, Expect]]:
    """0-2 edits of the biped on keys of which none is within another, each ``(key, value, Expect)``: from
    ``plausible`` (valid ``(key, value)`` pairs) or a ``wild`` value on one of ``paths``."""
    edits: list[tuple[str, object, Expect]] = []
    for _ in range(draw(st.integers(0, 2))):
        if draw(st.booleans()):
            key, value = draw(plausible)
            expect = Expect(dynamics=(GAIN_CHECK,), why=f"plausible {key}: {value!r}")
        else:
            key, value = draw(st.sampled_from(paths)), draw(wild)
            expect = walker_expect(key, value)
        if all(not (k == key or k.startswith(key + ".") or key.startswith(k + ".")) for k, _, _ in edits):
            edits.append((key, value, expect))
    return edits


def combine(expects: list[Expect]) -> Expect:
    """The expectation of several edits: invalid, naming any invalid edit's names, if one is; else valid."""
    invalid = [e for e in expects if e.names]
    if invalid:
        return Expect(names=tuple(n for e in invalid for n in e.names), why="; ".join(e.why for e in invalid))
    return Expect(dynamics=tuple({d for e in expects for d in e.dynamics}), why="; ".join(e.why for e in expects))
