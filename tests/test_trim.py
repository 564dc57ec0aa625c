"""Load-sharing trim (trim.pitch_for_loads) on constant-coefficient systems: its refusals.

The trimmed values themselves are checked against closed forms where the models are tested
(Table 3-1 and D.16-D.17 in tests/models/test_poc.py, App. D in tests/models/test_infinite_oracle.py
and tests/models/test_finite_oracle.py); periodic systems in tests/test_trim_periodic.py.
"""

import numpy as np
import pytest

from coaxflow.models.poc import PocCoaxialRotor
from coaxflow.trim import pitch_for_loads


def test_one_target_per_control_input():
    s = PocCoaxialRotor(k=0.8, h=1.3).system()
    with pytest.raises(ValueError, match=r"^need 2 load targets for 2 control inputs, got 1$"):
        pitch_for_loads(s, {"F_U": (0, 0.5)})


def test_two_targets_that_are_one_condition_are_refused_as_singular():
    """In a steady state α_U = F_U (eq. 3.18 with α* = 0), so V_UU = α_U and F_U set the same pitch
    combination: the 2×2 load sensitivity is singular to round-off (cond ≈ 3e16, finite)."""
    s = PocCoaxialRotor(k=0.8, h=1.3, spacing=1.0).system()
    with pytest.raises(np.linalg.LinAlgError, match=r"^load-sharing trim is singular \(cond = "):
        pitch_for_loads(s, {"F_U": (0, 0.5), "V_UU": (0, 0.5)})
