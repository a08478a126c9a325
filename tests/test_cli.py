"""The user's commands, through their --json output."""

import json

from typer.testing import CliRunner

from glasstwin.cli import app
from tests.conftest import ROOT


def test_bound_json():
    result = CliRunner().invoke(app, ["bound", str(ROOT / "layouts/extension.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    b = json.loads(result.output)
    assert b["bound_per_h"] > 0 and b["motion"]["w_s"] > 0 and b["motion"]["s_s"] is not None


def test_run_json_fields():
    result = CliRunner().invoke(
        app, ["run", str(ROOT / "layouts/basic.yaml"), "--policy", "backward", "--hours", "0.1", "--json"]
    )
    assert result.exit_code == 0, result.output
    k = json.loads(result.output)
    for key in (
        "throughput_per_h",
        "bound_per_h",
        "delivered",
        "broken",
        "dropped",
        "sim_hours",
        "motion",
        "fraction_of_bound",
    ):
        assert key in k
    assert k["delivered"] > 0


def test_run_unknown_policy_is_exit_2():
    result = CliRunner().invoke(app, ["run", str(ROOT / "layouts/basic.yaml"), "--policy", "smart"])
    assert result.exit_code == 2 and "unknown policy" in result.output


def test_help_on_every_command():
    for cmd in ("validate", "schema", "build-layout", "bound", "run"):
        result = CliRunner().invoke(app, [cmd, "--help"])
        assert result.exit_code == 0 and "Usage" in result.output
