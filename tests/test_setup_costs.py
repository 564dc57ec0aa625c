"""``coaxflow bench --setup`` (issue 25 item 5): the stages of one run, each configuration in a
fresh interpreter."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coaxflow.setup_costs import STAGES, format_setup

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_cli_bench_setup_json_and_refusals(tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    out = tmp_path / "setup.json"
    res = CliRunner().invoke(app, ["bench", "--setup", "--config", str(EXAMPLES / "poc_coaxial.toml"), "--json", str(out)])
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(out.read_text())
    assert rec["kind"] == "poc-coaxial" and tuple(rec["seconds"]) == STAGES
    assert all(v >= 0.0 for v in rec["seconds"].values())
    assert rec["seconds"]["import"] > 0.0 and rec["seconds"]["result"] > 0.0
    assert rec["total"] == pytest.approx(sum(rec["seconds"].values()), rel=1e-12)
    assert rec["steps_count"] == 500  # t_end = 10, dt = 0.02 in the example
    assert rec["per_step_us"] == pytest.approx(1e6 * rec["seconds"]["steps"] / 500, rel=1e-12)
    table = format_setup([rec])
    assert table.splitlines()[0].split()[:2] == ["config", "import"] and "poc_coaxial.toml" in table
    assert "poc_coaxial.toml" in res.stdout and "µs/step" in res.stdout
    bad = CliRunner().invoke(app, ["bench", "--config", str(EXAMPLES / "poc_coaxial.toml")])
    assert bad.exit_code == 2 and bad.stderr.startswith("coaxflow: error: --config: only with --setup")
    missing = CliRunner().invoke(app, ["bench", "--setup", "--config", str(tmp_path / "nope.toml")])
    assert missing.exit_code == 2 and "--config:" in missing.stderr
