"""The ``fast`` kernel specialised to a plan's sizes (``kernel="specialised"``).

It is the generic kernel's source with the plan's header values written in, so it must give the
generic kernel's results up to round-off (the compiler may reassociate the fixed-length sums), on
every kind of step: whole and fractional delays, transients, periodic coefficients, the stepper.
"""

from pathlib import Path

import numpy as np
import pytest

from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers import _fast_specialise as spec
from coaxflow.solvers.fast import build_plan, fast_trajectory
from coaxflow.stepper import Stepper
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads

FLAP = Flapping(lock_number=5.0, p_squared=1.08)
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "poc_coaxial.toml"


@pytest.fixture(scope="module", autouse=True)
def _kernel_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("COAXFLOW_KERNEL_CACHE", str(tmp_path_factory.mktemp("kernels")))
    yield
    mp.undo()


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def _fractional_plan(scale=1.0):
    s = PocCoaxialRotor(k=1.0, h=2.0, spacing=1.0, flapping=FLAP).system()
    pitch = pitch_for_loads(s, {"F_U": (0, 0.5), "F_L": (0, 0.5)}).pitch
    return build_plan(s, 0.0123, scale * steady_state(s, pitch).terminal), pitch


def test_specialised_solve_agrees_with_the_generic_kernel_with_a_fractional_delay():
    # φ = 0.30: the special step at d̄, the kink corrections and the step holding 2d̄ all run
    plan, pitch = _fractional_plan()
    assert plan.grid.phi > 0.2
    u = np.tile(pitch, (4001, 1))
    u[2000:] *= 1.1  # a second step input, well after the transient
    a = fast_trajectory(plan, u, kernel="specialised")
    b = fast_trajectory(plan, u)
    # measured: 7.6e-16 (x) and 8.0e-16 (c)
    assert _rel(a.x, b.x) <= 1e-13 and _rel(a.costate, b.costate) <= 1e-13
    text = next(spec.cache_dir().glob("fastk_*.py")).read_text()
    assert "I[I_NC]" not in text and "I[O_PHIA]" not in text  # the header reads are literals


def test_specialised_stepper_agrees_with_the_generic_one_on_a_periodic_system():
    m = FiniteBladeCoaxial(blades=3, harmonics=3, states=2, sigma=0.09, lift_slope=5.9, freestream=0.13, climb=0.05,
                           spacing=0.3, flapping=FLAP)  # fmt: skip
    s = m.system()
    dt = s.dynamics_period / 40
    gen, sp = (Stepper(s, dt=dt, kernel=k) for k in ("generic", "specialised"))
    u = np.tile([0.16, 0.18], (600, 1))
    u[300:] += 0.01
    ya, yb = sp.run(u), gen.run(u)
    # measured: 1.3e-15
    assert _rel(ya, yb) <= 1e-13


def test_a_specialised_kernel_is_found_by_its_plan_layout():
    a, _ = _fractional_plan()
    module = spec.specialised_kernel(a)  # compiled by the first test of this module
    np.testing.assert_array_equal(module.HEADER, a.I[: module.HEADER.size])
    same, _ = _fractional_plan(scale=0.5)  # other values, the same sizes and offsets
    assert not np.array_equal(same.F, a.F)
    assert spec.kernel_for(same, "specialised") is module  # memoized, by the header alone
    s = PocCoaxialRotor(k=1.0, h=2.0, spacing=1.0).system()
    b = build_plan(s, 0.05, np.zeros(1))  # another header: another module
    other = spec.kernel_for(b, "specialised")
    assert other is not module and not np.array_equal(other.HEADER[: module.HEADER.size], module.HEADER)
    np.testing.assert_array_equal(other.HEADER, b.I[: other.HEADER.size])


def test_unknown_kernel_is_refused_by_name():
    s = PocCoaxialRotor(k=1.0, h=2.0, spacing=1.0).system()
    with pytest.raises(ValueError, match=r"kernel must be one of \('generic', 'specialised'\), got 'fastest'"):
        Stepper(s, dt=0.05, kernel="fastest")
    with pytest.raises(ValueError, match="kernel must be one of"):
        fast_trajectory(build_plan(s, 0.05, np.zeros(1)), np.zeros((5, 2)), kernel="fastest")
    with pytest.raises(ValueError, match="got 'fastest'"):  # from_config hands the choice on
        Stepper.from_config(EXAMPLE, kernel="fastest")


@pytest.mark.filterwarnings("ignore::coaxflow.solvers._fast_specialise.KernelBuildWarning")
def test_the_stepper_defaults_to_the_specialised_kernel(monkeypatch):
    # the periodic system of the stepper test above: its kernel is compiled there already
    m = FiniteBladeCoaxial(blades=3, harmonics=3, states=2, sigma=0.09, lift_slope=5.9, freestream=0.13, climb=0.05,
                           spacing=0.3, flapping=FLAP)  # fmt: skip
    s = m.system()
    dt = s.dynamics_period / 40
    monkeypatch.delenv("COAXFLOW_STEPPER_KERNEL", raising=False)
    st = Stepper(s, dt=dt)
    assert st.kernel == "specialised" and st._kern is Stepper(s, dt=dt, kernel="specialised")._kern is not spec.K
    u = np.tile([0.16, 0.18], (200, 1))
    assert _rel(st.run(u), Stepper(s, dt=dt, kernel="generic").run(u)) <= 1e-13
    monkeypatch.setenv("COAXFLOW_STEPPER_KERNEL", "generic")
    assert Stepper(s, dt=dt).kernel == "generic"
    monkeypatch.setenv("COAXFLOW_STEPPER_KERNEL", "fastest")
    with pytest.raises(ValueError, match="COAXFLOW_STEPPER_KERNEL must be one of"):
        Stepper(s, dt=dt)


def test_the_first_build_of_a_size_is_announced_once(monkeypatch, tmp_path):
    monkeypatch.setenv("COAXFLOW_KERNEL_CACHE", str(tmp_path / "fresh"))
    header = spec._header(_fractional_plan()[0])
    with pytest.warns(spec.KernelBuildWarning, match=r"^compiling the step kernel specialised to this model's sizes"):
        path = spec.module_file(header, "k" * 20)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert spec.module_file(header, "k" * 20) == path  # cached: no second announcement
