"""Linear analysis (coaxflow.analysis, docs/analysis.md): characteristic roots against an independent
mpmath solution of the proof of concept's characteristic equation and against exponents fitted
to `coaxflow run` time histories; frequency responses against steady sinusoid runs; stability of
an unstable configuration; the CLI commands."""

import json
import math
import subprocess
import sys
import warnings

import mpmath as mp
import numpy as np
import pytest

import coaxflow
from coaxflow import analysis as an
from coaxflow.analysis.hill import Hill
from coaxflow.analysis.response import output_rows
from coaxflow.models import build_model
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor

LAM = 2.0 * math.pi / 3.0
FLAP = {"flapping": True, "lock_number": 5.0, "p_squared": 1.08}
FB_SOLVER = {"dt": 2.0 * math.pi / 3.0 / 40, "t_end": 2.0 * math.pi / 3.0 * 10}  # dt divides the period 2π/3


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
    rows = output_rows(system, "V_L", None)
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


def test_frequency_response_refuses_periodic_systems():
    cfg = _cfg({"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 1}, trim={"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1},
               solver=FB_SOLVER)
    with pytest.raises(an.AnalysisInputError, match=r"^model\.kind: 'finite-blade' with harmonics = 2 .*periodic"):
        an.frequency_response(cfg, input="theta_U", output="V_L", freq=[1.0])
    # harmonics = 0 is constant (axisymmetric inflow), but a blade's flapping has a periodic output map
    flat = _cfg({"kind": "finite-blade", "blades": 3, "harmonics": 0, "states": 2, **FLAP}, trim={"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1},
                solver=FB_SOLVER)
    assert an.frequency_response(flat, input="theta_U", output="V_L", freq=[1.0]).response.shape == (1, 3)
    with pytest.raises(an.AnalysisInputError, match="^--output: 'b_U' has periodic coefficients"):
        an.frequency_response(flat, input="theta_U", output="b_U", freq=[1.0])
    # ... which the harmonic transfer function takes: constant dynamics seen by a rotating blade
    # (harmonics of 1/rev); a collective input moves only the collective flap z_U[0], so every
    # blade's b_U is z_U[0]'s transfer function at ω and nothing at ω ± 1, ω ± 2
    h = an.harmonic_response(flat, input="theta_U", output="b_U", freq=[0.5], sidebands=2)
    assert h.base == pytest.approx(1.0) and h.sidebands == (-2, -1, 0, 1, 2)
    z0 = an.frequency_response(flat, input="theta_U", output="z_U[0]", freq=[0.5]).response[0, 0]
    np.testing.assert_allclose(h.sideband(0)[0], [z0] * 3, rtol=1e-12)
    assert np.max(np.abs(np.delete(h.response[0], 2, axis=0))) < 1e-14


# ---------------------------------------------------------------------------------------------
# roots against time histories of `coaxflow run`
# ---------------------------------------------------------------------------------------------


def test_unstable_growth_rate_matches_a_run():
    # t_end = 1: the run stops when its values pass 1e12 (at t ≈ 1.02 here)
    cfg = _cfg({"kind": "poc-coaxial", "k": 0.0, "h": 100.0}, solver={"dt": 0.0005, "t_end": 1.0, "terminal": "zero"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the run's stability warning
        ds = coaxflow.run(cfg)
    t, y = ds.t.values, ds.V_L.values.ravel()
    m = t >= 0.5 - 1e-9
    fitted = _pencil(y[m][::20], 0.01, 1)[0]
    s = an.roots(cfg, n=1).rightmost.value
    assert abs(fitted - s) <= 1e-9 * abs(s)  # measured 2.4e-10 (4th-order solver error: 3.5e-9 at dt = 0.001)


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


# ---------------------------------------------------------------------------------------------
# periodic systems: Floquet multipliers (docs/analysis.md §7)
# ---------------------------------------------------------------------------------------------

T3 = 2.0 * math.pi / 3.0  # the dynamics period of three blades
SMALL = {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 1, "climb": 0.1, "spacing": 0.5, **FLAP}
PITCH = {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605}
STATE_GROUPS = ("alpha_U", "alpha_L", "flap_U", "flaprate_U", "flap_L", "flaprate_L")


def _dmd(Y, rank):
    """Multipliers of the linear map Y[k] → Y[k+1] from snapshots (rows), largest first."""
    A, B = Y[:-1].T, Y[1:].T
    U, sv, Vh = np.linalg.svd(A, full_matrices=False)
    U, sv, Vh = U[:, :rank], sv[:rank], Vh[:rank]
    z = np.linalg.eigvals(U.conj().T @ B @ Vh.conj().T / sv)
    return z[np.argsort(-np.abs(z))]


def _states(ds):
    return np.concatenate([ds[v].values.reshape(ds.sizes["t"], -1) for v in STATE_GROUPS], axis=1)


def _lyapunov_transformed(system, T):
    """The system in the coordinates y = P(t)ᵀx, P(t) = exp(JΩt) rotating the state pairs (0, 1),
    (2, 3), …: a periodic system (harmonics 1 and 2 of Ω = 2π/T in every block) whose Floquet
    multipliers are exactly e^{sT} of the constant system's roots (a periodic change of variables).
    ẏ = (PᵀAP − ΩJ) y + Pᵀ A_d P(t−d̄) y(t−d̄) + PᵀE c + …, f = G P y + H u."""
    from coaxflow.periodic import sample_fourier
    from coaxflow.system import DelaySystem

    n, Om = system.n_states, 2.0 * math.pi / T
    J = np.zeros((n, n))
    for i in range(0, n - 1, 2):
        J[i + 1, i], J[i, i + 1] = 1.0, -1.0

    def P(t):
        c, s = math.cos(Om * t), math.sin(Om * t)
        R = np.eye(n)
        for i in range(0, n - 1, 2):
            R[i : i + 2, i : i + 2] = [[c, -s], [s, c]]
        return R

    L = 2 * 2 + 3  # samples for harmonics ≤ 2, checked one degree higher
    ts = T * np.arange(L) / L
    w = system.window
    blocks = {
        "A": [P(t).T @ system.A @ P(t) - Om * J for t in ts],
        "A_delay": [P(t).T @ system.A_delay @ P(t - system.delay) for t in ts],
        "B": [P(t).T @ system.B for t in ts],
        "E_costate": [P(t).T @ system.E_costate for t in ts],
        "E_terminal": [P(t).T @ system.E_terminal for t in ts],
        "state_map": [w.state_map @ P(t) for t in ts],
    }
    means, periodic = {}, {}
    for name, vals in blocks.items():
        means[name], h = sample_fourier(np.array(vals)).real_form(1e-14)
        if h:
            periodic[name] = h
    return DelaySystem.build(
        A=means["A"], A_delay=means["A_delay"], B=means["B"], E_costate=means["E_costate"], E_terminal=means["E_terminal"],
        delay=system.delay, generator=w.generator, forcing=w.forcing, state_map=means["state_map"], input_map=w.input_map,
        state_labels=system.state_labels, input_labels=system.input_labels, costate_labels=system.costate_labels,
        period=T, periodic=periodic,
    )


def _pair_list(spec_roots, T):
    """e^{sT} of constant-coefficient roots, with conjugates and multiplicities."""
    out = []
    for r in spec_roots:
        out += [np.exp(r.value * T)] * r.multiplicity
        if r.oscillatory:
            out += [np.exp(np.conj(r.value) * T)] * r.multiplicity
    return np.array(out)


def test_floquet_of_a_constant_system_is_exp_of_its_roots():
    # harmonics = 0 is the axisymmetric (constant-coefficient) finite-blade model: its Floquet
    # exponents over any period T are its characteristic roots, found independently (§2)
    system = build_model(_cfg({"kind": "finite-blade", "blades": 3, "harmonics": 0, "states": 2, "climb": 0.1,
                                "spacing": 0.5, **FLAP}, trim=PITCH, solver=FB_SOLVER)).system()
    assert not system.is_periodic
    fl = an.floquet(system, n=6, period=T3)
    ref = an.roots(system, n=7)
    assert isinstance(fl, an.FloquetSpectrum) and fl.levels == (10, 14)
    for r in fl.roots:
        z = _nearest([q.value for q in ref.roots], r.value)
        assert abs(z - r.value) <= 1e-12 * max(1.0, abs(z)), (r.value, z)  # measured ≤ 1.1e-15
        assert abs(r.multiplier - np.exp(z * T3)) <= 1e-12 * abs(r.multiplier)
        assert r.multiplicity == next(q.multiplicity for q in ref.roots if q.value == z)
    # the cyclic flapping of the two rotors is the isolated blade's, twice: s = −γ/16 ± i(√(p² − (γ/16)²) ∓ 1)
    nu = math.sqrt(1.08 - (5.0 / 16.0) ** 2)
    for w in (1.0 - nu, 1.0 + nu):
        hit = [r for r in fl.roots if abs(r.value - complex(-5.0 / 16.0, w)) < 1e-12]
        assert len(hit) == 1 and hit[0].multiplicity == 2 and hit[0].dominant()[0].startswith("z")


@pytest.mark.parametrize("model, T, n", [
    (InfiniteBladeCoaxial(states=2, flapping=Flapping(5.0, 1.08)), T3, 6),  # window, A_d, flapping
    (PocCoaxialRotor(k=0.0, h=100.0), 0.25, 3),  # unstable: s = 25.88 grows ×650 per period
])
def test_floquet_of_a_periodic_change_of_variables(model, T, n):
    # a truly periodic system with a known answer: y = P(t)ᵀx, P periodic, keeps the multipliers
    base = model.system()
    per = _lyapunov_transformed(base, T)
    assert per.is_periodic and per.dynamics_period == pytest.approx(T)
    fl = an.floquet(per, n=n)
    want = _pair_list(an.roots(base, n=n + 3).roots, T)
    for r in fl.roots:
        assert np.min(np.abs(want - r.multiplier)) <= 1e-11 * r.modulus  # measured ≤ 5e-15
        assert r.truncation <= 1e-12 * max(1.0, abs(r.value))
    assert np.isclose(fl.spectral_radius, np.max(np.abs(want)), rtol=1e-12)


def test_finite_blade_multipliers_match_long_fast_runs():
    # Q = 3, M = 2, N = 1, flapping: (a) `coaxflow run` (collective pitch and climb) about the
    # periodic steady state: the stroboscopic samples x(kT) − x_p(kT) follow the multipliers of
    # the collective modes; (b) the `fast` solver with a generic terminal value δ_T excites every
    # mode, and the successive differences x((k+1)T) − x(kT) decay with the dominant multiplier.
    from coaxflow.inputs import Step, WithFixed
    from coaxflow.solvers import solve
    from coaxflow.trim import operating_point

    cfg = _cfg(SMALL, trim=PITCH, solver={"dt": T3 / 40, "t_end": 80 * T3, "terminal": "zero"})
    system = build_model(cfg).system()
    fl = an.floquet(system, n=5)
    mus = [r.multiplier for r in fl.roots]
    ds = coaxflow.run(cfg)
    t = ds.t.values[::40]
    pss = operating_point(system, system.full_input([0.1605, 0.1605]), terminal="zero")
    fitted = _dmd((_states(ds)[::40] - pss.x_at(t))[20:80], 5)
    collective = [r for r in fl.roots if r.dominant()[0] in ("alpha_L[c0_1]", "z_L[0]")]
    assert len(collective) == 2
    for r in collective:  # the inflow mode 0.6688 and the collective flap pair
        z = _nearest(np.concatenate([fitted, fitted.conj()]), r.multiplier)
        assert abs(z - r.multiplier) <= 1e-6 * r.modulus, (r.multiplier, z)  # measured 4e-11, 2e-8
    dT = 1e-2 * np.random.default_rng(3).standard_normal(system.n_costates)
    traj = solve(system, inputs=WithFixed(Step((0.1605, 0.1605)), (0.1,)), terminal=dT, method="fast", dt=T3 / 40, t_end=150 * T3)
    top = _dmd(np.diff(traj.x[::40], axis=0)[50:149], 2)[0]
    assert abs(abs(top) - fl.roots[0].modulus) <= 1e-6  # measured 5.7e-9 (a nearly double pair: its modulus)
    assert fl.roots[0].modulus == max(abs(np.asarray(mus)))


def test_unstable_flapping_in_edgewise_flow():
    # μ = 1 with light blades γ = 50: the 1/rev stiffness and damping μ cos ψ, μ sin ψ of eq. 5.40
    # pump the flapping (parametric resonance: the isolated blade's multiplier is 2.48 per rev,
    # measured); the hover case is stable, and so is γ = 12, p² = 0.25 once the lower rotor's
    # in-plane flow is mirrored (errata, eq. 5.13)
    model = {**SMALL, "advance_ratio": 1.0, "skew": "off", "lock_number": 50.0, "p_squared": 1.0}
    cfg = _cfg(model, trim=PITCH, solver={"dt": T3 / 40, "t_end": 40 * T3, "terminal": "zero"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the skewed-wake and instability warnings
        st = an.stability(cfg)
        ds = coaxflow.run(cfg, check_stability=False)
        hover = an.stability(_cfg({**model, "advance_ratio": 0.0}, trim=PITCH, solver=FB_SOLVER))
        line = an.stability_warning(cfg)
    assert not st.stable and st.unstable_count == 6 and hover.stable
    r = st.rightmost
    assert r.modulus == pytest.approx(1.48651, abs=1e-5) and r.growth_rate > 0.18 and r.dominant()[0].startswith("z_")
    assert "unstable: 6 Floquet multiplier(s) outside the unit circle" in st.message()
    assert line.startswith("the system is unstable: Floquet multiplier |μ| = 1.487") and "diverge" in line
    fitted = _dmd(np.diff(_states(ds)[::40], axis=0)[20:39], 6)  # three unstable pairs/reals of near modulus
    z = _nearest(np.concatenate([fitted, fitted.conj()]), r.multiplier)
    assert abs(z - r.multiplier) <= 1e-6 * r.modulus  # measured 6.8e-8


def test_hill_matrix_derivative_and_constant_blocks():
    system = build_model(_cfg(SMALL, trim=PITCH, solver=FB_SOLVER)).system()
    hill = Hill(system, T3, 6)
    for s in (-0.1 + 0.3j, 0.05 - 1.1j):
        D, dD = hill.matrix_and_derivative(s)
        h = 1e-6
        fd = (hill.matrix(s + h) - hill.matrix(s - h)) / (2 * h)
        assert abs(dD - fd).max() <= 1e-7 * abs(dD).max()
    # constant coefficients: Hill's matrix is block diagonal with Δ(s + ikΩ)
    base = InfiniteBladeCoaxial(states=2, flapping=Flapping(5.0, 1.08)).system()
    hill = Hill(base, T3, 2)
    D = hill.matrix(0.2 + 0.1j).toarray()
    n = base.n_states
    for b, k in enumerate(range(-2, 3)):
        blk = D[b * n : (b + 1) * n, b * n : (b + 1) * n]
        np.testing.assert_allclose(blk, an.characteristic_matrix(base, 0.2 + 0.1j + 3j * k), rtol=0, atol=1e-13)
    off = D.copy()
    for b in range(5):
        off[b * n : (b + 1) * n, b * n : (b + 1) * n] = 0
    assert not np.any(off)


def test_stability_warning_of_periodic_systems():
    assert an.stability_warning(coaxflow.load_config("examples/finite_blade.toml")) is None
    big = _cfg({**SMALL, "harmonics": 3, "states": 2, "spacing": 5.0}, trim=PITCH, solver=FB_SOLVER)  # d̄ = 50
    with pytest.warns(an.StabilityNotCheckedWarning, match="stability not checked before the run"):
        assert an.stability_warning(big) is None


def test_cli_stability_finite_blade(tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    res = CliRunner().invoke(app, ["stability", "examples/finite_blade.toml", "--json", "--roots", "2"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["stable"] is True and out["kind"] == "finite-blade" and out["analysis"] == "floquet" and out["unstable_count"] == 0
    assert out["period"] == pytest.approx(T3) and out["spectral_radius"] == pytest.approx(0.7951249588, rel=1e-9)
    assert out["rightmost"]["dominant"][0].startswith("z_")
    text = CliRunner().invoke(app, ["stability", "examples/finite_blade.toml", "--roots", "2"])
    assert text.exit_code == 0 and "stable: dominant Floquet multiplier |μ| = 0.795125" in text.stdout
    # the periodic system's frequency response is its harmonic transfer function (tests/test_harmonic_response.py)
    htf = CliRunner().invoke(app, ["response", "examples/finite_blade.toml", "--input", "theta_U", "--output", "V_L", "--freq", "1"])
    assert htf.exit_code == 0 and htf.stdout.startswith("harmonic transfer function (periodic coefficients, Ω = 3 ")
