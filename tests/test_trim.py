"""Load-sharing trim (trim.pitch_for_loads) on constant-coefficient systems: its refusals.

The trimmed values themselves are checked against closed forms where the models are tested
(Table 3-1 and D.16-D.17 in tests/models/test_poc.py, App. D in tests/models/test_infinite_oracle.py
and tests/models/test_finite_oracle.py); periodic systems in tests/test_trim_periodic.py.
"""

import pytest

from coaxflow.models.poc import PocCoaxialRotor
from coaxflow.trim import pitch_for_loads


def test_one_target_per_control_input():
    s = PocCoaxialRotor(k=0.8, h=1.3).system()
    with pytest.raises(ValueError, match=r"^need 2 load targets for 2 control inputs, got 1$"):
        pitch_for_loads(s, {"F_U": (0, 0.5)})
