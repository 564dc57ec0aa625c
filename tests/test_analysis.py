"""Linear analysis (coaxflow.analysis, docs/analysis.md): characteristic roots against an independent
mpmath solution of the proof of concept's characteristic equation and against exponents fitted
to `coaxflow run` time histories; frequency responses against steady sinusoid runs; stability of
an unstable configuration; the CLI commands."""

import json
import math
import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest

import coaxflow
from coaxflow import analysis as an
from coaxflow.models import build_model
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor

LAM = 2.0 * math.pi / 3.0
FLAP = {"flapping": True, "lock_number": 5.0, "p_squared": 1.08}


def _cfg(model, *, solver=None, trim=None, inp=None, output=None):
    data = {"model": model}
    if trim is not None:
        data["trim"] = trim
    if solver is not None:
        data["solver"] = solver
    if inp is not None:
        data["input"] = inp
    if output is not None:
        data["output"] = output
    return coaxflow.parse_config(data)


# ---------------------------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------------------------


def _poc_characteristic(k, h, d, lam=LAM):
    """det of the proof of concept's 2×2 characteristic matrix, written from eqs. 3.18-3.26 alone:
    α_U* = λ(F_U − α_U), F_U = θ_U − kα_U − qα_L (q = h e^{−λd});
    α_L* = λ(θ_L − kα_L − h V_LU − α_L), V_LU = α_U(t−d) + ∫₀^d λ e^{−λ(d−τ)} F_U(t−τ) dτ."""
    q = h * mp.exp(-lam * d)

    def f(s):
        w = (mp.exp(-s * d) - mp.exp(-lam * d)) / (lam - s) if abs(lam - s) > 1e-30 else d * mp.exp(-lam * d)
        a = s + lam * (1 + k)
        return a * (a - lam**2 * h * q * w) - lam * q * lam * h * (mp.exp(-s * d) - lam * k * w)

    return f


def _mp_roots(f, re_grid, im_grid):
    """Distinct roots of f found by mpmath's secant iteration from every start of a grid (Im ≥ 0)."""
    mp.mp.dps = 30
    found = []
    for x in re_grid:
        for y in im_grid:
            try:
                z = mp.findroot(f, mp.mpc(x, y), tol=1e-25, maxsteps=60)
            except (ValueError, ZeroDivisionError):
                continue
            if abs(f(z)) > 1e-15:
                continue
            z = complex(z)
            z = complex(z.real, abs(z.imag)) if abs(z.imag) > 1e-12 else complex(z.real, 0.0)
            if not any(abs(z - u) < 1e-9 * max(1.0, abs(z)) for u in found):
                found.append(z)
    return sorted(found, key=lambda z: -z.real)


def _pencil(y, dt, modes):
    """Matrix-pencil estimate of the exponents of a sum of ``modes`` damped exponentials."""
    N = y.size
    P = N // 2
    Y = np.array([y[i : i + P + 1] for i in range(N - P)])
    _, _, Vh = np.linalg.svd(Y, full_matrices=False)
    V = Vh[:modes].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    return np.log(z.astype(complex)) / dt


def _nearest(values, s):
    values = np.asarray(values)
    return values[np.argmin(np.abs(values - s))]


# ---------------------------------------------------------------------------------------------
# the window transform and the characteristic matrix
# ---------------------------------------------------------------------------------------------


def test_window_transform_equals_its_defining_integral():
    # W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ by composite Gauss-Legendre quadrature of the matrix
    # exponential, incl. s at an eigenvalue of Λ (the removable singularity of the closed form
    # (Λ − sI)⁻¹(e^{−sd̄} − e^{−Λd̄})) and just beside it
    import scipy.linalg

    system = InfiniteBladeCoaxial(states=3, freestream=0.5, spacing=1.0).system()
    Lam = system.window.generator
    d = system.delay
    mu = np.sort(np.linalg.eigvals(Lam).real)
    x, wq = np.polynomial.legendre.leggauss(30)
    edges = np.linspace(0.0, d, 9)
    taus = np.concatenate([(a + b) / 2 + (b - a) / 2 * x for a, b in zip(edges[:-1], edges[1:])])
    wts = np.concatenate([(b - a) / 2 * wq for a, b in zip(edges[:-1], edges[1:])])
    kern = np.stack([scipy.linalg.expm(-Lam * (d - tau)) for tau in taus])
    for s in (0.3 + 0.2j, complex(mu[0]), complex(mu[1]) + 1e-7j, -0.5 + 4.0j, 2.5j, -3.0 + 0.1j):
        ref = np.einsum("q,qij->ij", wts * np.exp(-s * taus), kern)
        W = an.window_transform(system, s)
        assert np.max(np.abs(W - ref)) <= 1e-12 * np.max(np.abs(ref)), s


def test_derivative_of_the_characteristic_matrix():
    ch = an.Characteristic(InfiniteBladeCoaxial(states=3, flapping=Flapping(5.0, 1.08)).system())
    for s in (-0.2 + 0.7j, 0.05 - 1.3j, complex(np.linalg.eigvals(ch.Lam)[0].real)):
        _, dD = ch.matrix_and_derivative(s)
        h = 1e-5
        fd = (ch.matrix(s + h) - ch.matrix(s - h)) / (2 * h)
        assert np.max(np.abs(dD - fd)) <= 1e-7 * np.max(np.abs(dD))


def test_eigen_and_block_exponential_forms_of_the_window_agree():
    # eq. 1.4 (eigen-decomposition of Λ) against eq. 1.5 (Van Loan block exponential), also in T(s)
    system = InfiniteBladeCoaxial(states=4, flapping=Flapping(5.0, 1.08)).system()
    eig, vl = an.Characteristic(system), an.Characteristic(system)
    vl.use_eigen = False
    rows = an._output_rows(system, "V_L", None)
    for s in (0.3 + 0.2j, -0.5 + 4.0j, 2.5j, complex(np.linalg.eigvals(system.window.generator)[0].real)):
        (D1, d1), (D2, d2) = eig.matrix_and_derivative(s), vl.matrix_and_derivative(s)
        assert np.max(np.abs(D1 - D2)) <= 1e-14 * np.max(np.abs(D1))
        assert np.max(np.abs(d1 - d2)) <= 1e-14 * np.max(np.abs(d1))
        np.testing.assert_allclose(eig.matrices([s])[0], D1, rtol=0, atol=1e-15 * np.max(np.abs(D1)))
        T1, T2 = eig.transfer(s, rows, 0), vl.transfer(s, rows, 0)
        assert np.max(np.abs(T1 - T2)) <= 1e-13 * np.max(np.abs(T1))  # measured 4e-15 … 2e-14


# ---------------------------------------------------------------------------------------------
# roots: proof of concept against mpmath
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "k, h, d, re_grid, im_grid",
    [
        (1.0, 1.0, 1.0, np.arange(-9.5, 1.0, 1.5), np.arange(0.0, 26.0, 2.5)),  # Table 3-1 case 2
        (0.0, 100.0, 1.0, [-1.0, 0.5, 2.0, 10.0, 20.0, 30.0], np.arange(0.0, 26.0, 2.5)),  # unstable
        (1.0, 1.0, 0.2, np.arange(-60.0, 1.0, 4.0), np.arange(0.0, 90.0, 8.0)),  # short delay: roots far left
    ],
)
def test_poc_roots_match_mpmath(k, h, d, re_grid, im_grid):
    ref = _mp_roots(_poc_characteristic(k, h, d), re_grid, im_grid)
    spec = an.roots(PocCoaxialRotor(k=k, h=h, spacing=d).system(), n=5)
    assert spec.verification in ("argument principle", "resolution")
    got = [r.value for r in spec.roots]
    for s in got:  # every root we report is a root of the independent equation ...
        z = _nearest(ref, s)
        assert abs(z - s) <= 1e-11 * max(1.0, abs(s)), (s, z)
    edge = got[-1].real
    for z in ref:  # ... and none of its roots right of our last one is missing
        if z.real > edge + 1e-9:
            assert min(abs(z - s) for s in got) <= 1e-9 * max(1.0, abs(z)), z
    for r in spec.roots:
        assert r.residual < 1e-12 and r.newton_steps <= 10


def test_poc_single_rotor_root_is_closed_form():
    # no delayed term reaches the single rotor's dynamics: the only root is −(k+1)λ (eq. 3.33)
    spec = an.roots(_cfg({"kind": "poc-single", "k": 1.5}), n=3)
    assert len(spec.roots) == 1
    assert spec.roots[0].value == pytest.approx(-(2.5) * LAM, rel=1e-14)


def test_unstable_configuration_is_reported_with_its_root():
    cfg = _cfg({"kind": "poc-coaxial", "k": 0.0, "h": 100.0})
    st = an.stability(cfg)
    ref = _mp_roots(_poc_characteristic(0.0, 100.0, 1.0), [20.0, 30.0], [0.0])[0]
    assert not st.stable
    assert st.unstable_count == 7  # one real root and three pairs (mpmath: 25.876, 1.61±5.34i, 0.890±11.3i, 0.279±17.4i)
    assert st.rightmost.value == pytest.approx(ref, rel=1e-12)
    assert st.rightmost.dominant()[0] == "alpha_L"
    assert "unstable" in st.message() and "25.876" in st.message()
    assert "unstable" in an.stability_warning(cfg)
    assert an.stability_warning(_cfg({"kind": "poc-coaxial"})) is None


def test_argument_principle_counts_roots_right_of_a_line():
    system = PocCoaxialRotor(k=0.0, h=100.0).system()
    # 25.876, 1.610±5.343i, 0.890±11.28i, 0.279±17.42i, −0.252±23.63i, −0.724±29.86i
    assert [an.count_roots(system, s).count for s in (30.0, 1.0, 0.5, 0.0, -0.5, -1.0)] == [0, 3, 5, 7, 9, 11]


def test_periodic_systems_are_refused():
    class Periodic:
        is_periodic = True

    class Model:
        def system(self):
            return Periodic()

    with pytest.raises(an.AnalysisInputError, match="periodic"):
        an.roots(Model())


# ---------------------------------------------------------------------------------------------
# roots against time histories of `coaxflow run`
# ---------------------------------------------------------------------------------------------


def test_unstable_growth_rate_matches_a_run():
    cfg = _cfg({"kind": "poc-coaxial", "k": 0.0, "h": 100.0}, solver={"dt": 0.0005, "t_end": 2.0, "terminal": "zero"})
    ds = coaxflow.run(cfg)
    t, y = ds.t.values, ds.V_L.values.ravel()
    m = t >= 1.0 - 1e-9
    fitted = _pencil(y[m][::20], 0.01, 1)[0]
    s = an.roots(cfg, n=1).rightmost.value
    assert abs(fitted - s) <= 1e-9 * abs(s)  # measured 2.3e-10 (4th-order solver error: 3.5e-9 at dt = 0.001)


def test_flapping_roots_match_a_run():
    # proof of concept with flapping, d = 2: after t = 15 only the two flapping pairs are left
    cfg = _cfg({"kind": "poc-coaxial", "spacing": 2.0, **FLAP}, solver={"dt": 0.01, "t_end": 60.0})
    ds = coaxflow.run(cfg)
    system = build_model(cfg).system()
    y_ss = coaxflow.trim(cfg).steady.output(system, "V_L")[0]
    t = ds.t.values
    m = t >= 15.0 - 1e-9
    fitted = _pencil(ds.V_L.values.ravel()[m][::10] - y_ss, 0.1, 4)
    spec = an.roots(cfg, n=2)
    for r in spec.roots:
        assert r.dominant()[0] in ("b_L", "b_U")
        z = _nearest(fitted, r.value)
        assert abs(z - r.value) <= 1e-9 * abs(r.value)  # measured 2e-12 … 7e-12


def test_infinite_blade_roots_match_a_run():
    cfg = _cfg({"kind": "infinite-blade", "states": 4, **FLAP}, trim={"C_T": 0.01},
               solver={"dt": 0.05, "t_end": 200.0}, output={"r": [0.7]})
    ds = coaxflow.run(cfg)
    system = build_model(cfg).system()
    tr = coaxflow.trim(cfg)
    t = ds.t.values
    m = t >= 50.0 - 1e-9
    i = system.state_labels.index("b_L")
    fitted = _pencil(ds.b_L.values.ravel()[m][::5] - tr.steady.x[i], 0.25, 11)
    spec = an.roots(cfg, n=3)
    assert spec.roots[0].value.imag == 0.0 and spec.roots[1].oscillatory
    for r, tol in zip(spec.roots, (1e-7, 1e-7, 1e-6)):  # measured 7e-9 … 8e-9, 7e-9 … 1.1e-8, 7e-8 … 9e-8
        z = _nearest(fitted, r.value)
        assert abs(z - r.value) <= tol * abs(r.value), (r.value, z)


# ---------------------------------------------------------------------------------------------
# frequency response against steady sinusoid runs
# ---------------------------------------------------------------------------------------------


def _sinusoid_response(model, inp, out, w, dt, settle, *, trim=None, output=None, station=0, amp=1e-3):
    """T(iω) fitted from a run with θ = θ̄ + a sin(ωt): y ≈ ȳ + Im(a T e^{iωt}) over two periods."""
    period = 2.0 * math.pi / w
    t_end = round((settle + 2 * period) / dt) * dt
    ampl = [0.0, 0.0] if model["kind"] != "poc-single" else [0.0]
    ampl[("theta_U", "theta_L").index(inp)] = amp
    cfg = _cfg(model, trim=trim, output=output, solver={"dt": dt, "t_end": t_end},
               inp={"shape": "sinusoid", "amplitude": ampl, "frequency": w})
    ds = coaxflow.run(cfg)
    t = ds.t.values
    y = ds[out].values.reshape(t.size, -1)[:, station]
    m = t >= t_end - 2 * period - 1e-9
    X = np.column_stack([np.ones(m.sum()), np.sin(w * t[m]), np.cos(w * t[m])])
    c, *_ = np.linalg.lstsq(X, y[m], rcond=None)
    return cfg, complex(c[1], c[2]) / amp  # a sin + b cos = Im((a + ib) e^{iωt})


@pytest.mark.parametrize(
    "inp, out, w, dt",
    [
        ("theta_U", "V_L", 0.05, 0.01),  # far below the inflow time constant 1/(λ(1+k)) = 0.24
        ("theta_L", "V_U", 0.5, 0.01),
        ("theta_U", "V_L", 20.0, 0.0025),  # far above it
        ("theta_L", "V_L", 20.0, 0.0025),
        ("theta_L", "F_L", 20.0, 0.0025),  # a load: the direct path D of eq. 1.9
        ("theta_U", "F_L", 0.5, 0.01),  # the upper pitch in the lower load through the window (E_c W K H)
    ],
)
def test_poc_frequency_response_matches_sinusoid_runs(inp, out, w, dt):
    cfg, fitted = _sinusoid_response({"kind": "poc-coaxial"}, inp, out, w, dt, settle=40.0)
    T = an.frequency_response(cfg, input=inp, output=out, freq=[w]).response[0, 0]
    assert abs(fitted - T) <= 1e-5 * abs(T)  # measured 3e-14 … 9.4e-8 (F_L: 1e-8, 4e-12)


@pytest.mark.parametrize("out, w", [("V_L", 0.05), ("b_L", 0.05), ("V_L", 3.0), ("b_L", 3.0)])
def test_infinite_blade_frequency_response_matches_sinusoid_runs(out, w):
    model = {"kind": "infinite-blade", "states": 4, **FLAP}
    cfg, fitted = _sinusoid_response(model, "theta_U", out, w, 0.01, settle=250.0, trim={"C_T": 0.01},
                                     output={"r": [0.6, 0.7]}, station=1 if out == "V_L" else 0)
    fr = an.frequency_response(cfg, input="theta_U", output=f"{out}@r=0.7,psi=0" if out == "V_L" else out, freq=[w])
    T = fr.response[0, 0]
    assert abs(fitted - T) <= 1e-5 * abs(T)  # measured 5e-14 … 4e-8 (slow inflow ω = 0.05 to flapping ω = 3)


def test_frequency_response_at_a_station_off_the_output_grid():
    base = {"kind": "infinite-blade", "states": 4}
    cfg = _cfg(base, trim={"C_T": 0.01}, output={"r": [0.6, 0.8]})
    off = an.frequency_response(cfg, input="theta_L", output="V_L@r=0.7,psi=0", freq=[0.1, 1.0])
    ref = an.frequency_response(_cfg(base, trim={"C_T": 0.01}, output={"r": [0.7]}), input="theta_L", output="V_L", freq=[0.1, 1.0])
    np.testing.assert_allclose(off.response, ref.response, rtol=1e-13)
    both = an.frequency_response(cfg, input="theta_L", output="V_L", freq=[0.1])
    assert both.coords == ("r=0.6,psi=0", "r=0.8,psi=0") and both.response.shape == (1, 2)


def test_zero_frequency_gain_is_the_steady_state_gain():
    cfg = _cfg({"kind": "poc-coaxial", **FLAP})
    system = build_model(cfg).system()
    T0 = an.frequency_response(cfg, input="theta_U", output="V_L", freq=[0.0]).response[0, 0]
    from coaxflow.system import steady_state

    # the steady state of a unit θ_U with zero terminal value (δ_T does not enter the transfer function)
    ss = steady_state(system, [1.0, 0.0], terminal="zero")
    assert T0.real == pytest.approx(ss.output(system, "V_L")[0], rel=1e-12) and abs(T0.imag) < 1e-15


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"input": "theta_X", "output": "V_L"}, "--input"),
        ({"input": "theta_U", "output": "V_Q"}, "--output"),
        ({"input": "theta_U", "output": "V_L@r=0.75,psi=0"}, "--output"),
        ({"input": "theta_U", "output": "V_L@r=x"}, "--output"),
    ],
)
def test_frequency_response_rejects_bad_requests(kw, field):
    system = PocCoaxialRotor().system()
    with pytest.raises(an.AnalysisInputError, match=f"^{field}: "):
        an.frequency_response(system, freq=[1.0], **kw)


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True)


UNSTABLE = """
[model]
kind = "poc-coaxial"
k = 0.0
h = 100.0
"""


def test_cli_stability_reports_the_unstable_root(tmp_path):
    cfg = tmp_path / "u.toml"
    cfg.write_text(UNSTABLE)
    res = _cli("stability", cfg, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["stable"] is False and out["unstable_count"] == 7
    assert out["rightmost"]["growth_rate"] == pytest.approx(25.876266208, rel=1e-9)
    assert out["rightmost"]["dominant"][0] == "alpha_L"
    text = _cli("stability", cfg)
    assert text.returncode == 0 and "unstable" in text.stdout and "25.8763" in text.stdout


def test_cli_response_json_and_plot(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[model]\nkind = "poc-coaxial"\n')
    fig = tmp_path / "bode.png"
    res = _cli("response", cfg, "--input", "theta_U", "--output", "V_L", "--freq", "0.1", "1", "10", "--json", "--plot", fig)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    ref = an.frequency_response(coaxflow.load_config(cfg), input="theta_U", output="V_L", freq=[0.1, 1.0, 10.0])
    assert out["freq"] == [0.1, 1.0, 10.0]
    np.testing.assert_allclose(out["rows"][0]["gain"], ref.gain[:, 0], rtol=1e-14)
    assert fig.stat().st_size > 1000


@pytest.mark.parametrize(
    "args, field",
    [
        (["--input", "theta_X", "--output", "V_L", "--freq", "1"], "--input"),
        (["--input", "theta_U", "--output", "V_Q", "--freq", "1"], "--output"),
        (["--input", "theta_U", "--output", "V_L@r=0.7", "--freq", "1"], "--output"),
        (["--input", "theta_U", "--output", "V_L", "--freq", "-1"], "--freq"),
        (["--input", "theta_U", "--output", "V_L", "--freq", "1", "x"], "--freq"),
        (["--input", "theta_U", "--output", "V_L"], "--freq"),
        (["--output", "V_L", "--freq", "1"], "--input"),
        (["--input", "theta_U", "--output", "V_L", "--freq", "1", "--plot", "bode.txt"], "--plot"),
        (["--input", "theta_X", "--output", "V_L", "--freq", "1", "--plot", "bode.png"], "--input"),
    ],
)
def test_cli_response_bad_input_exits_2(tmp_path, monkeypatch, args, field):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    cfg = tmp_path / "c.toml"
    cfg.write_text('[model]\nkind = "poc-coaxial"\n')
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["response", str(cfg), *args])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"coaxflow: error: {field}"), res.stderr
    assert res.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_cli_bad_input_in_a_process_has_no_traceback(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[model]\nkind = "poc-coaxial"\n')
    res = subprocess.run([sys.executable, "-m", "coaxflow.cli", "response", str(cfg), "--input", "theta_U",
                          "--output", "V_L", "--freq", "1", "--plot", "b.png", "--output", "nope"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stdout == ""
    assert res.stderr.strip().startswith("coaxflow: error: --output") and len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_cli_stability_bad_config_exits_2(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[model]\nkind = "poc-coaxial"\nspacing = -1.0\n')
    res = _cli("stability", cfg)
    assert res.returncode == 2 and "model.spacing" in res.stderr and len(res.stderr.strip().splitlines()) == 1
