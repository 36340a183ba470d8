"""``mapmgr config dump`` / ``check``: the dump reads back to the same configuration."""
from __future__ import annotations

import yaml
from click.testing import CliRunner

from cli.config import config_group
from mapmgr.config import load_config


def test_dump_round_trips_and_applies_overlay(tmp_path):
    overlay = tmp_path / "params.yaml"
    overlay.write_text("range_thr: 12.5\nenvironment_detector:\n  deriv_door_thr: 0.7\n")
    r = CliRunner().invoke(config_group, ["dump", "--config", str(overlay)])
    assert r.exit_code == 0, r.output
    dumped = tmp_path / "dumped.yaml"
    dumped.write_text(r.output)
    data = yaml.safe_load(r.output)
    assert data["range_thr"] == 12.5 and data["environment_detector"]["deriv_door_thr"] == 0.7
    assert "range_thr" not in data["config_choice"]  # the seed's key appears once
    assert load_config(dumped) == load_config(overlay)


def test_check_names_an_unknown_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("feature_matching:\n  NNDR_sfit: 0.7\n")
    r = CliRunner().invoke(config_group, ["check", str(bad)], standalone_mode=False)
    assert "unknown key 'NNDR_sfit'" in str(r.exception) and "NNDR_sift" in str(r.exception)
