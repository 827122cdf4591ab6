"""Fuzzing the command line and the Python API (Hypothesis): generated configs, --set overrides, demonstration CSVs
and URDF perturbations, walker configs, sweep grids, tampered sweep folders and API arguments, run in-process through
``fel.cli.main`` (or the ``fel`` functions) at tiny sizes (1 seed, 2-3 cycles, low control rates). Sweeps run on an
in-process Dask cluster (tests/support/sweeps.py).

The property (docs/errors.md): the exit code is 0, 1 or 2; no traceback is printed; exit 2 writes nothing; exit 0 or
1 writes one whole run folder (or sweep folder); no file of the user's is touched. The API returns or raises a
``FelError``, nothing else. Each case is classified as it is drawn and must exit with its own code: invalid, 2 with
the message naming what it breaks; valid, 0 or 1 as the run folder's statuses say. Classified: the generated configs
and --set overrides (the key broken: ``INVALID``, ``UNKNOWN``); the demonstration CSVs (invalid: not UTF-8 text, no
't'/'joint' column, a ragged row, a cell that is no finite number, fewer than 8 uniformly spaced samples: 2 naming
the CSV; tests/support/fuzz_inputs.csv_problem); the URDF perturbations (malformed XML, a mass or inertia that is no
finite number, not > 0 or not positive semi-definite, limits with lower > upper, a negative or unreadable effort, an
unknown joint type: 2 naming robot.urdf; a fixed joint, an effort 0, a prismatic elbow: 2 naming the joint's config
key; fuzz_inputs.urdf_expect); the walker configs (each ``wild`` value on WALKER_PATHS by fel/config/walker.py's
rules, None the default where it is one: fuzz_inputs.walker_expect). Not decided up front, and so allowed besides
the run's code, only with their own message: the gain check's refusal of a valid URDF's or walker's changed dynamics,
a mass matrix singular in floating point, and the Fourier estimate of a period from a valid CSV (2 naming its key).
The sweep grids are classified by the order of fel's checks (tests/support/fuzz_grids.py): --batch 0, an option's
form (no '=', an empty key or value, a key given twice), keys of which one holds the other (empty parts dropped, so
'joints..elbow.kd' is 'joints.elbow.kd'), a --set inside a grid key, a point's value or key (``INVALID``,
``UNKNOWN``, a few grid-only texts) and a destination of the user's: exit 2 naming the first found; else the sweep's
code from sweep.csv's statuses. The tampered sweep folders (fuzz_sweeps.tamper_expect): a link or an unmarked
folder at --out, a live lock, an unreadable sweep.json, another grid or batch, a point folder fel did not write
(--overwrite too) or one not whole or not its point's (resuming): exit 2 naming it; a stale lock, fel's leftover
staging, a garbled sweep.csv, the user's files in the folder, a point gone (or, with --overwrite, damaged): resumed,
the sweep's code.

Profiles: ``default`` (derandomized, 126 examples in all, in every pytest run: a smoke test of each property, about
35 s of CPU) and ``ci`` (3160, still reproducible; about 7.5 min on 2 cores); pick one with ``FEL_FUZZ_PROFILE=ci``
(.ci/run sets it for README's test command). Each test names its two counts: ``@examples(default, ci)``.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from fel.cli import main
from tests.support import fuzz_grids, fuzz_inputs, fuzz_sweeps
from tests.support.fuzz_inputs import expect_exit

ROOT = Path(__file__).resolve().parent.parent
ARM = yaml.safe_load((ROOT / "configs" / "arm.yaml").read_text())
RUN_FILES = {".fel-run", "config.yaml", "summary.json", "rollouts.npz", "fig3_forward_trajectory.png",
             "fig4_feedback.png"}

_COMMON = dict(deadline=None, derandomize=True, print_blob=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
settings.register_profile("default", **_COMMON)
settings.register_profile("ci", **_COMMON)
PROFILE = os.environ.get("FEL_FUZZ_PROFILE", "default")
settings.load_profile(PROFILE)


def examples(default: int, ci: int):
    """The test's examples: ``ci`` under FEL_FUZZ_PROFILE=ci, ``default`` otherwise (derandomized, so the default's
    examples are the same in every run)."""
    return settings(max_examples=ci if PROFILE == "ci" else default)


# ---------------------------------------------------------------------------------------------------------- property

def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(work: Path, config: Path, extra: list[str], out: Path | None = None,
            errors: list[str] | None = None) -> int:
    """Run ``fel run CONFIG`` in-process and check the property; returns the exit code (and appends what it wrote
    on stderr to ``errors``)."""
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
        try:
            code = main(argv)
        except SystemExit as exit_:  # argparse's own refusal (an argument that looks like an option): exit 2
            code = exit_.code
    err = stderr.getvalue()
    if errors is not None:
        errors.append(err)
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
    "primitive.period": st.sampled_from([0.5, 1.0, 0.2]),  # null: the sine demonstration has no period
    "primitive.n_basis": st.integers(2, 12),
    "primitive.width": st.one_of(st.none(), st.floats(0.01, 1e6)),
    "control.feedforward": st.sampled_from(["sample", "midpoint"]),
    "learning.update": st.sampled_from(["per_cycle", "online"]),
    "learning.gradient": st.sampled_from(["mass_matrix", "full"]),
    "learning.skip_cycles": st.integers(0, 1),
    "learning.method": st.sampled_from(["fel", "ilc"]),
    "learning.step.rule": st.sampled_from(["gauss_newton", "normalized"]),  # constant needs an alpha > 0
    "learning.step.alpha": st.floats(0.0, 1.0),
    "learning.ilc.model": st.sampled_from(["lifted", "identity"]),
    "run.seed": st.integers(0, 2 ** 32 - 1),
    "run.save_cycles": st.sampled_from([["first", "last"], ["last"], [0, 1], [1]]),
    "joints.elbow.kp": st.floats(5.0, 80.0),  # the sampled loop at 40 Hz is stable for kp > 4.91
    "joints.elbow.target.angle": st.floats(-3.0, 3.0),
    # larger amplitudes: 2 rad diverges (exit 1), 4-100 rad are refused by the periodic gain check (exit 2, key
    # "joints"), 1e4 rad and above pass that check and diverge (exit 1), measured: no classification by key holds
    "joints.shoulder.init.imitate.sine.amplitude": st.floats(-1.0, 1.0),
}


# Each generated edit of the tiny arm is classified as it is drawn: a valid value (``plausible``) or an invalid one,
# with the key it breaks (``INVALID``: values no reading of the key accepts; ``UNKNOWN``: keys fel does not have, any
# value). A config with an invalid edit exits 2 and its message names the key broken (one of them, if several); one
# without runs, and exits 0 or 1 as summary.json's statuses say (docs/errors.md).
INVALID = {
    "primitive.period": [-1.0, 0.0, "abc", [1, 2], True, "1/0", float("inf")],
    "primitive.n_basis": [0, -3, 2.5, "x", [1], True],
    "primitive.alpha_z": [-1.0, "x", [1]],
    "primitive.width": [-1.0, "x", 0.0],
    "control.rate_hz": [0, -40, "fast", [1], float("nan")],
    "control.substeps": [0, -1, 1.5, "x"],
    "control.feedforward": ["bogus", 3, True],
    "learning.error": ["everything", 1],
    "learning.update": ["sometimes", 2],
    "learning.gradient": ["steepest", [1]],
    "learning.skip_cycles": [-1, 0.5, "x"],
    "learning.target_weight": [-1.0, "x", float("nan")],
    "learning.method": ["magic", 7],
    "learning.step.rule": ["magic", 1],
    "learning.step.max_change": [-0.2, "x"],
    "run.seed": [-1, 2 ** 70, 1.5, "x"],
    "run.max_angle_error": [-1.0, "x"],
    "joints.elbow.kp": [-1.0, "x", [1], float("nan"), float("inf")],
    "joints.elbow.kd": [-1.0, "x", float("nan")],
    "joints.elbow.target.axis": [[0, 0, 0], [1, 2], "x"],
    "joints.shoulder.role": ["dance", 1],
    "robot.urdf": ["nowhere.urdf", 3],
}
UNKNOWN = ["bogus", "primitive.bogus", "control.nope", "learning.step.nope", "run.colour", "joints.nope"]


@st.composite
def config_edits(draw):
    """0-2 edits of the tiny arm on distinct keys, each ``(key, value, broken)``: ``broken`` is the key the edit
    breaks, or None for a valid one (mostly valid: a real run)."""
    edits: list[tuple[str, object, str | None]] = []
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(["valid", "valid", "invalid", "unknown"]))
        if kind == "valid":
            key = draw(st.sampled_from(sorted(plausible)))
            value, broken = draw(plausible[key]), None
        elif kind == "invalid":
            key = draw(st.sampled_from(sorted(INVALID)))
            value, broken = draw(st.sampled_from(INVALID[key])), key
        else:
            key = draw(st.sampled_from(UNKNOWN))
            value, broken = draw(wild), key
        if all(key != k for k, _, _ in edits):
            edits.append((key, value, broken))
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

@examples(30, ci=800)
@given(edits=config_edits(), raw=st.booleans())
def test_generated_configs(edits, raw):
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        data = tiny_arm()
        for path, value, _ in edits:
            apply(data, path, value)
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
        errors: list[str] = []
        code = run_cli(work, write_config(work, text if raw else data), [], errors=errors)
        expect_exit(work / "out", code, errors[0], [broken for _, _, broken in edits if broken])


override_values = st.one_of(wild.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()),
                            st.text(max_size=10), st.sampled_from(["{", "[1,", "null", "x: [", "'unterminated"]))


@examples(25, ci=640)
@given(edits=config_edits(), bad_key=st.one_of(st.none(), st.tuples(st.sampled_from(["", ".", "a..b"]),
                                                                   override_values)),
       malformed=st.booleans(), out_kind=st.sampled_from(["fresh", "user-folder", "user-file", "nested"]),
       overwrite=st.booleans())
def test_overrides_and_destinations(edits, bad_key, malformed, out_kind, overwrite):
    """The classified edits as --set (plus, perhaps, one that is no key path): a destination of the user's, a --set
    without '=', or a key that is no path exit 2; otherwise as ``expect_exit``."""
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        config = write_config(work, tiny_arm())
        sets = [(key, yaml.safe_dump(value, default_flow_style=True).strip()) for key, value, _ in edits]
        sets += [bad_key] if bad_key else []
        extra = [item for key, value in sets for item in ("--set", key + ("" if malformed else "=") + value)]
        (work / "user").mkdir()
        (work / "user" / "data.bin").write_bytes(b"\x00keep")
        out = {"fresh": work / "out", "user-folder": work / "user", "user-file": work / "user" / "data.bin",
               "nested": work / "a" / "b" / "out"}[out_kind]
        errors: list[str] = []
        code = run_cli(work, config, extra + (["--overwrite"] if overwrite else []), out=out, errors=errors)
        if out_kind in ("user-folder", "user-file") or (malformed and sets) or bad_key:
            assert code == 2, errors[0]
        else:
            expect_exit(out, code, errors[0], [broken for _, _, broken in edits if broken])


@examples(20, ci=480)
@given(case=fuzz_inputs.csv_files(), estimate=st.booleans())
def test_demonstration_csvs(case, estimate):
    """A demonstration CSV as the shoulder's imitation: invalid, exit 2 naming the file; valid, the run's code (or,
    with the period estimated from the demonstration, a refusal naming the estimate's key)."""
    content, expect = case
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "demo.csv").write_bytes(content)
        data = tiny_arm()
        data["joints"]["shoulder"]["init"] = {"imitate": {"csv": {"path": "demo.csv", "column": "joint"},
                                                          "baseline": 1.5}}
        if estimate:
            data["primitive"]["period"] = None
            if not expect.names:  # the estimate is Fourier analysis of the samples: not decided up front
                expect = fuzz_inputs.Expect(dynamics=("joints.shoulder.init.imitate", "control.rate_hz"),
                                            why=expect.why + ", period estimated")
        errors: list[str] = []
        code = run_cli(work, write_config(work, data), [], errors=errors)
        fuzz_inputs.check_exit(work / "out", code, errors[0], expect)


@examples(20, ci=480)
@given(case=fuzz_inputs.urdf_texts())
def test_urdf_perturbations(case):
    urdf, expect = case
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "robot.urdf").write_text(urdf)
        errors: list[str] = []
        code = run_cli(work, write_config(work, tiny_arm("robot.urdf")), [], errors=errors)
        fuzz_inputs.check_exit(work / "out", code, errors[0], expect)


# ---------------------------------------------------------------------------------------------------------- sweeps

@pytest.fixture(scope="module")
def dask_client():
    """An in-process Dask cluster for every sweep of this module (``--scheduler local`` would start processes)."""
    from tests.support.sweeps import in_process_client, use_client

    patch = pytest.MonkeyPatch()
    with in_process_client() as client:
        use_client(patch, client)
        yield client
    patch.undo()


GRID_VALID = fuzz_grids.valid_values(plausible)
GRID_INVALID = fuzz_grids.invalid_values(INVALID)


@examples(8, ci=160)
@given(grid=fuzz_grids.sweep_grids(GRID_VALID, GRID_INVALID, UNKNOWN, wild),
       out_kind=st.sampled_from(["fresh", "nested", "user-folder", "user-file", "empty-folder"]),
       overwrite=st.booleans(), batch=st.sampled_from([None, None, "1", "1", "0"]))
def test_generated_sweep_grids(dask_client, grid, out_kind, overwrite, batch):
    """A classified grid (tests/support/fuzz_grids.py): exit 2 naming the first problem fel checks for (--batch,
    the options' form, overlapping keys, a --set inside a grid key, a value or key of a point, the destination), or
    the sweep's own code."""
    argv, problems = grid
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        config = write_config(work, tiny_arm())
        mine = {"user/notes.txt": b"the user's own file"}
        (work / "user").mkdir()
        (work / "user" / "notes.txt").write_bytes(mine["user/notes.txt"])
        (work / "empty").mkdir()
        out = {"fresh": work / "out", "nested": work / "a" / "b" / "out", "user-folder": work / "user",
               "user-file": work / "user" / "notes.txt", "empty-folder": work / "empty"}[out_kind]
        out_problem = {"user-folder": f"error: output folder {out} ", "user-file": f"error: output path {out} "}
        expect = fuzz_grids.grid_expect(problems, batch, out_problem.get(out_kind))
        event(expect.why.split(":")[0])
        extra = (["--overwrite"] if overwrite else []) + (["--batch", batch] if batch else [])
        with fuzz_sweeps.placeholder_figures():
            fuzz_sweeps.check_sweep(work, [str(config), *argv, *extra], out, mine, expect)


@pytest.fixture(scope="module")
def finished_sweep(dask_client, tmp_path_factory):
    """A finished sweep of the tiny arm, points kd=3 and kd=4 (copied by each example that tampers with it)."""
    work = tmp_path_factory.mktemp("finished")
    config = write_config(work, tiny_arm())
    out = work / "sweep"
    with fuzz_sweeps.placeholder_figures():
        code, err = fuzz_sweeps.run_quiet(["sweep", str(config), "--grid", "joints.elbow.kd=3,4", *fuzz_sweeps.FAST,
                                           "--out", str(out)])
    assert code == 0, err
    return config, out


@examples(6, ci=240)
@given(kinds=st.lists(st.sampled_from(fuzz_sweeps.TAMPERS), min_size=1, max_size=2, unique=True),
       fraction=st.floats(0.0, 0.99),  # resuming and --overwrite most: another sweep is refused whatever its points
       command=st.sampled_from(["same", "same", "same", "overwrite", "overwrite", "other-grid", "other-seeds"]))
def test_tampered_sweep_folders(finished_sweep, kinds, fraction, command):
    """The finished sweep changed by 1-2 ``kinds``, then run again by ``command``: it must resume (or, with
    --overwrite, run again) or refuse with exit 2 naming the folder or file, as fuzz_sweeps.tamper_expect says."""
    config, finished = finished_sweep
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        out = work / "sweep"
        shutil.copytree(finished, out, symlinks=True)
        mine: dict[str, bytes] = {}
        for kind, point in fuzz_sweeps.point_targets(kinds):
            with contextlib.suppress(FileNotFoundError, FileExistsError, NotADirectoryError):  # two changes collide
                fuzz_sweeps.tamper(out, work, kind, fraction, mine, point)
        expect = fuzz_sweeps.tamper_expect(kinds, command, out)
        event(expect.why.split(":")[0])
        with fuzz_sweeps.placeholder_figures():
            fuzz_sweeps.check_sweep(work, [str(config), *fuzz_sweeps.COMMANDS[command][0]], out,
                                    fuzz_sweeps.users_files(work, mine), expect)


# ---------------------------------------------------------------------------------------------------------- walkers

BIPED = yaml.safe_load((ROOT / "configs" / "biped.yaml").read_text())
WALKER_PATHS = ["walker.base.x", "walker.legs.left.foot", "walker.legs.right.hip", "walker.first_stance",
                "walker.contact.solver", "walker.contact.impact", "walker.actuators.stance_ankle",
                "walker.actuators.swing_hip", "walker.fall.min_hip_height", "walker.fall.max_torso_angle",
                "walker.push", "walker.push.time", "walker.push.force", "walker.push.duration", "walker.stabilizer",
                "walker.stabilizer.kind", "walker", "walker.bogus", "joints.torso.role", "joints.stance.kp",
                "learning.method", "learning.update", "robot.root_joint"]
# valid edits (an actuator row such as stance_ankle [0, 1, 1] is not one: biped.yaml's per-cycle rule needs
# B_theta T = I and refuses it naming learning.update; fuzz_inputs.walker_expect classifies the rows drawn from wild)
walker_plausible = st.sampled_from([("walker.contact.solver", "proximal"), ("walker.contact.impact", "relabel"),
                                    ("walker.first_stance", "right"), ("walker.push", {"time": 0.5, "force": 50.0,
                                                                                       "duration": 0.1}),
                                    ("walker.push", {"time": 9.0, "force": 50.0, "duration": 0.1}),
                                    ("walker.fall.min_hip_height", 0.95), ("learning.update", "per_cycle")])


@examples(2, ci=40)
@given(edits=fuzz_inputs.walker_edits(WALKER_PATHS, walker_plausible, wild))
def test_generated_walker_configs(edits):
    """The biped with 0-2 edits, each classified (fuzz_inputs.walker_expect): invalid, exit 2 naming the key;
    valid, the run's own code."""
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        data = yaml.safe_load(yaml.safe_dump(BIPED))
        data["robot"]["urdf"] = str(ROOT / "robots" / "planar_biped.urdf")
        data["run"] = {"cycles": 2, "seeds": 1}
        for path, value, _ in edits:
            apply(data, path, value)
        errors: list[str] = []
        code = run_cli(work, write_config(work, data), [], errors=errors)
        fuzz_inputs.check_exit(work / "out", code, errors[0], fuzz_inputs.combine([e for _, _, e in edits]))


# ------------------------------------------------------------------------------------------------------------- API

counts = st.one_of(st.sampled_from([None, 0, -1, 1, 2, 2.5, "2", True, [1.5], [], [0, 2 ** 32], 2 ** 40, 10 ** 12,
                                    -(2 ** 70), float("nan"), b"1", {1: 2}]),
                   st.lists(st.integers(-2, 3), max_size=2), st.integers(-3, 2))


@examples(15, ci=320)
@given(function=st.sampled_from(["run", "load_config", "sweep", "write_run_folder"]), seeds=counts,
       cycles=counts.filter(lambda c: not isinstance(c, list)), config_kind=st.sampled_from(["path", "loaded", "none",
                                                                                            "dict", "int", "missing"]),
       overrides=st.one_of(st.sampled_from([None, "run.cycles=4", ["run.cycles=4"], [4], 5, ["x"], ("run.seed=1",)]),
                           st.lists(override_values.map(lambda v: "run.seed=" + v), max_size=1)))
def test_the_api_returns_or_raises_a_fel_error(dask_client, function, seeds, cycles, config_kind, overrides):
    from fel.errors import FelError

    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        path = write_config(work, tiny_arm())
        before = fuzz_sweeps.tree(work)
        config = {"path": path, "none": None, "dict": tiny_arm(), "int": 3, "missing": work / "nope.yaml"}.get(
            config_kind)
        with fuzz_sweeps.placeholder_figures():
            try:
                _call_api(function, config_kind, config, path, seeds, cycles, overrides, work)
            except FelError:
                assert fuzz_sweeps.tree(work) == before  # refused: nothing written


def _call_api(function, config_kind, config, path, seeds, cycles, overrides, work):
    import fel

    if config_kind == "loaded":
        config = fel.load_config(path)
    if function == "load_config":
        fel.load_config(config, overrides)
    elif function == "run":
        fel.run(config, seeds=seeds, cycles=cycles)
    elif function == "sweep":
        fel.sweep(config, {"joints.elbow.kd": [3]}, seeds=seeds, cycles=cycles, overrides=overrides, out=work / "s",
                  viewer_html=False)
    else:  # a result, or what the arguments hold in its place
        result = fel.run(fel.load_config(path), seeds=1, cycles=2) if isinstance(seeds, int) else seeds
        fel.write_run_folder(result, config, work / "run")
