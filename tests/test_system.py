"""The DelaySystem contract and its steady state, on problems with known answers."""

import numpy as np
import pytest

from coaxflow.system import DelaySystem, LinearForm, SignalSpace, steady_state


def _scalar_system(a=-1.0, ad=0.0, e=0.0, b=1.0, lam=2.0, delay=1.0, G=0.0, H=1.0):
    return DelaySystem.build(
        A=[[a]], A_delay=[[ad]], B=[[b]], E_costate=[[e]], delay=delay,
        generator=[[lam]], forcing=[[lam]], state_map=[[G]], input_map=[[H]],
        state_labels=("x",), input_labels=("u",), costate_labels=("d",),
    )


def test_build_rejects_bad_shapes_and_values():
    with pytest.raises(ValueError, match="shape"):
        DelaySystem.build(A=[[1, 0]], B=[[1]], delay=1.0, generator=[[1]], forcing=[[1]], state_map=[[0]],
                          input_map=[[0]], state_labels=("x",), input_labels=("u",), costate_labels=("d",))
    with pytest.raises(ValueError, match="delay"):
        _scalar_system(delay=0.0)
    with pytest.raises(ValueError, match="non-finite"):
        _scalar_system(a=np.nan)


def test_matrices_are_read_only():
    s = _scalar_system()
    with pytest.raises(ValueError):
        s.A[0, 0] = 3.0


def test_linear_form_algebra_reads_off_blocks():
    sp = SignalSpace(n=2, p=1, nc=1)
    f = 2.0 * sp.x(0) - sp.xd(1) + sp.c() - 0.5 * sp.T() + sp.u(0)
    assert f.x.tolist() == [[2.0, 0.0]]
    assert f.xd.tolist() == [[0.0, -1.0]]
    assert f.c.tolist() == [[1.0]] and f.T.tolist() == [[-0.5]] and f.u.tolist() == [[1.0]]
    m = np.array([[1.0], [3.0]]) @ f
    assert m.rows == 2 and m.x[1].tolist() == [6.0, 0.0]
    assert LinearForm.stack([f, f]).rows == 2
    assert not f.only("x", "u") and (sp.x(0) + sp.u(0)).only("x", "u")


def test_from_forms_rejects_delayed_terms_in_the_costate_load():
    sp = SignalSpace(n=1, p=1, nc=1)
    with pytest.raises(ValueError, match="co-state load"):
        DelaySystem.from_forms(derivatives=-sp.x(0), load=sp.xd(0), generator=[[1]], forcing=[[1]], delay=1.0,
                               state_labels=("x",), input_labels=("u",), costate_labels=("d",))


def test_window_gain_matches_closed_form():
    s = _scalar_system(lam=2.0)
    # ∫₀ˢ e^{−λu} du · λ = 1 − e^{−λs}
    assert s.window.window_gain(0.7)[0, 0] == pytest.approx(1 - np.exp(-1.4), rel=1e-13)
    assert s.window.decay(0.7)[0, 0] == pytest.approx(np.exp(-1.4), rel=1e-13)


@pytest.mark.parametrize("terminal", ["steady", "zero"])
def test_steady_state_of_a_scalar_system_with_costate_feedback(terminal):
    # ẋ = −x + e·c + u, f = x: steady x satisfies 0 = −x + e·(Φ T + (1 − Φ) x) + u.
    e, lam, tau, u = 0.3, 2.0, 0.8, 1.5
    s = _scalar_system(a=-1.0, e=e, lam=lam, delay=tau, G=1.0, H=0.0)
    ss = steady_state(s, [u], terminal=terminal)
    phi = np.exp(-lam * tau)
    x = u / (1 - e) if terminal == "steady" else u / (1 - e * (1 - phi))
    assert ss.x[0] == pytest.approx(x, rel=1e-12)
    assert ss.terminal[0] == pytest.approx(x if terminal == "steady" else 0.0, abs=1e-12)


def test_steady_state_rejects_unknown_terminal_and_singular_systems():
    s = _scalar_system()
    with pytest.raises(ValueError, match="terminal"):
        steady_state(s, [1.0], terminal="exact")
    with pytest.raises(np.linalg.LinAlgError):
        steady_state(_scalar_system(a=0.0, H=0.0), [1.0])


def _periodic_system(period=2.0 * np.pi):
    from coaxflow.periodic import Harmonics

    rng = np.random.default_rng(3)
    hA = Harmonics((3, 6), rng.standard_normal((2, 2, 2)), rng.standard_normal((2, 2, 2)))
    hG = Harmonics((3,), rng.standard_normal((1, 1, 2)), rng.standard_normal((1, 1, 2)))
    return DelaySystem.build(
        A=-np.eye(2), B=np.ones((2, 1)), delay=1.0, generator=[[2.0]], forcing=[[2.0]], state_map=[[1.0, 0.5]],
        input_map=[[0.0]], state_labels=("x", "y"), input_labels=("u",), costate_labels=("d",),
        period=period, periodic={"A": hA, "state_map": hG},
    )


def test_block_mean_names_fields_window_maps_and_output_parts():
    s = _scalar_system(a=-3.0, G=0.25)
    assert s.block_mean("A").tolist() == [[-3.0]]
    assert s.block_mean("state_map") is s.window.state_map and s.block_mean("state_map").tolist() == [[0.25]]
    sp = SignalSpace(n=1, p=1, nc=1)
    o = DelaySystem.from_forms(derivatives=-sp.x(0), load=sp.x(0), generator=[[1]], forcing=[[1]], delay=1.0,
                               state_labels=("x",), input_labels=("u",), costate_labels=("d",),
                               outputs={"y": 2.0 * sp.c() + sp.u(0)}, output_coords={"y": ("y",)})
    assert o.block_mean("y.E_costate").tolist() == [[2.0]] and o.block_mean("y.D").tolist() == [[1.0]]


def test_fourier_blocks_rebuild_the_block_in_harmonics_of_the_dynamics_period():
    s = _periodic_system()
    T = s.dynamics_period
    assert np.isclose(T, 2.0 * np.pi / 3.0)  # the gcd of the harmonics 3 and 6 present
    t = np.linspace(0.0, 7.0, 23)
    for name in ("A", "state_map", "B"):
        blocks = s.fourier_blocks(name, T)
        Om = 2.0 * np.pi / T
        rebuilt = sum(X[None] * np.exp(1j * j * Om * t)[:, None, None] for j, X in blocks.items())
        np.testing.assert_allclose(rebuilt.imag, 0.0, atol=1e-14)
        np.testing.assert_allclose(rebuilt.real, s.block(name, t), rtol=0, atol=1e-13)
    assert sorted(s.fourier_blocks("A", T)) == [-2, -1, 0, 1, 2]  # harmonics 3, 6 of ω are 1, 2 of Ω
    assert sorted(s.fourier_blocks("B", T)) == [0]
    with pytest.raises(ValueError, match="harmonic 3 of the declared period is not a harmonic"):
        s.fourier_blocks("A", T / 2.0)  # Ω' = 6ω: harmonic 3 of ω is half a harmonic of Ω'
    assert sorted(s.fourier_blocks("A", 2.0 * T)) == [-4, -2, 0, 2, 4]  # Ω' = 3ω/2: harmonics 3, 6 are 2, 4
