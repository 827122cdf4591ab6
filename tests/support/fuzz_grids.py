"""The sweep grids of tests/test_fuzz.py, each drawn with the exit code it must give (an :class:`Expect`).

A grid is 1-2 ``--grid KEY=V1,V2`` options and perhaps one ``--set``, each drawn as valid, invalid (a value its key
refuses, a key that is no config path) or malformed, and classified by the order in which ``fel sweep`` checks them
(fel/cli.py command_sweep, fel/sweeps/grid.py parse_grid and check_grid, fel/sweeps/sweep.py plan_points): the first
stage that finds a problem refuses with exit 2 and names it, and only it:

1. ``--batch 0``: "error: --batch".
2. parse_grid: an option without '=', an empty key ('=3'), an empty value ('k=', 'k=3,', 'k=3,,4'), a key given
   twice (the same text, stripped): "error: --grid".
3. check_grid: a key of no parts ('.'), two keys of which one holds the other as --set reads them (empty parts
   dropped: 'joints..elbow.kd' is 'joints.elbow.kd'; 'joints.elbow' holds 'joints.elbow.kd'): "error: --grid"; else
   a --set key inside a grid key: "error: --set".
4. the points, each validated as a config: a value its key refuses or a key that is no config path: the message
   names the key (``config.yaml: KEY``; 'bogus.key' is named 'bogus', the first part fel does not know).
5. the destination: a file or a folder of the user's at --out: "error: output path/folder OUT".

Drawn apart, two options rarely share a key and a --set rarely falls inside one: one grid in four of two options is
a pair on related keys (``RELATED``), and one --set in three is on a gridded key or a key inside one.

A grid without a problem runs: exit 0 if every seed of every point (sweep.csv's status column) is ``ok`` or
``still learning``, else 1 (docs/errors.md). ``run.seed`` and ``name`` are valid grid keys (fel does not refuse
them). The valid gains are a product that the sampled loop at 40 Hz accepts in every combination (elbow kd 0.5-6,
kp 5-80 are accepted alone; kd 10 or 0 and kp 4 are refused, kd 0.5 with kp 80 too: so kept to the middle).
"""

from __future__ import annotations

import yaml
from hypothesis import strategies as st

from tests.support.fuzz_inputs import Expect


def text(value) -> str:
    """A value as --set and --grid take it (YAML, one line)."""
    return yaml.safe_dump(value, default_flow_style=True).strip()


def _parts(key: str) -> tuple[str, ...]:
    return tuple(p for p in key.strip().split(".") if p)


def valid_values(plausible: dict) -> dict[str, st.SearchStrategy[str]]:
    """Each key's valid value texts: test_fuzz's ``plausible`` (its gains aside) and grid keys of their own."""
    values = {key: strategy.map(text) for key, strategy in plausible.items() if key != "joints.elbow.kp"}
    values.update({
        "joints.elbow.kd": st.sampled_from(["3", "4", "5.5", "pi + 1"]),
        "joints.elbow.kp": st.sampled_from(["20", "40", "2*15"]),
        "joints.shoulder.kd": st.sampled_from(["4", "6"]),
        "learning.step.eta": st.sampled_from(["0.5", "1", "pi/4"]),
        "learning.step": st.sampled_from(["null", "{rule: normalized}", "{rule: normalized, eta: 0.5}"]),
        "run.seed": st.sampled_from(["0", "7", "4294967295"]),
        "name": st.sampled_from(["a", "b", "'x,y'"]),
    })
    return values


def invalid_values(invalid: dict) -> dict[str, list[str]]:
    """Each key's refused value texts: test_fuzz's ``INVALID`` and some only a grid's text can hold."""
    values = {key: [text(v) for v in vs] for key, vs in invalid.items()}
    values["joints.elbow.kd"] = values["joints.elbow.kd"] + ["null", "[1, 2]", "1e400", "'a,b'", "[", "3=4",
                                                             "'3'x"]
    values["joints.elbow"] = ["{kp: 40, kd: 4}", "null", "3"]  # joints.elbow.role missing; not a mapping
    values["learning.step.eta"] = ["0", "-1", "x"]
    return values


SPELLINGS = {"joints.elbow.kd": ["joints.elbow.kd", " joints.elbow.kd", "joints..elbow.kd", "joints.elbow.kd."]}


@st.composite
def grid_option(draw, valid: dict, invalid: dict, unknown: list[str], wild):
    """One --grid option ``(text, parts, stage, name)``: ``stage`` the first check that refuses it (None: valid),
    ``name`` what that refusal names."""
    kind = draw(st.sampled_from(["valid"] * 5 + ["invalid", "unknown", "malformed"]))
    if kind == "valid":
        key = draw(st.sampled_from(sorted(valid)))
        values = draw(st.lists(valid[key], min_size=1, max_size=2))
        spelled = draw(st.sampled_from(SPELLINGS.get(key, [key])))
        return f"{spelled}={','.join(values)}", _parts(key), None, None
    if kind == "invalid":
        key = draw(st.sampled_from(sorted(invalid)))
        values = [draw(st.sampled_from(invalid[key]))]
        if key in valid and draw(st.booleans()):
            values.insert(draw(st.integers(0, 1)), draw(valid[key]))
        return f"{key}={','.join(values)}", _parts(key), 4, f"config.yaml: {key}"
    if kind == "unknown":  # any value: one (no comma), so that an empty one is told apart
        key = draw(st.sampled_from(unknown + ["bogus.key"]))
        value = draw(wild.map(text).filter(lambda t: "," not in t))
        if not value.strip():
            return f"{key}={value}", _parts(key), 2, "error: --grid"
        return f"{key}={value}", _parts(key), 4, f"config.yaml: {key.split('.')[0] if key == 'bogus.key' else key}"
    form = draw(st.sampled_from(["no-equals", "empty-key", "empty-value", "dot-key"]))
    option = {"no-equals": "joints.elbow.kd", "empty-key": draw(st.sampled_from(["=3,4", " =3", "=="])),
              "empty-value": draw(st.sampled_from(["joints.elbow.kd=", "joints.elbow.kd=3,", "joints.elbow.kd=3,,4",
                                                   "joints.elbow.kd= ,4", "learning.step.rule=normalized,"])),
              "dot-key": draw(st.sampled_from([".=3", "..=3,4"]))}[form]
    return option, (), 3 if form == "dot-key" else 2, "error: --grid"


RELATED = [("joints.elbow.kd=3", "joints..elbow.kd=4"), ("learning.step=null", "learning.step.rule=normalized"),
           ("learning.step.eta=0.5", " learning.step.eta =1"), ("joints.elbow.kd=3,4", "joints.elbow.kd.=5.5"),
           ("learning.step.rule=gauss_newton", "learning.step={rule: normalized}"),
           ("joints.elbow.kd=4", "joints.elbow.kp=40")]


@st.composite
def sweep_grids(draw, valid: dict, invalid: dict, unknown: list[str], wild) -> tuple[list[str], list]:
    """1-2 --grid options (at most 4 points) and 0-1 --set: the arguments and their problems, each ``(stage,
    name)`` (see the module; :func:`grid_expect` makes them an Expect)."""
    options = [draw(grid_option(valid, invalid, unknown, wild)) for _ in range(draw(st.integers(1, 2)))]
    if len(options) == 2 and draw(st.integers(0, 3)) == 0:  # two valid options on related keys (rare if drawn apart)
        options = [(option, _parts(option.partition("=")[0]), None, None) for option in draw(st.sampled_from(RELATED))]
    problems: list[tuple[int, str]] = [(stage, name) for _, _, stage, name in options if stage is not None]
    if len(options) == 2:
        (a, pa, sa, _), (b, pb, sb, _) = options
        if sa in (None, 3, 4) and sb in (None, 3, 4):  # both pass parse_grid's own checks: the same key twice?
            if a.partition("=")[0].strip() == b.partition("=")[0].strip():
                problems.append((2, "error: --grid"))
            elif pa and pb and (pa[:len(pb)] == pb or pb[:len(pa)] == pa):
                problems.append((3, "error: --grid"))
    argv = [item for option in options for item in ("--grid", option[0])]
    if draw(st.booleans()):
        keys = sorted(valid) + sorted(invalid)
        gridded = [k for k in keys if any(parts and _parts(k)[:len(parts)] == parts for _, parts, _, _ in options)]
        key = draw(st.sampled_from(gridded if gridded and draw(st.integers(0, 2)) == 0 else keys))  # inside 1 in 3
        broken = key not in valid or draw(st.integers(0, 3)) == 0
        value = draw(st.sampled_from(invalid[key])) if broken and key in invalid else draw(valid[key])
        argv += ["--set", f"{key}={value}"]
        if broken and key in invalid:
            problems.append((4, f"config.yaml: {key}"))
        if any(parts and _parts(key)[:len(parts)] == parts for _, parts, stage, _ in options if stage in (None, 4)):
            problems.append((3.5, "error: --set"))  # after check_grid's own keys (3), before the points (4)
    return argv, problems


def grid_expect(problems: list[tuple[float, str]], batch: str | None, out_problem: str | None) -> Expect:
    """The Expect of a grid's ``problems`` ((stage, name), see the module), ``--batch`` and the destination's
    problem: exit 2 naming any problem of the first stage that has one; valid if none has."""
    problems = [*problems, *([(1, "error: --batch")] if batch == "0" else []),
                *([(5, out_problem)] if out_problem else [])]
    if not problems:
        return Expect(why="valid: a grid of no problem")
    first = min(stage for stage, _ in problems)
    return Expect(names=tuple(name for stage, name in problems if stage == first), why=f"stage {first}: {problems}")
