"""Mutation score of fel's core modules against their own unit test files (mutmut 3), one module at a time.

    python benchmarks/mutation.py                       # the three acceptance modules
    python benchmarks/mutation.py --all                 # every module in MODULES
    python benchmarks/mutation.py fel/walker/contact.py # named modules only
    python benchmarks/mutation.py --list                # the modules and their test files

Needs mutmut (3.10 measured) in a venv of its own (`python -m venv V && V/bin/pip install -e .[test] mutmut`) and is
run with that venv's python. For each module it copies the tracked files of the repository (git ls-files) into a
scratch directory, appends a ``[tool.mutmut]`` section that mutates only that module and selects only its test files
(pytest ``-n 0``, no xdist), runs ``mutmut run --max-children N`` there and reads mutmut's per-mutant exit codes.

Per module it prints: mutants, reached (some selected test calls the mutated function), killed (a test failed, or the
run timed out), survived, no-test (reached by no selected test) and score = killed / reached. The acceptance (issue
31): score >= 90 % and no-test <= 10 % of mutants for the ACCEPTANCE modules. Long (minutes per module): not in CI;
the numbers are in docs/development.md, section "Mutation score", with the equivalent survivors named.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# module: its unit test files (the tests that import it and test it directly)
MODULES = {
    "fel/primitive/rhythmic.py": ["tests/test_primitive.py"],
    "fel/learning/learner.py": ["tests/test_learner.py", "tests/test_gauss_newton.py", "tests/test_closed_loop.py"],
    "fel/walker/contact.py": ["tests/test_contact.py"],
    "fel/model/inertial.py": ["tests/test_model_learning.py"],
    "fel/control/feedback.py": ["tests/test_controller.py"],
    "fel/plant/pinocchio_plant.py": ["tests/test_plant.py"],
    "fel/learning/closed_loop.py": ["tests/test_closed_loop.py"],
    "fel/walker/pinned_batch.py": ["tests/test_pinned_batch.py"],
    "fel/learning/model.py": ["tests/test_model_learning.py"],
    "fel/learning/ilc.py": ["tests/test_ilc.py"],
    "fel/learning/gauss_newton.py": ["tests/test_gauss_newton.py"],
    "fel/walker/pinned.py": ["tests/test_walker_chain.py"],
}
ACCEPTANCE = ["fel/primitive/rhythmic.py", "fel/learning/learner.py", "fel/walker/contact.py"]
# mutmut.stats.status_by_exit_code: killed (a test failed, pytest errored, timeout, segfault), survived, no tests
KILLED, SURVIVED, NO_TESTS = {1, 3, 36, -24, 24, 152, 255, -11, -9}, {0}, {5, 33}
PYTEST_ARGS = ["-p", "no:cacheprovider", "-n", "0", "-q"]


def _scratch_copy(dest: Path) -> None:
    """The tracked files of the work tree (as they are on disk, edits included) copied into ``dest``."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, check=True, capture_output=True, text=True).stdout.split()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _mutmut_section(module: str, tests: list[str]) -> str:
    """The ``[tool.mutmut]`` table: mutate ``module`` only, run ``tests`` only."""
    def toml_list(items: list[str]) -> str:
        return "[" + ", ".join(json.dumps(s) for s in items) + "]"
    return ("\n[tool.mutmut]\n"
            'source_paths = ["fel"]\n'
            f"only_mutate = {toml_list([module])}\n"
            f"also_copy = {toml_list(['configs', 'robots', 'benchmarks', 'examples', 'docs', 'README.md'])}\n"
            f"pytest_add_cli_args = {toml_list(PYTEST_ARGS)}\n"
            f"pytest_add_cli_args_test_selection = {toml_list(tests)}\n"
            "use_git_change_detection = false\n")


def _exit_codes(project: Path, module: str) -> dict[str, int]:
    """mutmut's result per mutant of ``module``: its ``.meta`` file's ``exit_code_by_key``."""
    meta = json.loads((project / "mutants" / (module + ".meta")).read_text())
    return {k: v for k, v in meta["exit_code_by_key"].items() if v is not None}


def score(codes: dict[str, int]) -> dict[str, float]:
    """Counts and the score of one module's exit codes (killed includes timeouts and segfaults)."""
    n = len(codes)
    no_test = sum(c in NO_TESTS for c in codes.values())
    killed = sum(c in KILLED for c in codes.values())
    survived = sum(c in SURVIVED for c in codes.values())
    reached = killed + survived
    return {"mutants": n, "reached": reached, "killed": killed, "survived": survived, "no_test": no_test,
            "other": n - no_test - reached, "score": 100.0 * killed / reached if reached else float("nan"),
            "no_test_pct": 100.0 * no_test / n if n else float("nan")}


def run_module(module: str, tests: list[str], workers: int, keep: Path | None) -> tuple[dict, list[str]]:
    """mutmut on ``module`` against ``tests`` in a scratch copy; its counts and the names of the survivors."""
    tmp = Path(tempfile.mkdtemp(prefix="fel-mut-")) if keep is None else keep / module.replace("/", "_")
    if tmp.exists() and keep is not None:
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    try:
        _scratch_copy(tmp)
        with open(tmp / "pyproject.toml", "a") as f:
            f.write(_mutmut_section(module, tests))
        proc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(workers)], cwd=tmp,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
            raise SystemExit(f"mutmut failed on {module} (exit {proc.returncode})")
        codes = _exit_codes(tmp, module)
        return score(codes), sorted(k for k, c in codes.items() if c in SURVIVED)
    finally:
        if keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("modules", nargs="*", help="modules to mutate (default: the acceptance modules)")
    ap.add_argument("--all", action="store_true", help="every module in MODULES")
    ap.add_argument("--list", action="store_true", help="print the modules and their test files, then stop")
    ap.add_argument("--workers", type=int, default=1, help="mutmut's --max-children (default 1; the machine is shared)")
    ap.add_argument("--keep", type=Path, help="keep each scratch project under this directory (mutmut show works)")
    ap.add_argument("--survivors", action="store_true", help="list the surviving mutants' names")
    args = ap.parse_args()
    if args.list:
        for module, tests in MODULES.items():
            print(f"{module}: {' '.join(tests)}")
        return
    modules = list(MODULES) if args.all else (args.modules or ACCEPTANCE)
    print(f"{'module':32s} {'mutants':>7s} {'reached':>7s} {'killed':>6s} {'survived':>8s} {'no-test':>7s} "
          f"{'score':>6s} {'no-test %':>9s}")
    failed = []
    for module in modules:
        s, survivors = run_module(module, MODULES[module], args.workers, args.keep)
        print(f"{module:32s} {s['mutants']:7d} {s['reached']:7d} {s['killed']:6d} {s['survived']:8d} "
              f"{s['no_test']:7d} {s['score']:5.1f}% {s['no_test_pct']:8.1f}%", flush=True)
        if args.survivors:
            for name in survivors:
                print(f"    survived: {name}")
        if module in ACCEPTANCE and not (s["score"] >= 90.0 and s["no_test_pct"] <= 10.0):
            failed.append(module)
    if failed:
        raise SystemExit(f"below the acceptance (score >= 90 %, no-test <= 10 %): {', '.join(failed)}")


if __name__ == "__main__":
    main()
