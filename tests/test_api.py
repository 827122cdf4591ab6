"""The public Python face: the README's example runs as printed, and the package exports what it documents."""

import re
import subprocess
import sys
from pathlib import Path

import fel

ROOT = Path(__file__).resolve().parents[1]


def readme_python_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "README's Python section should hold exactly one python code block"
    return blocks[0]


def test_readme_example_runs_and_writes_a_run_folder(tmp_path):
    """Run the README's example as a user would, in a fresh folder that has the repository's configs/."""
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    code = readme_python_example()
    assert len([line for line in code.splitlines() if line.strip()]) <= 10
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "last/first per seed:" in done.stdout
    folder = tmp_path / "runs" / "arm-notebook"
    assert {"config.yaml", "summary.json", "rollouts.npz", "fig4_feedback.png"} <= {p.name for p in folder.iterdir()}


def test_the_package_exports_its_public_names():
    for name in fel.__all__:
        assert hasattr(fel, name), name
    assert sorted(fel.__all__) == fel.__all__


def test_run_takes_a_path_and_a_seed_count(root):
    result = fel.run(root / "configs" / "arm.yaml", seeds=2, cycles=3)
    assert result.seeds == [0, 1] and result.feedback_per_cycle.shape == (2, 3)
