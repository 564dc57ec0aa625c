"""coaxflow.flowfield.induced_velocity against an independent exact oracle (issue 22, item 3).

The oracle is the linearised steady solution w(P) = (1/V) ∫₀^∞ ∂p/∂z(P − s f) ds along the
freestream line from far upstream, p = −Σ τ Φ, evaluated directly at every point (below the disk
too: the line is integrated through the disk plane, so the adjoint theorem is *not* used).  It uses
none of coaxflow: P̄ from scipy's Ferrers function lpmv, Q̄(iη) from scipy's Gauss hypergeometric
function (the w = 1/(1+η²) representation of DLMF 14.3.7), the analytic chain rule in ellipsoidal
coordinates for ∂/∂z, and QUADPACK (scipy.integrate.quad) for the line integral.  The oracle's
∂Φ/∂z is itself checked against mpmath (legenp, legenq of type 3, numerical d/dz in Cartesian
coordinates), and the oracle against the axial closed forms.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad
from scipy.special import gammaln, hyp2f1, lpmv

from coaxflow import skew
from coaxflow.basis import InflowBasis
from coaxflow.coupling import off_disk_shapes, on_disk_shapes
from coaxflow.flowfield import induced_velocity, load_vector


# ------------------------------------------------------------------ the oracle
def _ellipsoidal(x, y, z):
    """(ν, η, ψ) of a flow-frame point (z up, ν > 0 above; ν = +√(1 − r²) on the disk)."""
    S = x * x + y * y + z * z
    root = math.sqrt((S - 1.0) ** 2 + 4.0 * z * z)
    if S >= 1.0:
        eta2 = 0.5 * (S - 1.0 + root)
        nu2 = z * z / eta2 if eta2 > 0 else 0.0
    else:
        nu2 = 0.5 * (1.0 - S + root)
        eta2 = z * z / nu2
    nu = math.sqrt(nu2)
    return (-nu if z < 0 else nu), math.sqrt(eta2), math.atan2(y, x)


def _rho(n, m):
    """ρₙᵐ = √((n+m)!/((2n+1)(n−m)!)), the normalisation of P̄ₙᵐ = (−1)ᵐ Pₙᵐ/ρₙᵐ."""
    return math.exp(0.5 * (gammaln(n + m + 1) - gammaln(n - m + 1) - math.log(2 * n + 1)))


def _qbar_and_slope(n, m, eta):
    """Q̄ₙᵐ(iη) and (1 + η²) dQ̄/dη from ₂F₁(a, b; n + 3/2; w), w = 1/(1 + η²)."""
    a, b, c = (n + m + 1) / 2, (n - m + 1) / 2, n + 1.5
    f1 = math.exp(gammaln(c) + gammaln(0.5) - gammaln(c - a) - gammaln(c - b))  # ₂F₁(a, b; c; 1)
    w = 1.0 / (1.0 + eta * eta)
    F = hyp2f1(a, b, c, w)
    q = w ** ((n + 1) / 2) * F / f1
    if w < 1.0 - 1e-12:
        dF = a * b / c * hyp2f1(a + 1, b + 1, c + 1, w)  # DLMF 15.5.1
        dq_dw = ((n + 1) / 2 * w ** ((n - 1) / 2) * F + w ** ((n + 1) / 2) * dF) / f1
        return q, dq_dw * (-2.0 * eta * w * w) * (1.0 + eta * eta)
    h = 1e-6  # η < 1e-6: ₂F₁' is singular at w = 1; a difference of Q̄ (the node's share is < 1e-6 long)
    wh = 1.0 / (1.0 + h * h)
    return q, (wh ** ((n + 1) / 2) * hyp2f1(a, b, c, wh) / f1 - q) / h


def oracle_dphidz(n, m, part, x, y, z):
    """∂Φₙᵐ/∂z (z up): ∂ν/∂z = η(1−ν²)/(η²+ν²), ∂η/∂z = ν(1+η²)/(η²+ν²) (z = νη at fixed ρ)."""
    nu, eta, psi = _ellipsoidal(x, y, z)
    sg = (-1) ** m / _rho(n, m)
    P = sg * lpmv(m, n, nu)
    dP = sg * ((n + m) * (lpmv(m, n - 1, nu) if n > m else 0.0) - n * nu * lpmv(m, n, nu))  # (1−ν²) dP̄/dν
    Q, dQ = _qbar_and_slope(n, m, eta)
    ang = math.cos(m * psi) if part == "c" else math.sin(m * psi)
    return (eta * dP * Q + nu * P * dQ) / (eta * eta + nu * nu) * ang


def oracle_w(point, load, chi, flow=1.0, eps=1e-12):
    """w = (1/V) ∫₀^∞ ∂p/∂z ds along P − s f, p = −Σ τ Φ, at any point (the line is integrated
    through the disk plane; the pressure jump, the blades' force, is not part of the integral)."""
    x0, y0, z0 = (float(v) for v in point)
    ux, uz = -math.sin(chi), math.cos(chi)
    far = 4.0 * (1.0 + math.sqrt(x0 * x0 + y0 * y0 + z0 * z0))
    pts = []
    if z0 < 0:
        pts.append(-z0 / uz)  # the disk plane: ∂Φ/∂z has a kink there inside the disk
    if chi != 0.0 and abs(y0) < 1.0:
        for sg in (-1.0, 1.0):
            s = (x0 + sg * math.sqrt(1 - y0 * y0)) / math.sin(chi)
            if 0.0 < s < far:
                pts.append(s)
    total = 0.0
    for key, tau in load.items():
        m, n = key[0], key[1]
        part = key[2] if len(key) == 3 else "c"

        def f(s, m=m, n=n, part=part):
            return oracle_dphidz(n, m, part, x0 + s * ux, y0, z0 + s * uz)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IntegrationWarning)
            near = quad(f, 0.0, far, points=sorted(pts) or None, epsabs=eps, epsrel=eps, limit=400)[0]
            tail = quad(f, far, np.inf, epsabs=eps, epsrel=eps, limit=200)[0]
        total -= tau * (near + tail)
    return total / flow


@functools.lru_cache(maxsize=None)
def _mp_q_i0(n, m, dps):
    import mpmath as mp

    with mp.workdps(2 * dps):
        return mp.legenq(n, m, mp.mpc(0, mp.mpf(10) ** (-2 * dps)), type=3)  # Qₙᵐ(i0⁺)


def _mp_phi(n, m, part, x, y, z):
    import mpmath as mp

    x, y, z = mp.mpf(x), mp.mpf(y), mp.mpf(z)
    S = x * x + y * y + z * z
    root = mp.sqrt((S - 1) ** 2 + 4 * z * z)
    nu, eta = mp.sqrt((1 - S + root) / 2), mp.sqrt((S - 1 + root) / 2)
    nu = -nu if z < 0 else nu
    rho = mp.sqrt(mp.factorial(n + m) / ((2 * n + 1) * mp.factorial(n - m)))
    P = (-1) ** m * mp.legenp(n, m, nu, type=2, zeroprec=4 * mp.mp.prec) / rho
    Q = mp.re(mp.legenq(n, m, mp.mpc(0, eta), type=3, zeroprec=4 * mp.mp.prec) / _mp_q_i0(n, m, mp.mp.dps))
    psi = mp.atan2(y, x)
    return P * Q * (mp.cos(m * psi) if part == "c" else mp.sin(m * psi))


def test_oracle_dphidz_against_mpmath():
    """The oracle's ∂Φ/∂z against mpmath: legenp/legenq (type 3) at 30 digits and a central
    difference in the Cartesian z (step 1e-10: truncation and rounding both ≈ 1e-20)."""
    import mpmath as mp

    rng = np.random.default_rng(5)
    with mp.workdps(30):
        h = mp.mpf(10) ** -10
        for n, m, part in [(1, 0, "c"), (2, 1, "s"), (4, 3, "c"), (2, 0, "c")]:
            P = (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0))
            z = mp.mpf(P[2])
            ref = (_mp_phi(n, m, part, P[0], P[1], z + h) - _mp_phi(n, m, part, P[0], P[1], z - h)) / (2 * h)
            assert oracle_dphidz(n, m, part, *P) == pytest.approx(float(ref), rel=1e-11, abs=1e-13)


def test_oracle_axial_closed_forms():
    """(0,1), V = 1: on the disk w = √3 ν = √3 √(1 − r²); on the axis above w/w(0) = 1 − z arccot z,
    below 1 + |z| arccot |z| (the line integral through the disk, with the jump excluded)."""
    load = {(0, 1): 1.0}
    for r in (0.0, 0.3, 0.7, 0.9):
        assert oracle_w((r * 0.6, r * 0.8, 0.0), load, 0.0) == pytest.approx(math.sqrt(3 * (1 - r * r)), abs=1e-11)
    for z in (0.2, 1.0, 3.0):
        acot = math.atan2(1.0, z)
        assert oracle_w((0, 0, z), load, 0.0) / math.sqrt(3) == pytest.approx(1 - z * acot, abs=1e-11)
        assert oracle_w((0, 0, -z), load, 0.0) / math.sqrt(3) == pytest.approx(1 + z * acot, abs=1e-11)
    assert oracle_w((0.2, 0.1, 0.3), load, 0.0, flow=2.0) * 2.0 == pytest.approx(oracle_w((0.2, 0.1, 0.3), load, 0.0))


# ------------------------------------------------------------------ axial limits
MIXED = {(0, 1): 1.0, (1, 2): 0.4, (1, 2, "s"): -0.3, (2, 3): 0.25, (0, 3): -0.2}


def test_axial_limits_are_todays_code():
    """χ = 0: on, above and below the disk the field is today's axial code (on_disk_shapes,
    off_disk_shapes and V_LU = on(b)·α + on(c)·δ − off(d)·δ with ψ* = ψ + π) to round-off."""
    b = InflowBasis(2, 3)
    tau = load_vector(MIXED, b)
    alpha = tau / 0.7
    delta = b.adjoint_diagonal * alpha
    rng = np.random.default_rng(3)
    r0, psi0 = rng.uniform(0, 0.99, 30), rng.uniform(-math.pi, math.pi, 30)
    x, y = r0 * np.cos(psi0), r0 * np.sin(psi0)
    r, psi = np.hypot(x, y), np.arctan2(y, x)  # the station as induced_velocity sees it
    kw = dict(skew=0.0, harmonics=2, states=3, flow=0.7)
    np.testing.assert_array_equal(induced_velocity(x, y, 0.0, MIXED, **kw), on_disk_shapes(b, r, psi) @ alpha)
    np.testing.assert_array_equal(induced_velocity(x, y, 0.4, MIXED, **kw), off_disk_shapes(b, r, psi, 0.4) @ alpha)
    below = induced_velocity(x, y, -0.4, MIXED, **kw)
    today = (on_disk_shapes(b, r, psi) @ alpha + on_disk_shapes(b, r, psi, adjoint=True) @ delta
             - off_disk_shapes(b, r, psi, 0.4, adjoint=True) @ delta)
    np.testing.assert_allclose(below, today, rtol=0, atol=1e-14)
    # the closed forms on the axis, (0, 1) with V = 1
    z = np.array([0.3, 1.0, 2.5])
    acot = np.arctan2(1.0, z)
    w = induced_velocity(0.0, 0.0, np.concatenate([z, -z]), {(0, 1): 1.0}, harmonics=0, states=1)
    np.testing.assert_allclose(w / math.sqrt(3), np.concatenate([1 - z * acot, 1 + z * acot]), rtol=1e-14)


# ------------------------------------------------------------------ the exact field and the adjoint theorem
CASES = [  # on, above, below inside the wake, below outside it, in the plane outside the disk
    (0.3, 0.2, 0.0), (-0.5, -0.4, 0.0), (0.1, -0.3, 0.4), (-1.2, 0.8, 0.6),
    (0.2, 0.1, -0.3), (0.4, -0.5, -0.9), (-0.8, 0.3, -0.6), (1.6, 0.2, -0.4), (-1.4, -0.9, 0.0),
]


@pytest.mark.parametrize("chi_deg", [30.0, 60.0])
def test_exact_method_is_the_oracle_and_verifies_the_adjoint_theorem(chi_deg):
    """method="exact" (Σ â g above, the adjoint theorem 2.44 with exact fields at b, c, d below)
    against the oracle, which integrates through the disk plane and knows nothing of b, c, d: a
    flipped trace point b, a wrong adjoint point d or a wrong co-state sign S fails here."""
    chi = math.radians(chi_deg)
    pts = np.array(CASES)
    w = induced_velocity(pts[:, 0], pts[:, 1], pts[:, 2], MIXED, skew=chi, harmonics=2, states=3, flow=0.8,
                         method="exact")
    ref = np.array([oracle_w(p, MIXED, chi, flow=0.8) for p in pts])
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-9)


def test_mirror_symmetry_of_sine_loads():
    """y → −y maps the flow onto itself: a cosine load's field is even in y, a sine load's odd."""
    p = np.array(CASES)
    for load, sgn in [({(1, 2): 1.0}, 1.0), ({(1, 2, "s"): 1.0}, -1.0)]:
        w = induced_velocity(p[:, 0], p[:, 1], p[:, 2], load, skew=0.6, harmonics=2, states=3)
        wm = induced_velocity(p[:, 0], -p[:, 1], p[:, 2], load, skew=0.6, harmonics=2, states=3)
        np.testing.assert_allclose(wm, sgn * w, atol=1e-13)


# ------------------------------------------------------------------ convergence of the states
def convergence_points(chi, rings=(0.0, 0.5, 0.8, 0.95), n_psi=8, depths=(0.4,)):
    """Points on the disk (polar rings), above it, and below it at z = −depth placed so that their
    traces b fall on the same rings (the disk's inner face is where the states act), less the points
    within 0.05 of the rim or (below) of the wake boundary.  Flow frame, rotor radii."""
    psi = 2 * np.pi * np.arange(n_psi) / n_psi
    ring = np.array([(r * math.cos(q), r * math.sin(q)) for r in rings for q in (psi if r > 0 else [0.0])])
    on = np.column_stack([ring, np.zeros(len(ring))])
    above = np.array([[0.0, 0.0, 0.3], [0.6, 0.2, 0.2], [-0.7, 0.5, 0.5], [1.3, -0.4, 0.1], [-1.5, 0.3, 0.0]])
    below = np.concatenate([on + np.array([d * math.tan(chi), 0.0, -d]) for d in depths])
    outside = np.array([[1.6, 0.4, -0.5], [-1.1, -0.9, -0.3]])  # below, outside the wake
    p = np.concatenate([on, above, below, outside])
    keep = skew.distance_to_rim(p) > 0.05
    down = p[:, 2] < 0
    keep[down] &= skew.distance_to_wake_boundary(p[down], chi) > 0.05
    return p[keep]


def region_errors(p, w, ref, w00):
    """Max |w − w_oracle| / w_oracle(0, 0, 0) on the disk, above (and the plane outside), below."""
    on = (p[:, 2] == 0) & (np.hypot(p[:, 0], p[:, 1]) <= 1)
    down = p[:, 2] < 0
    up = ~on & ~down
    e = np.abs(w - ref) / abs(w00)
    return {k: float(np.max(e[sel])) for k, sel in (("on", on), ("above", up), ("below", down))}


#: measured max error / w(0,0,0) at N = 20 (M = 8) on convergence_points(χ): on the disk, and below
#: it with the literal Galerkin reading at b and c (method="galerkin-below").  The default reading
#: below (the derived-potential fields at b and c, as the coaxial model uses) is exact.  The
#: must-show (3 %) holds at 30°, not at 45° and 60° on the disk: test_must_show_three_percent
#: documents the gap (docs/forward-flight.md).
MEASURED_N20 = {0.0: (0.0, 0.0), 30.0: (0.0219, 0.0127), 45.0: (0.0532, 0.0241), 60.0: (0.1226, 0.0482)}


@functools.lru_cache(maxsize=None)
def _states_errors(chi_deg, Ns=(2, 8, 20), M=8, study=False, method="states"):
    chi = math.radians(chi_deg)
    p = convergence_points(chi, rings=(0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95), n_psi=16, depths=(0.3, 1.0)) if study \
        else convergence_points(chi)
    load = {(0, 1): 1.0}
    ref = np.array([oracle_w(q, load, chi, eps=1e-10) for q in p])
    w00 = oracle_w((0.0, 0.0, 0.0), load, chi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cond(M) > 1e10 at N = 20: IllConditionedBasisWarning
        out = {N: region_errors(p, induced_velocity(p[:, 0], p[:, 1], p[:, 2], load, skew=chi, harmonics=M,
                                                    states=N, method=method), ref, w00) for N in Ns}
    return out


@pytest.mark.parametrize("chi_deg", [0.0, 30.0, 45.0, 60.0])
def test_states_converge_to_the_oracle(chi_deg):
    """The finite-state field (Galerkin velocity on the disk, Σ â g above, the adjoint theorem with the
    derived-potential fields below) against the oracle as N grows (M = 8): exact above and below; on the
    disk the error falls with N."""
    errs = _states_errors(chi_deg)
    for N, e in errs.items():
        assert e["above"] < 1e-9 and e["below"] < 1e-9, (N, e)
    if chi_deg == 0.0:
        assert all(e["on"] < 1e-12 for e in errs.values())
        return
    assert errs[20]["on"] < errs[8]["on"] < errs[2]["on"], errs
    assert errs[20]["on"] == pytest.approx(MEASURED_N20[chi_deg][0], rel=0.05)
    if chi_deg <= 30.0:
        assert errs[20]["on"] < 0.03  # the must-show


@pytest.mark.parametrize("chi_deg", [0.0, 30.0, 60.0])
def test_galerkin_reading_below_converges_more_slowly(chi_deg):
    """The literal reading of Eq. 2.44 with the Galerkin velocities at b and c on the disk: the error
    below falls with N like the one on the disk (the jump at the wake boundary of that reading)."""
    errs = _states_errors(chi_deg, method="galerkin-below")
    if chi_deg == 0.0:
        assert all(e["below"] < 1e-12 for e in errs.values())
        return
    assert errs[20]["below"] < errs[8]["below"] < errs[2]["below"], errs
    assert errs[20]["below"] == pytest.approx(MEASURED_N20[chi_deg][1], rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("chi_deg", [30.0, 45.0, 60.0])
def test_convergence_study(chi_deg):
    """The table of docs/forward-flight.md: on the study grid the error falls from N = 1 to N = 20
    (not monotonically in between) at M = 4, 8 and 12 alike (M = 4 suffices: X^M ≤ 0.11 at 60°)."""
    Ns = (1, 2, 4, 8, 12, 16, 20)
    for M in (4, 8, 12):
        errs = _states_errors(chi_deg, Ns, M, study=True)
        assert errs[20]["on"] < 0.5 * errs[1]["on"], (M, errs)
        assert errs[20]["on"] < errs[4]["on"], (M, errs)
        assert max(max(e["above"], e["below"]) for e in errs.values()) < 1e-9
        gal = _states_errors(chi_deg, Ns, M, study=True, method="galerkin-below")
        assert gal[20]["below"] < 0.5 * gal[1]["below"] and gal[20]["below"] < gal[4]["below"], (M, gal)


@pytest.mark.xfail(strict=True, reason="the Galerkin velocity on the disk converges slowly in skewed flow "
                   "(the C.2 projection includes the plane outside the disk); docs/forward-flight.md")
@pytest.mark.parametrize("chi_deg", [45.0, 60.0])
def test_must_show_three_percent(chi_deg):
    e = _states_errors(chi_deg)[20]
    assert e["on"] < 0.03 and e["below"] < 0.03 and e["above"] < 0.03


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize("kwargs,match", [
    (dict(load={}), "non-empty"),
    (dict(load={(0, 2): 1.0}), "even"),
    (dict(load={(3, 4): 1.0}), "harmonics"),
    (dict(load={(0, 5): 1.0}), "m\\+1..m\\+states"),
    (dict(load={(0, 1, "s"): 1.0}), "no sine load"),
    (dict(load={(1, 2, "x"): 1.0}), "part"),
    (dict(load={(0, 1): math.inf}), "finite"),
    (dict(skew=math.pi / 2), "skew"),
    (dict(skew=-1.6), "skew"),
    (dict(states=0), "states"),
    (dict(harmonics=-1), "harmonics"),
    (dict(flow=0.0), "flow"),
    (dict(method="galerkin"), "method"),
    (dict(method="State"), "method"),
    (dict(z=math.nan), "finite"),
])
def test_errors_name_the_argument(kwargs, match):
    args = dict(x=0.1, y=0.2, z=0.3, load={(0, 1): 1.0}, skew=0.3, harmonics=2, states=2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        induced_velocity(args.pop("x"), args.pop("y"), args.pop("z"), args.pop("load"), **args)


def test_broadcasting_and_shape():
    x = np.linspace(-0.5, 0.5, 4)[:, None]
    y = np.linspace(-0.5, 0.5, 3)[None, :]
    w = induced_velocity(x, y, -0.2, {(0, 1): 1.0}, skew=0.4, harmonics=2, states=2)
    assert w.shape == (4, 3) and np.all(np.isfinite(w))
    assert induced_velocity(0.0, 0.0, 0.0, {(0, 1): 2.0}, skew=0.4, harmonics=1, states=1).shape == ()
