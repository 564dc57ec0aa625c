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
