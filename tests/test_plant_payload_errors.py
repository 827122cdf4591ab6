"""A payload or mass scaling that makes no physical robot is refused naming its ``plant`` key, never the temporary
URDF fel writes the perturbed plant into; a run whose state blows up on a perturbed plant names the plant as a cause."""

from __future__ import annotations

import json
import tempfile

import numpy as np
import pytest

from fel.cli import main

FAST = ["--seeds", "1", "--cycles", "2", "--jobs", "1", "--no-progress", "--no-viewer-html"]


def _run(root, tmp_path, *overrides):
    out = tmp_path / "out"
    argv = ["run", str(root / "configs" / "arm.yaml"), *FAST, "--out", str(out)]
    for override in overrides:
        argv += ["--set", override]
    return main(argv), out


@pytest.mark.parametrize(("payload", "key", "text"), [
    ("{frame: upper_link, mass: 0.3, com: [0, .nan, 0.5]}", "plant.payload.com", "three finite numbers"),
    ("{frame: upper_link, mass: 0.3, com: [0, .inf, 0.5]}", "plant.payload.com", "three finite numbers"),
    ("{frame: upper_link, mass: 0.3, com: [0, 1e200, 0.5]}", "plant.payload:", "is not a valid robot"),
    ("{frame: upper_link, mass: 1e300, com: [0, 1e10, 0.5]}", "plant.payload:", "1e+300 kg"),
])
def test_an_unphysical_payload_names_its_key_not_a_temporary_file(root, tmp_path, capsys, payload, key, text):
    code, out = _run(root, tmp_path, f"plant.payload={payload}")
    err = capsys.readouterr().err
    assert code == 2, err
    assert key in err and text in err, err
    assert tempfile.gettempdir() not in err.replace(str(tmp_path), ""), err
    assert "Traceback" not in err and not out.exists()


def test_a_state_blown_up_on_a_perturbed_plant_names_the_plant_as_a_cause(root, tmp_path, capsys):
    code, out = _run(root, tmp_path, "plant.payload={frame: upper_link, mass: 1e300, com: [0, 0, 0.5]}")
    assert code == 1
    reason = json.loads((out / "summary.json").read_text())["divergence_reason"][0]
    assert "NaN/inf" in reason and "plant: section" in reason, reason


def test_a_state_blown_up_names_the_plant_only_when_there_is_one(root):
    from fel.config.core import load_config
    from fel.experiment.fixed_base import FixedBaseExperiment

    nan_cycle = np.full((10, 2), np.nan)
    model = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml"), check=False)
    assert "plant" not in model.divergence.reason(nan_cycle)
    heavier = load_config(root / "configs" / "arm.yaml", ["plant.mass_scale={upper_link: 2.0}"])
    assert "plant: section" in FixedBaseExperiment(heavier, check=False).divergence.reason(nan_cycle)
