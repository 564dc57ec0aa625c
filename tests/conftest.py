import os

# The stepper's default kernel is the specialised one (one ~15 s compilation per model size,
# cached on disk). The suite builds steppers and FMUs of many sizes and would pay that on a cold
# cache in every CI run, so it runs the generic kernel unless a test names one; the default itself
# is tested in tests/test_fast_specialise.py. Set here, at import, so that subprocesses inherit it.
os.environ.setdefault("COAXFLOW_STEPPER_KERNEL", "generic")

import numpy as np  # noqa: E402
from hypothesis import settings  # noqa: E402

# Property tests draw the same examples in every run (a CI run must not fail on an example no
# earlier run met: test_geometry's round trip did, at the edge of its tolerance). Explore with
# `HYPOTHESIS_PROFILE=explore python -m pytest` when changing a property or the code under it.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
import pytest  # noqa: E402

from coaxflow.inputs import Step  # noqa: E402
from coaxflow.models.poc import Flapping, PocCoaxialRotor  # noqa: E402
from coaxflow.solvers import solve  # noqa: E402
from coaxflow.system import steady_state  # noqa: E402
from coaxflow.trim import pitch_for_loads  # noqa: E402

FLAP = Flapping(lock_number=5.0, p_squared=1.08)


#: Feedback parameters that tell k from h (and from 1) wherever a value is checked (issue 15).
K_POC, H_POC = 0.8, 1.3


def run_poc_coaxial(d, *, flapping=None, terminal="steady", method="convolution", dt=0.05, t_end=6.0, delta_T=None,
                    k=K_POC, h=H_POC):  # fmt: skip
    """Load-shared proof-of-concept coaxial run; returns (system, trajectory, pitch)."""
    system = PocCoaxialRotor(k=k, h=h, spacing=d, flapping=flapping).system()
    pitch = pitch_for_loads(system, {"F_U": (0, 0.5), "F_L": (0, 0.5)}).pitch
    if delta_T is None:
        delta_T = steady_state(system, pitch).terminal if terminal == "steady" else np.zeros(1)
    traj = solve(system, inputs=Step(tuple(pitch)), terminal=delta_T, method=method, dt=dt, t_end=t_end)
    return system, traj, pitch


@pytest.fixture(autouse=True)
def _cold_coupling_caches_under_mutmut():
    """Under mutmut (MUTANT_UNDER_TEST set) every test starts with empty coupling caches: its forked
    workers inherit the caches of the process they fork from, and a mutant in a function behind
    them (theta_rule, the shape tables) would otherwise never run (docs/testing.md)."""
    if os.environ.get("MUTANT_UNDER_TEST"):
        from coaxflow import coupling

        coupling.on_disk_integrals.cache_clear()
        coupling._off_disk.cache_clear()
    yield


@pytest.fixture
def flap():
    return FLAP
