"""The Python API checks its arguments as the command line checks its options: a bad one is a ``fel.errors``
error worded as the CLI's, never a numpy or stdlib error from deep inside (docs/errors.md, The Python API)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import fel
from fel.errors import FelError

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "configs" / "arm.yaml"


@pytest.fixture(scope="module")
def config():
    return fel.load_config(ARM, ["run.cycles=2", "run.seeds=1"])


@pytest.mark.parametrize("kwargs, message", [
    (dict(seeds=0), "seeds must be at least 1, got 0"),
    (dict(seeds=-1), "seeds must be at least 1, got -1"),
    (dict(seeds=2.5), "seeds must be a number of seeds or a list of seed integers, got 2.5"),
    (dict(seeds="2"), "seeds must be a number of seeds or a list of seed integers, got '2'"),
    (dict(seeds=[1.5]), "1.5 is not a seed"),
    (dict(seeds=[]), "seeds is an empty list"),
    (dict(seeds=[2 ** 32]), f"{2 ** 32} is not a seed"),
    (dict(seeds=True), "seeds must be"),
    (dict(cycles=0), "cycles must be at least 1, got 0"),
    (dict(cycles=-3), "cycles must be at least 1, got -3"),
    (dict(cycles=2.5), "cycles must be a whole number of at least 1, got 2.5"),
    (dict(jobs=0), "jobs must be at least 1, got 0"),
    (dict(cycles=1), "leaves no cycle to learn in"),
    (dict(seeds=1, progress=5), "progress must be a function"),
])
def test_run_refuses_bad_arguments_with_the_clis_words(config, kwargs, message):
    with pytest.raises(FelError, match=re.escape(message)):
        fel.run(config, **kwargs)


@pytest.mark.parametrize("config_arg", [None, {"name": "x"}, 3])
def test_run_refuses_what_is_not_a_config(config_arg):
    with pytest.raises(FelError, match="config must be an ExperimentConfig .* or the path of a YAML file"):
        fel.run(config_arg)


def test_a_seed_count_past_the_largest_seed_is_refused():
    config = fel.load_config(ARM, [f"run.seed={2 ** 32 - 1}"])
    with pytest.raises(FelError, match="go past the largest seed"):
        fel.run(config, seeds=2, cycles=2)


def test_run_estimates_memory_as_fel_run_does(config):
    with pytest.raises(FelError, match="GiB of memory, more than the limit"):
        fel.run(config, seeds=1, cycles=10 ** 10)


@pytest.mark.parametrize("overrides, message", [
    ("run.cycles=4", "overrides must be a list of KEY=VALUE strings, got 'run.cycles=4'"),
    ([4], "override 4 is not a KEY=VALUE string"),
    (5, "overrides must be a list of KEY=VALUE strings, got 5"),
])
def test_load_config_refuses_overrides_that_are_not_a_list_of_strings(overrides, message):
    with pytest.raises(FelError, match=re.escape(message)):
        fel.load_config(ARM, overrides)


def test_load_config_refuses_a_path_that_is_not_one():
    with pytest.raises(FelError, match="must be a file path"):
        fel.load_config(None)


@pytest.mark.parametrize("args", [(None, "config", "out"), ("result", None, "out"), ("result", "config", None)])
def test_write_run_folder_refuses_what_it_cannot_write(config, tmp_path, args):
    result = fel.run(config, seeds=1, cycles=2)
    values = {"result": result, "config": config, "out": tmp_path / "run", None: None}
    with pytest.raises(FelError, match="write_run_folder needs"):
        fel.write_run_folder(*(values[a] for a in args))
    assert list(tmp_path.iterdir()) == []


def test_a_seed_list_runs_those_seeds(config):
    result = fel.run(config, seeds=[3, 5], cycles=2)
    assert result.seeds == [3, 5]


@pytest.mark.parametrize("kwargs, message", [
    (dict(seeds=0), "seeds must be at least 1, got 0"),
    (dict(seeds=[1.5]), "1.5 is not a seed"),
    (dict(cycles=0), "cycles must be at least 1, got 0"),
    (dict(batch=0), "batch must be at least 1, got 0"),
    (dict(jobs=2.5), "jobs must be a whole number"),
    (dict(overrides="run.cycles=4"), "overrides must be a list"),
    (dict(scheduler=None), "scheduler must be 'local'"),
    (dict(out=3), "out must be a folder path"),
])
def test_sweep_refuses_bad_arguments_with_the_clis_words(tmp_path, kwargs, message):
    kwargs.setdefault("out", tmp_path / "s")
    with pytest.raises(FelError, match=re.escape(message)):
        fel.sweep(ARM, {"joints.elbow.kd": [8]}, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_sweep_takes_the_seed_lists_run_takes(tmp_path):
    rows = fel.sweep(ARM, {"joints.elbow.kd": [8]}, seeds=[3, 5], cycles=2, out=tmp_path / "s", jobs=1,
                     viewer_html=False)
    assert [r["seed"] for r in rows] == [3, 5] and [r["status"] for r in rows] == ["still learning"] * 2


def _sweeps_md_example() -> str:
    text = (ROOT / "docs" / "sweeps.md").read_text()
    block = re.findall(r"```python\n(.*?)```", text, flags=re.S)[0]
    block = block.replace('"configs/arm.yaml"', repr(str(ARM)))
    small = block.replace("[8, 10, 12]", "[8, 10]").replace('["normalized", "gauss_newton"]', '["normalized"]')
    return small.replace("seeds=20, cycles=200", "seeds=1, cycles=2")


def test_the_python_example_of_sweeps_md_runs_as_a_script(tmp_path):
    code = _sweeps_md_example()
    assert "seeds=1, cycles=2" in code and "[8, 10]" in code
    (tmp_path / "example.py").write_text(code)
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert len([line for line in done.stdout.splitlines() if line.endswith(" still learning")]) == 2  # 2 cycles


def test_the_example_without_its_main_guard_is_a_fel_error_not_a_crash_of_the_workers(tmp_path):
    lines = _sweeps_md_example().splitlines()
    unguarded = "\n".join(line[4:] if line.startswith("    ") else line for line in lines if "__main__" not in line)
    (tmp_path / "example.py").write_text(unguarded)
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 1
    assert "fel.errors.FelError: cannot start the local worker processes" in done.stderr
    assert "if __name__" in done.stderr.splitlines()[-1]
    assert "RuntimeError" not in done.stderr.split("fel.errors.FelError")[0].split("Traceback")[-1]
    assert not (tmp_path / "runs").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["example.py"]
