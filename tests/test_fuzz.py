"""Fuzzing the command line (Hypothesis): generated configs, --set overrides, demonstration CSVs and URDF
perturbations, run in-process through ``fel.cli.main`` at tiny sizes (1 seed, 2-3 cycles, low control rates).

The property (docs/errors.md): the exit code is 0, 1 or 2; no traceback is printed; exit 2 writes nothing; exit 0 or
1 writes one whole run folder; no file of the user's is touched.

Profiles: ``default`` (derandomized, a fixed number of examples, in every pytest run) and ``ci`` (more examples,
still reproducible); pick one with ``FEL_FUZZ_PROFILE=ci`` (.ci/run does).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fel.cli import main

ROOT = Path(__file__).resolve().parent.parent
ARM = yaml.safe_load((ROOT / "configs" / "arm.yaml").read_text())
ARM_URDF = (ROOT / "robots" / "two_link_arm.urdf").read_text()
RUN_FILES = {".fel-run", "config.yaml", "summary.json", "rollouts.npz", "fig3_forward_trajectory.png",
             "fig4_feedback.png"}

_COMMON = dict(deadline=None, derandomize=True, print_blob=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
settings.register_profile("default", **_COMMON)
settings.register_profile("ci", **_COMMON)
PROFILE = os.environ.get("FEL_FUZZ_PROFILE", "default")
SCALE = {"default": 1, "ci": 10}.get(PROFILE, 1)
settings.load_profile(PROFILE)


def examples(n: int):
    return settings(max_examples=n * SCALE)


# ---------------------------------------------------------------------------------------------------------- property

def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(work: Path, config: Path, extra: list[str], out: Path | None = None) -> int:
    """Run ``fel run CONFIG`` in-process and check the property; returns the exit code."""
    user = work / "user"
    user.mkdir(exist_ok=True)
    (user / "notes.txt").write_text("the user's own file")
    out = out or work / "out"
    before = _snapshot(work)
    outside = set(os.listdir(work))
    stdout, stderr = io.StringIO(), io.StringIO()
    argv = ["run", str(config), "--seeds", "1", "--cycles", "2", "--jobs", "1", "--no-progress",
            "--no-viewer-html", "--out", str(out), *extra]
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    err = stderr.getvalue()
    assert code in (0, 1, 2), f"exit {code}: {err}"
    assert "Traceback" not in err and "internal error" not in err, err
    after = _snapshot(work)
    new = {name for name in after if name not in before}
    for name, content in before.items():  # no file of the user's (config, URDF, CSV, notes) touched
        if not name.startswith(str(out.relative_to(work))):
            assert after.get(name) == content, f"{name} changed or vanished: {err}"
    if code == 2:
        assert not new and set(os.listdir(work)) == outside, f"exit 2 wrote {sorted(new)}: {err}"
    else:
        assert out.is_dir() and RUN_FILES <= {p.name for p in out.iterdir()}, err
        stray = set(os.listdir(work)) - outside - {out.relative_to(work).parts[0]}
        assert not stray, f"left beside the run folder: {stray}"
    return code


def write_config(work: Path, data) -> Path:
    path = work / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False) if not isinstance(data, str) else data)
    return path


def tiny_arm(urdf: str | None = None) -> dict:
    """The arm at 40 Hz with gains that the sampled loop accepts there."""
    data = yaml.safe_load(yaml.safe_dump(ARM))
    data["robot"]["urdf"] = urdf or str(ROOT / "robots" / "two_link_arm.urdf")
    data["control"] = {"rate_hz": 40, "substeps": 1, "feedforward": "midpoint"}
    data["joints"]["elbow"]["kd"] = 4.0
    data["joints"]["shoulder"]["kd"] = 5.0
    data["run"] = {"cycles": 2, "seeds": 1}
    return data


# -------------------------------------------------------------------------------------------------------- strategies

wild = st.one_of(st.none(), st.booleans(), st.integers(-(2 ** 70), 2 ** 70),
                 st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                 st.sampled_from(["pi/2", "(-1)**0.5", "1/0", "9**9**9", "2*pi", "", "\0", "../x", "[1, 2]"]),
                 st.lists(st.integers(-3, 3), max_size=3))

PATHS = ["name", "primitive.period", "primitive.n_basis", "primitive.alpha_z", "primitive.beta_z", "primitive.width",
         "control.rate_hz", "control.substeps", "control.feedforward", "learning.error", "learning.update",
         "learning.gradient", "learning.skip_cycles", "learning.target_weight", "learning.method",
         "learning.step.rule", "learning.step.eta", "learning.step.alpha", "learning.step.max_change",
         "learning.ilc.model", "learning.ilc.gain", "learning.ilc.lead", "learning.ilc.cutoff_hz",
         "run.seed", "run.save_cycles", "run.max_angle_error", "joints.elbow.kp", "joints.elbow.kd",
         "joints.elbow.target.angle", "joints.elbow.target.axis", "joints.elbow.init",
         "joints.shoulder.init.imitate.sine.amplitude", "joints.shoulder.init.imitate.sine.period",
         "joints.shoulder.init.imitate.sine.noise_std", "joints.shoulder.role", "robot.urdf", "bogus", "joints.nope"]

plausible = {
    "primitive.period": st.sampled_from([0.5, 1.0, None, 0.2]),
    "primitive.n_basis": st.integers(2, 12),
    "primitive.width": st.one_of(st.none(), st.floats(0.01, 1e6)),
    "control.feedforward": st.sampled_from(["sample", "midpoint"]),
    "learning.update": st.sampled_from(["per_cycle", "online"]),
    "learning.gradient": st.sampled_from(["mass_matrix", "full"]),
    "learning.skip_cycles": st.integers(0, 1),
    "learning.method": st.sampled_from(["fel", "ilc"]),
    "learning.step.rule": st.sampled_from(["gauss_newton", "normalized", "constant"]),
    "learning.step.alpha": st.floats(0.0, 1.0),
    "learning.ilc.model": st.sampled_from(["lifted", "identity"]),
    "run.seed": st.integers(0, 2 ** 32 - 1),
    "run.save_cycles": st.sampled_from([["first", "last"], ["last"], [0, 1], [1]]),
    "joints.elbow.kp": st.floats(1.0, 80.0),
    "joints.elbow.target.angle": st.floats(-3.0, 3.0),
    "joints.shoulder.init.imitate.sine.amplitude": st.one_of(st.floats(-1.0, 1.0), st.floats(-1e300, 1e300)),
}


@st.composite
def config_edits(draw):
    """Edits of the tiny arm: mostly plausible values (a real run), some wild ones (refused)."""
    edits = []
    for _ in range(draw(st.integers(0, 2))):
        if draw(st.booleans()):
            edits.append((draw(st.sampled_from(PATHS)), draw(wild)))
        else:
            key = draw(st.sampled_from(sorted(plausible)))
            edits.append((key, draw(plausible[key])))
    return edits


def apply(data: dict, path: str, value) -> None:
    node = data
    parts = path.split(".")
    for part in parts[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[parts[-1]] = value


# ------------------------------------------------------------------------------------------------------------- tests

@examples(100)
@given(edits=config_edits(), raw=st.booleans())
def test_generated_configs(edits, raw):
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        data = tiny_arm()
        for path, value in edits:
            apply(data, path, value)
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
        run_cli(work, write_config(work, text if raw else data), [])


override_values = st.one_of(wild.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()),
                            st.text(max_size=10), st.sampled_from(["{", "[1,", "null", "x: [", "'unterminated"]))


@examples(80)
@given(overrides=st.lists(st.tuples(st.sampled_from(PATHS + ["", ".", "a..b", "joints"]), override_values),
                          max_size=3),
       malformed=st.booleans(), out_kind=st.sampled_from(["fresh", "user-folder", "user-file", "nested"]),
       overwrite=st.booleans())
def test_overrides_and_destinations(overrides, malformed, out_kind, overwrite):
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        config = write_config(work, tiny_arm())
        extra = [item for key, value in overrides for item in ("--set", key + ("" if malformed else "=") + value)]
        (work / "user").mkdir()
        (work / "user" / "data.bin").write_bytes(b"\x00keep")
        out = {"fresh": work / "out", "user-folder": work / "user", "user-file": work / "user" / "data.bin",
               "nested": work / "a" / "b" / "out"}[out_kind]
        code = run_cli(work, config, extra + (["--overwrite"] if overwrite else []), out=out)
        if out_kind in ("user-folder", "user-file"):
            assert code == 2


def csv_cells(draw, rows: int) -> list[list[str]]:
    table = [["t", "joint"]] + [[f"{k * 0.05:.6f}", f"{0.3 * __import__('math').sin(k * 0.5):.6f}"]
                                for k in range(rows)]
    for _ in range(draw(st.integers(0, 2))):
        r = draw(st.integers(0, len(table) - 1))
        c = draw(st.integers(0, 1))
        table[r][c] = draw(st.sampled_from(["nan", "inf", "-inf", "", "abc", "1e400", "0x10", " 1 ", "1,5", '"2"']))
    if draw(st.booleans()) and len(table) > 2:
        table[draw(st.integers(1, len(table) - 1))].append("9")
    return table


@st.composite
def csv_files(draw) -> bytes:
    kind = draw(st.integers(0, 5))
    if kind == 0:
        return draw(st.binary(max_size=64))
    if kind == 1:
        return draw(st.text(max_size=60)).encode("utf-8", "surrogatepass")
    table = csv_cells(draw, draw(st.integers(0, 90)))
    return "\n".join(",".join(row) for row in table).encode()


@examples(60)
@given(content=csv_files(), estimate=st.booleans())
def test_demonstration_csvs(content, estimate):
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "demo.csv").write_bytes(content)
        data = tiny_arm()
        data["joints"]["shoulder"]["init"] = {"imitate": {"csv": {"path": "demo.csv", "column": "joint"},
                                                          "baseline": 1.5}}
        if estimate:
            data["primitive"]["period"] = None
        run_cli(work, write_config(work, data), [])


URDF_EDITS = [
    (r'<mass value="1.0"/>', lambda v: f'<mass value="{v}"/>'),
    (r'ixx="0.0002"', lambda v: f'ixx="{v}"'),
    (r'iyy="0.08333333333"', lambda v: f'iyy="{v}"'),
    (r'ixy="0"', lambda v: f'ixy="{v}"'),
    (r'lower="[^"]*"', lambda v: f'lower="{v}"'),
    (r'upper="[^"]*"', lambda v: f'upper="{v}"'),
    (r'effort="[^"]*"', lambda v: f'effort="{v}"'),
    (r'type="revolute"', lambda v: 'type="revolute"><mimic joint="shoulder"/' if v == "mimic" else f'type="{v}"'),
]


@st.composite
def urdf_texts(draw) -> str:
    text = ARM_URDF
    for _ in range(draw(st.integers(1, 3))):
        pattern, make = draw(st.sampled_from(URDF_EDITS))
        value = draw(st.one_of(st.sampled_from(["nan", "inf", "-1", "0", "1e308", "abc", "", "mimic", "fixed",
                                                "prismatic", "continuous", "0.5", "-0.5", "3", "-3"]),
                               st.floats(-1e3, 1e3).map(repr)))
        text = re.sub(pattern, lambda _: make(value), text, count=1)
    if draw(st.integers(0, 5)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    return text


@examples(60)
@given(urdf=urdf_texts())
def test_urdf_perturbations(urdf):
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "robot.urdf").write_text(urdf)
        run_cli(work, write_config(work, tiny_arm("robot.urdf")), [])
