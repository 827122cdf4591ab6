"""Settings that would do nothing are warned about or refused, with the key and the fix (docs/errors.md): a walker's
push after the run ends, an ILC cutoff above the Nyquist frequency or a lead of a cycle or more; and `fel view`
names what it was given when it is a sweep folder or a --host this machine cannot listen on."""

from __future__ import annotations

import logging

import pytest

import fel
from fel.cli import main
from fel.errors import ConfigError
from fel.experiment import check_save_cycles


@pytest.mark.parametrize("push_time, warned", [(1.5, False), (2.0, True), (30.0, True)])
def test_a_push_after_the_run_ends_is_warned(root, caplog, push_time, warned):
    config = fel.load_config(root / "configs" / "biped.yaml",
                             [f"walker.push={{time: {push_time}, force: 50, duration: 0.1}}", "primitive.period=1.0"])
    with caplog.at_level(logging.WARNING, logger="fel"):
        check_save_cycles(config, 2)
    messages = [r.getMessage() for r in caplog.records if "walker.push" in r.getMessage()]
    assert bool(messages) == warned
    if warned:
        assert f"walker.push at {push_time:g} s never happens: the run ends at 2 s" in messages[0]


@pytest.mark.parametrize("override, accepted", [("learning.ilc.cutoff_hz=50", True),
                                                ("learning.ilc.cutoff_hz=50.5", False),
                                                ("learning.ilc.lead=99", True),
                                                ("learning.ilc.lead=100", False)])
def test_an_ilc_cutoff_above_nyquist_or_a_lead_of_a_cycle_is_refused(root, override, accepted):
    """configs/arm_ilc.yaml: 100 Hz, a 1 s period: the Nyquist frequency is 50 Hz and a cycle is 100 steps."""
    overrides = [override, "control.rate_hz=100", "primitive.period=1.0"]
    if accepted:
        fel.load_config(root / "configs" / "arm_ilc.yaml", overrides)
        return
    key = override.split("=")[0]
    with pytest.raises(ConfigError, match=key) as error:
        fel.load_config(root / "configs" / "arm_ilc.yaml", overrides)
    assert error.value.key == key and error.value.fix


def test_fel_view_on_a_sweep_folder_names_its_points(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    (sweep / "points" / "kd=8").mkdir(parents=True)
    (sweep / ".fel-sweep").write_text("")
    (sweep / "sweep.json").write_text("{}")
    assert main(["view", str(sweep)]) == 2
    err = capsys.readouterr().err
    assert "is a sweep folder" in err and f"fel view {sweep / 'points' / 'kd=8'}" in err


@pytest.mark.parametrize("host, fragment", [("10.255.255.1", "is not an address of this machine"),
                                            ("no.such.host.invalid", "is not a host name or address")])
def test_a_bad_host_is_named(arm_run, capsys, host, fragment):
    assert main(["view", str(arm_run), "--host", host]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "--host 127.0.0.1" in err and "no available port" not in err
