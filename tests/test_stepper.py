"""The real-time :class:`~coaxflow.stepper.Stepper`: agreement with ``solve(method="fast")``, state control."""

import warnings

import numpy as np
import pytest

from coaxflow.inputs import Sinusoid, Step
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers import solve
from coaxflow.stepper import Stepper, default_outputs
from coaxflow.system import steady_state

FLAP = Flapping(lock_number=5.0, p_squared=1.08)
PITCH = (1.0, 1.5)


@pytest.fixture(scope="module")
def system():
    return PocCoaxialRotor(spacing=1.0, flapping=FLAP).system()


def _reference(s, inputs, terminal, dt, steps):
    tr = solve(s, inputs=inputs, terminal=terminal, method="fast", dt=dt, t_end=dt * steps)
    return tr, np.column_stack([tr.output(s, "V_U")[:, 0], tr.output(s, "V_L")[:, 0], tr.x[:, 2], tr.x[:, 4]])


def test_default_outputs_are_velocities_and_flapping(system):
    assert default_outputs(system) == ("V_U", "V_L", "b_U", "b_L")
    st = Stepper(system, dt=0.02)
    assert st.labels == ("V_U", "V_L", "b_U", "b_L")
    rigid = PocCoaxialRotor(spacing=1.0).system()
    assert default_outputs(rigid) == ("V_U", "V_L")


@pytest.mark.parametrize("terminal", ["zero", "steady"])
def test_stepper_reproduces_solve_fast(system, terminal):
    dT = np.zeros(1) if terminal == "zero" else steady_state(system, PITCH).terminal
    st = Stepper(system, dt=0.02, terminal=terminal, steady_input=PITCH)
    np.testing.assert_array_equal(st.delta_T, dT)
    tr, ref = _reference(system, Step(PITCH), dT, 0.02, 300)
    ys = np.array([st.step(*PITCH) for _ in range(300)])
    np.testing.assert_allclose(ys, ref[1:], rtol=0, atol=1e-13)  # measured 5e-15
    np.testing.assert_allclose(st.x, tr.x[-1], atol=1e-13)
    assert st.t == pytest.approx(6.0)


def test_stepper_with_time_varying_pitch_is_close_to_solve(system):
    # the stepper holds the input with past samples only; solve knows the whole input history
    inp = Sinusoid(PITCH, (0.2, 0.1), 0.7)
    dt, n = 0.02, 300
    _, ref = _reference(system, inp, np.zeros(1), dt, n)
    st = Stepper(system, dt=dt)
    st.reset(u0=inp(np.array([0.0]))[0])
    ys = st.run(inp(dt * np.arange(1, n + 1)))
    assert np.max(np.abs(ys - ref[1:])) < 1e-6 * np.max(np.abs(ref))  # measured 2e-8


def test_run_equals_repeated_steps_and_reset(system):
    st = Stepper(system, dt=0.05)
    u = np.tile(PITCH, (120, 1))
    a = st.run(u)
    st.reset()
    b = np.array([st.step(row) for row in u])
    np.testing.assert_array_equal(a, b)
    st.reset()
    assert st.n == 0 and st.t == 0.0 and np.all(st.x == 0.0)
    np.testing.assert_array_equal(st.run(u), a)


def test_snapshot_restore_reproduces(system):
    st = Stepper(system, dt=0.05)
    st.run(np.tile(PITCH, (50, 1)))
    snap = st.snapshot()
    first = st.run(np.tile((1.2, 1.1), (80, 1)))
    st.restore(snap)
    assert st.n == 50
    np.testing.assert_array_equal(st.run(np.tile((1.2, 1.1), (80, 1))), first)
    twin = Stepper(system, dt=0.05)  # same configuration: a snapshot can branch onto it
    twin.restore(snap)
    np.testing.assert_array_equal(twin.run(np.tile((1.2, 1.1), (80, 1))), first)
    other = Stepper(system, dt=0.025)
    with pytest.raises(ValueError, match="different"):
        other.restore(snap)


def test_step_into_writes_the_step_outputs_in_place(system):
    st = Stepper(system, dt=0.05, outputs=("V_L", "F_U"))
    twin = Stepper(system, dt=0.05, outputs=("V_L", "F_U"))
    out = np.full(2, np.nan)
    u = np.array(PITCH)
    for _ in range(30):  # past d̄ = 1: V_L carries the delayed terms
        res = st.step_into(u, out)
        assert res is out
        np.testing.assert_array_equal(out, twin.step(u))
    assert st.labels == ("V_L", "F_U")
    tr = solve(system, inputs=Step(PITCH), terminal=np.zeros(1), method="fast", dt=0.05, t_end=1.5)
    np.testing.assert_allclose(out, [tr.output(system, "V_L")[-1, 0], tr.output(system, "F_U")[-1, 0]], atol=1e-13)


def test_bad_inputs_raise(system):
    with pytest.raises(ValueError, match="at least 4 steps"):
        Stepper(system, dt=0.3)  # d̄ = 1: fewer than 4 steps per delay
    with pytest.raises(ValueError, match="steady_input"):
        Stepper(system, dt=0.05, terminal="steady")
    with pytest.raises(ValueError, match="terminal"):
        Stepper(system, dt=0.05, terminal="hot")
    with pytest.raises(ValueError, match="unknown output"):
        Stepper(system, dt=0.05, outputs=("V_X",))
    st = Stepper(system, dt=0.05)
    with pytest.raises(ValueError, match="2 inputs"):
        st.reset(u0=(1.0,))
    st.step(*PITCH)
    with pytest.raises(ValueError, match="non-finite"):
        st.step(np.nan, 1.0)
    with pytest.raises(TypeError, match="numbers"):
        st.step("1.0", 1.0)
    with pytest.raises(TypeError, match="numbers"):
        st.step(True, 1.0)
    with pytest.raises(ValueError, match="beyond"):
        st.step(1e306, 1.0)
    assert st.n == 1  # a rejected input does not advance
    snap = st.snapshot()
    bad = type(snap)(state=np.full_like(snap.state, np.nan), inputs=snap.inputs, step_index=snap.step_index,
                     started=snap.started, u0=snap.u0, fingerprint=snap.fingerprint)  # fmt: skip
    with pytest.raises(ValueError, match="non-finite"):
        st.restore(bad)


def test_infinite_blade_stepper_matches_solve():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = InfiniteBladeCoaxial(states=2, flapping=FLAP).system()
    pitch = (0.05, 0.05)
    st = Stepper(s, dt=0.1)
    ys = st.run(np.tile(pitch, (250, 1)))  # t = 25 > 2 d̄
    tr = solve(s, inputs=Step(pitch), terminal=np.zeros(s.n_costates), method="fast", dt=0.1, t_end=25.0)
    ref = np.hstack([tr.output(s, name) for name in st.outputs if name in s.outputs])
    nv = ref.shape[1]
    np.testing.assert_allclose(ys[:, :nv], ref[1:], rtol=0, atol=1e-13 * np.max(np.abs(ref)))
    assert len(st.labels) == ys.shape[1]


def test_step_needs_one_value_per_input():
    s = PocCoaxialRotor(spacing=1.0).system()
    st = Stepper(s, dt=0.05)
    with pytest.raises(ValueError, match="expected 2 inputs"):
        st.step(1.0)
    with pytest.raises(ValueError, match="expected 2 inputs"):
        st.step(1.0, 2.0, 3.0)
    assert st.n == 0  # nothing advanced
    st.step(1.0, 2.0)
    assert st.n == 1


def test_from_config_takes_a_config_a_mapping_or_a_path(tmp_path):
    from coaxflow.config import parse_config

    table = {"model": {"kind": "poc-coaxial", "spacing": 0.5}, "solver": {"dt": 0.025, "t_end": 1.0}}
    path = tmp_path / "c.toml"
    path.write_text('[model]\nkind = "poc-coaxial"\nspacing = 0.5\n[solver]\ndt = 0.025\nt_end = 1.0\n')
    runs = []
    for cfg in (parse_config(table), table, path, str(path)):
        st = Stepper.from_config(cfg, check_stability=False)
        runs.append(st.run(np.tile(st.trim_pitch, (40, 1))))
    for r in runs[1:]:
        np.testing.assert_array_equal(r, runs[0])
    with pytest.raises(TypeError, match="mapping of tables"):
        Stepper.from_config(42)
