"""`coaxflow init` (issue 28, item 8): a template for every kind and every trim mode it takes, each
valid as written, and the §5.3 case (examples/finite_blade.toml) with flapping."""

import math
import tomllib
import warnings
from pathlib import Path

import pytest

import coaxflow
from coaxflow.cli.tools import template
from coaxflow.config import StepAdjustedWarning
from coaxflow.models import MODELS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("kind, mode", [(k, m) for k, cls in MODELS.items() for m in cls.config_table.trim_modes])
def test_a_template_for_every_trim_mode_is_valid_as_written(kind, mode):
    text = template(kind, mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StepAdjustedWarning)  # its dt and t_end are on the grid already
        cfg = coaxflow.parse_config(tomllib.loads(text))
    assert cfg.model.kind == kind and cfg.trim.mode == mode


def test_the_section_5_3_case_is_the_example_file():
    cfg = coaxflow.parse_config(tomllib.loads(template("finite-blade", case="5.3")))
    ref = coaxflow.load_config(EXAMPLES / "finite_blade.toml")
    assert cfg.model == ref.model and cfg.model.flapping and cfg.trim == ref.trim and cfg.output == ref.output
    assert cfg.solver.terminal == "zero" and cfg.solver.t_end == pytest.approx(10 * math.pi)
    assert cfg.solver.dt == pytest.approx(2 * math.pi / 3 / 42)  # the template's step: ≤ 0.05, dividing T
    assert coaxflow.trim(cfg).pitch[0] == pytest.approx(0.1605)
