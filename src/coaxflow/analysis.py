r"""Linear analysis of the constant-coefficient delay systems: characteristic roots, stability and
frequency response, all exact (the true delay and the co-state window, no Padé approximants).

Every model is a :class:`~coaxflow.system.DelaySystem` (``docs/architecture.md``)

.. math::

    \dot x = A x + A_d x(t-\bar d) + E c(t) + E_T \delta_T + B u, \qquad f = G x + H u,

    c(t) = e^{-\Lambda\bar d}\delta_T + \int_0^{\bar d} e^{-\Lambda(\bar d-s)} K f(t-s)\,ds

(the dissertation's eqs. 3.35-3.36 in matrix form).  ``δ_T`` is constant, so it shifts the
equilibrium only.  The Laplace transform of the perturbation equations (derived in
``docs/analysis.md`` §1) gives the characteristic matrix

.. math::

    \Delta(s) = sI - A - A_d e^{-s\bar d} - E\,W(s)\,K G, \qquad
    W(s) = \int_0^{\bar d} e^{-\Lambda(\bar d-\tau)} e^{-s\tau} d\tau
         = (\Lambda - sI)^{-1}\,(e^{-s\bar d} I - e^{-\Lambda\bar d}),

an entire function of ``s`` (§1.2), and the transfer matrix from the inputs to an output
``y = C x + C_d x(t−d̄) + E_c c + E_T δ_T + D u``

.. math::

    T(s) = [C + C_d e^{-s\bar d} + E_c W(s) K G]\,\Delta(s)^{-1}\,[B + E W(s) K H] + D + E_c W(s) K H

(§1.3).  Roots: the rightmost eigenvalues of a Chebyshev collocation of the infinitesimal
generator of the delay equation (the window term by Gauss-Legendre quadrature, §2.1), each
polished by Newton's method on ``det Δ(s) = 0`` (§2.2); that none is missing is checked by the
argument principle along a vertical line left of the last one listed (§2.4; where that sweep is
too long, by repeating at 1.5× the nodes).  Stability counts the roots right of the imaginary
axis the same way.

Units: time is nondimensional ``Ωt``; a root ``s = σ + iω`` has growth rate ``σ`` and angular
frequency ``ω`` per unit ``Ωt`` (``ω = 1`` is once per revolution).  Frequency responses take the
same angular frequency; inputs are pitch angles (rad, or the proof of concept's scaled units),
outputs velocities per ``ΩR`` (or the model's loads and states).
"""

from __future__ import annotations

import contextlib
import math
import re
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.linalg

from coaxflow.system import DelaySystem

__all__ = [
    "AnalysisError",
    "AnalysisInputError",
    "Root",
    "Spectrum",
    "Stability",
    "FrequencyResponse",
    "Characteristic",
    "as_system",
    "window_transform",
    "characteristic_matrix",
    "transfer_function",
    "roots",
    "stability",
    "stability_warning",
    "unstable_root_count",
    "count_roots",
    "RootCount",
    "generator_matrix",
    "frequency_response",
    "parse_output_spec",
]


class AnalysisError(ValueError):
    """The analysis did not converge or is not possible (see :class:`AnalysisInputError`)."""


class AnalysisInputError(AnalysisError):
    """Bad request: unknown input, output or station, bad frequencies, or a periodic system."""


# ---------------------------------------------------------------------------------------------
# the system
# ---------------------------------------------------------------------------------------------


def _system_of(obj) -> tuple[DelaySystem, object | None]:
    """(system, config or None) for a Config, a model (``.system()``) or a DelaySystem."""
    from coaxflow.config import Config

    if isinstance(obj, Config):
        from coaxflow.models import build_model

        return build_model(obj).system(), obj
    if isinstance(obj, DelaySystem):
        return obj, None
    if hasattr(obj, "system") and callable(obj.system):
        return obj.system(), None
    raise TypeError(f"expected a coaxflow Config, a model or a DelaySystem, got {type(obj).__name__}")


def as_system(config_or_system) -> DelaySystem:
    """The constant-coefficient :class:`DelaySystem` of a config, a model or a system.

    Raises :class:`AnalysisError` for periodic (finite-blade) systems: their stability is a
    Floquet problem, not a characteristic equation with constant coefficients.
    """
    system, _ = _system_of(config_or_system)
    _require_constant(system)
    return system


def _require_constant(system: DelaySystem) -> None:
    if getattr(system, "is_periodic", False):
        raise AnalysisInputError(
            "model.kind: the system has periodic coefficients (finite blades); characteristic roots and "
            "frequency responses need constant coefficients; Floquet multipliers are not implemented yet"
        )


# ---------------------------------------------------------------------------------------------
# the window transform W(s) and the characteristic matrix Δ(s)   (docs/analysis.md §1)
# ---------------------------------------------------------------------------------------------

_SERIES = 1.0 / np.array([math.factorial(k + 1) for k in range(30)], dtype=float)  # 1/(k+1)!


def _phi1(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``φ₁(z) = (e^z − 1)/z`` and ``φ₁'(z)`` by their Taylor series (for ``|z| < 1``)."""
    z = np.asarray(z, dtype=complex)
    p = np.zeros_like(z)
    dp = np.zeros_like(z)
    zk = np.ones_like(z)
    for k in range(_SERIES.size):
        p = p + _SERIES[k] * zk
        if k + 1 < _SERIES.size:
            dp = dp + (k + 1) * _SERIES[k + 1] * zk
        zk = zk * z
    return p, dp


def _phi(mu: np.ndarray, s: complex, d: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Scalar window transforms for the eigenvalues ``μ`` of ``Λ`` (docs/analysis.md eq. 1.4).

    ``φ(μ, s) = ∫₀^d̄ e^{−μ(d̄−τ)} e^{−sτ} dτ = (e^{−sd̄} − e^{−μd̄})/(μ − s)`` and its derivative
    ``∂φ/∂s = (φ − d̄ e^{−sd̄})/(μ − s)``; near ``s = μ`` (``|z| < 1``, ``z = (μ − s)d̄``) the same
    functions as ``d̄ e^{−μd̄} φ₁(z)`` and ``−d̄² e^{−μd̄} φ₁'(z)``, free of cancellation.
    """
    mu = np.asarray(mu, dtype=complex)
    s = np.asarray(s, dtype=complex)
    z = (mu - s) * d
    es = np.broadcast_to(np.exp(-s * d), z.shape)
    em = np.broadcast_to(np.exp(-mu * d), z.shape)
    small = np.abs(z) < 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = (es - em) / (mu - s)
        dphi = (phi - d * es) / (mu - s)
    if np.any(small):
        p, dp = _phi1(z[small])
        phi[small] = d * em[small] * p
        dphi[small] = -d * d * em[small] * dp
    return phi, dphi


class Characteristic:
    """``Δ(s)``, ``Δ'(s)``, ``W(s)`` and transfer functions of one constant-coefficient system.

    ``W(s)`` is evaluated through the eigen-decomposition ``Λ = V diag(μ) V⁻¹`` with the scalar
    functions of :func:`_phi` (docs/analysis.md eq. 1.4); when ``V`` is too ill-conditioned
    (``cond(V) > 1e8``) it falls back to a Van Loan block exponential (eq. 1.5).
    """

    def __init__(self, system: DelaySystem):
        _require_constant(system)
        self.system = system
        w = system.window
        self.n = system.n_states
        self.d = float(system.delay)
        self.A = np.asarray(system.A, dtype=float)
        self.Ad = np.asarray(system.A_delay, dtype=float)
        self.E = np.asarray(system.E_costate, dtype=float)
        self.Lam = np.asarray(w.generator, dtype=float)
        self.KG = np.asarray(w.forcing @ w.state_map, dtype=float)
        self.KH = np.asarray(w.forcing @ w.input_map, dtype=float)
        self.nc = self.Lam.shape[0]
        mu, V = np.linalg.eig(self.Lam)
        self.cond_V = float(np.linalg.cond(V)) if self.nc else 1.0
        self.use_eigen = self.nc > 0 and np.isfinite(self.cond_V) and self.cond_V < 1e8
        if self.use_eigen:
            self.mu = mu
            self.V = V
            self.EV = self.E @ V
            self.VKG = np.linalg.solve(V, self.KG)
            self.VKH = np.linalg.solve(V, self.KH)

    # -- W(s) ---------------------------------------------------------------------------------
    def _vanloan(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``W(s)`` and ``W'(s)`` from ``exp`` of ``[[−Λ, I, 0], [0, −sI, I], [0, 0, −sI]]·d̄`` (eq. 1.5)."""
        m = self.nc
        I = np.eye(m)
        F = np.zeros((3 * m, 3 * m), dtype=complex)
        F[:m, :m] = -self.Lam
        F[:m, m : 2 * m] = I
        F[m : 2 * m, m : 2 * m] = -s * I
        F[m : 2 * m, 2 * m :] = I
        F[2 * m :, 2 * m :] = -s * I
        X = scipy.linalg.expm(F * self.d)
        return X[:m, m : 2 * m], -X[:m, 2 * m :]

    def window(self, s: complex) -> np.ndarray:
        """``W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ`` (nc × nc, complex), docs/analysis.md eq. 1.3."""
        s = complex(s)
        if self.nc == 0:
            return np.zeros((0, 0), dtype=complex)
        if self.use_eigen:
            phi, _ = _phi(self.mu, s, self.d)
            return (self.V * phi) @ np.linalg.inv(self.V)
        return self._vanloan(s)[0]

    def _ewkg(self, s: complex, derivative: bool = False):
        if self.nc == 0:
            z = np.zeros((self.n, self.n), dtype=complex)
            return (z, z) if derivative else z
        if self.use_eigen:
            phi, dphi = _phi(self.mu, s, self.d)
            M = (self.EV * phi) @ self.VKG
            if derivative:
                return M, (self.EV * dphi) @ self.VKG
            return M
        W, dW = self._vanloan(s)
        M = self.E @ W @ self.KG
        return (M, self.E @ dW @ self.KG) if derivative else M

    # -- Δ(s) ---------------------------------------------------------------------------------
    def matrix(self, s: complex) -> np.ndarray:
        """``Δ(s) = sI − A − A_d e^{−sd̄} − E W(s) K G`` (docs/analysis.md eq. 1.6)."""
        s = complex(s)
        return s * np.eye(self.n) - self.A - self.Ad * np.exp(-s * self.d) - self._ewkg(s)

    def matrices(self, s) -> np.ndarray:
        """``Δ(s_k)`` for an array of points, shape (K, n, n) (eq. 1.6, vectorised)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        out = s[:, None, None] * np.eye(self.n)[None] - self.A[None] - self.Ad[None] * np.exp(-s * self.d)[:, None, None]
        if self.nc and self.use_eigen:
            phi, _ = _phi(self.mu[None, :], s[:, None], self.d)
            out -= (self.EV[None, :, :] * phi[:, None, :]) @ self.VKG[None, :, :]
        elif self.nc:
            out -= np.stack([self._ewkg(sk) for sk in s])
        return out

    def matrix_and_derivative(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``Δ(s)`` and ``Δ'(s) = I + d̄ A_d e^{−sd̄} − E W'(s) K G`` (eq. 1.7)."""
        s = complex(s)
        e = np.exp(-s * self.d)
        M, dM = self._ewkg(s, derivative=True)
        D = s * np.eye(self.n) - self.A - self.Ad * e - M
        dD = np.eye(self.n) + self.d * self.Ad * e - dM
        return D, dD

    # -- transfer functions -------------------------------------------------------------------
    def transfer(self, s: complex, rows: "_OutputRows", j: int) -> np.ndarray:
        """``T(s)`` from input ``j`` to the output rows (docs/analysis.md eq. 1.9)."""
        s = complex(s)
        e = np.exp(-s * self.d)
        if self.nc and self.use_eigen:
            phi, _ = _phi(self.mu, s, self.d)
            b = self.system.B[:, j] + (self.EV * phi) @ self.VKH[:, j]
            EcV = rows.Ec @ self.V
            Cs = rows.C + rows.Cd * e + (EcV * phi) @ self.VKG
            Ds = rows.D[:, j] + (EcV * phi) @ self.VKH[:, j]
        else:
            W = self.window(s) if self.nc else np.zeros((0, 0))
            b = self.system.B[:, j] + (self.E @ W @ self.KH[:, j] if self.nc else 0.0)
            Cs = rows.C + rows.Cd * e + (rows.Ec @ W @ self.KG if self.nc else 0.0)
            Ds = rows.D[:, j] + (rows.Ec @ W @ self.KH[:, j] if self.nc else 0.0)
        D = self.matrix(s)
        x = np.linalg.solve(D, b)
        return Cs @ x + Ds


def window_transform(system: DelaySystem, s: complex) -> np.ndarray:
    """``W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ = (Λ − sI)⁻¹(e^{−sd̄}I − e^{−Λd̄})`` (docs/analysis.md eq. 1.3)."""
    return Characteristic(system).window(s)


def characteristic_matrix(system: DelaySystem, s: complex) -> np.ndarray:
    """``Δ(s) = sI − A − A_d e^{−sd̄} − E W(s) K G`` (docs/analysis.md eq. 1.6); roots: ``det Δ = 0``."""
    return Characteristic(system).matrix(s)


# ---------------------------------------------------------------------------------------------
# outputs, inputs and stations
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _OutputRows:
    name: str
    coords: tuple[str, ...]
    C: np.ndarray
    Cd: np.ndarray
    Ec: np.ndarray
    D: np.ndarray


_STATION = re.compile(r"^\s*(r|psi|psi_deg)\s*=\s*([-+0-9.eE]+)\s*$")


def parse_output_spec(spec: str) -> tuple[str, tuple[float, float] | None]:
    """``"V_L@r=0.7,psi=0"`` → ``("V_L", (0.7, 0.0))``; ``"V_L"`` → ``("V_L", None)``.

    ``psi`` (deg) defaults to 0 when only ``r`` is given.  Raises ``ValueError`` naming the part.
    """
    name, sep, rest = spec.partition("@")
    name = name.strip()
    if not name:
        raise ValueError(f"empty output name in {spec!r}")
    if not sep:
        return name, None
    vals: dict[str, float] = {}
    for part in rest.split(","):
        m = _STATION.match(part)
        if not m:
            raise ValueError(f"station {part.strip()!r} in {spec!r}: write r=<radius>,psi=<deg>")
        key = "psi" if m.group(1).startswith("psi") else "r"
        try:
            vals[key] = float(m.group(2))
        except ValueError:
            raise ValueError(f"station {part.strip()!r} in {spec!r}: not a number") from None
        if not math.isfinite(vals[key]):
            raise ValueError(f"station {part.strip()!r} in {spec!r}: not a finite number")
    if "r" not in vals:
        raise ValueError(f"station in {spec!r} needs r=<radius>")
    return name, (vals["r"], vals.get("psi", 0.0))


def _coord_station(label: str) -> tuple[float, float] | None:
    m = re.match(r"^r=([-+0-9.eE]+),psi=([-+0-9.eE]+)$", label)
    return (float(m.group(1)), float(m.group(2))) if m else None


def _same_station(a, b) -> bool:
    return math.isclose(a[0], b[0], abs_tol=1e-9) and math.isclose((a[1] - b[1] + 180.0) % 360.0 - 180.0, 0.0, abs_tol=1e-9)


def _output_rows(system: DelaySystem, name: str, station) -> _OutputRows:
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    if name in system.outputs:
        o = system.outputs[name]
        coords = tuple(system.output_coords.get(name, ())) or tuple(str(i) for i in range(o.C.shape[0]))
        rows = np.arange(o.C.shape[0])
        if station is not None:
            hits = [i for i, c in enumerate(coords) if (st := _coord_station(c)) is not None and _same_station(st, station)]
            if not hits:
                have = ", ".join(coords)
                raise AnalysisInputError(f"--output: output {name!r} has no station r={station[0]:g},psi={station[1]:g} (stations: {have})")
            rows = np.array(hits[:1])
        return _OutputRows(name, tuple(coords[i] for i in rows), o.C[rows], o.C_delay[rows], o.E_costate[rows], o.D[rows])
    if name in system.state_labels:
        if station is not None:
            raise AnalysisInputError(f"--output: {name!r} is a state; it has no stations")
        i = system.state_labels.index(name)
        C = np.zeros((1, n))
        C[0, i] = 1.0
        return _OutputRows(name, (name,), C, np.zeros((1, n)), np.zeros((1, nc)), np.zeros((1, p)))
    raise AnalysisInputError(
        f"--output: unknown output {name!r}; choose from {', '.join(sorted(system.outputs))} "
        f"or a state ({', '.join(system.state_labels)})"
    )


def _input_index(system: DelaySystem, name: str) -> int:
    labels = tuple(system.input_labels)
    if name not in labels:
        raise AnalysisInputError(f"--input: unknown input {name!r}; choose from {', '.join(labels)}")
    return labels.index(name)


def transfer_function(system: DelaySystem, s, *, input: str, output: str, station=None) -> np.ndarray:
    """``T(s)`` (complex, shape (len(s), rows)) from ``input`` to ``output`` (docs/analysis.md eq. 1.9)."""
    ch = Characteristic(system)
    rows = _output_rows(system, output, station)
    j = _input_index(system, input)
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return np.array([ch.transfer(si, rows, j) for si in s])


# ---------------------------------------------------------------------------------------------
# spectral discretisation of the infinitesimal generator   (docs/analysis.md §2)
# ---------------------------------------------------------------------------------------------


def _cheb(M: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev extreme points ``t_j = cos(jπ/M)`` on [−1, 1] and the differentiation matrix."""
    j = np.arange(M + 1)
    t = np.cos(np.pi * j / M)
    c = np.where((j == 0) | (j == M), 2.0, 1.0) * (-1.0) ** j
    T = t[:, None] - t[None, :]
    Dm = np.outer(c, 1.0 / c) / (T + np.eye(M + 1))
    Dm -= np.diag(Dm.sum(axis=1))
    return t, Dm


def _lagrange_at(t_nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Lagrange basis of the Chebyshev extreme points at ``x`` (barycentric form), shape (len(x), M+1)."""
    M = t_nodes.size - 1
    wts = (-1.0) ** np.arange(M + 1)
    wts[0] *= 0.5
    wts[-1] *= 0.5
    diff = x[:, None] - t_nodes[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-15)
    diff[exact] = 1.0
    L = wts[None, :] / diff
    L /= L.sum(axis=1, keepdims=True)
    rows = np.any(exact, axis=1)
    if np.any(rows):
        L[rows] = exact[rows].astype(float)
    return L


def _history_columns(system: DelaySystem) -> np.ndarray:
    """States whose past enters the dynamics: columns of ``A_d`` and of ``E·K G`` (the window load)."""
    used = np.any(system.A_delay != 0.0, axis=0)
    if system.n_costates and np.any(system.E_costate != 0.0):
        used |= np.any((system.window.forcing @ system.window.state_map) != 0.0, axis=0)
    return np.flatnonzero(used)


def generator_matrix(system: DelaySystem, points: int) -> np.ndarray:
    r"""Chebyshev collocation of the infinitesimal generator (docs/analysis.md §2.1, eq. 2.2).

    The state of the delay equation is the history ``x(t + θ)``, ``θ ∈ [−d̄, 0]``; only the states
    whose past enters (``A_d`` and the window) are kept at the ``points`` nodes ``θ_j < 0``.  The
    first block row is the right-hand side at ``θ = 0`` with the window integral
    ``∫₀^d̄ E e^{−Λ(d̄−τ)} K G x(t−τ) dτ`` by composite Gauss-Legendre quadrature of the
    interpolating polynomial; the other rows differentiate the interpolant.
    """
    M = int(points)
    if M < 2:
        raise ValueError(f"points must be ≥ 2, got {points}")
    n = system.n_states
    d = float(system.delay)
    cols = _history_columns(system)
    m = cols.size
    t, Dm = _cheb(M)
    Dm = Dm * (2.0 / d)  # θ = d̄ (t − 1)/2: d/dθ = (2/d̄) d/dt
    size = n + m * M
    L = np.zeros((size, size))
    L[:n, :n] = system.A
    # x(t_j) for j ≥ 1 are the history unknowns; y_0 = x(0)[cols]
    def col_block(j):  # columns of the unknowns for node j (restricted to the history states)
        if j == 0:
            return cols
        return n + (j - 1) * m + np.arange(m)

    if m:
        Adc = system.A_delay[:, cols]
        L[:n][:, col_block(M)] += Adc  # x(t − d̄) is the node θ_M = −d̄
        E = system.E_costate
        if system.n_costates and np.any(E != 0.0):
            KG = (system.window.forcing @ system.window.state_map)[:, cols]
            Lam = system.window.generator
            mu_max = float(np.max(np.abs(np.linalg.eigvals(Lam)))) if Lam.size else 0.0
            panels = max(2, int(math.ceil(mu_max * d / 8.0)))
            k = int(math.ceil((M + 1) / 2)) + 12
            gx, gw = np.polynomial.legendre.leggauss(k)
            edges = np.linspace(0.0, d, panels + 1)
            u = ((edges[:-1, None] + edges[1:, None]) / 2 + (edges[1:, None] - edges[:-1, None]) / 2 * gx[None, :]).ravel()
            wq = ((edges[1:, None] - edges[:-1, None]) / 2 * gw[None, :]).ravel()
            # τ = u is the lag: θ = −u ↔ t = 1 − 2u/d̄
            Lg = _lagrange_at(t, 1.0 - 2.0 * u / d)  # (nq, M+1)
            # kernel E e^{−Λ(d̄−u)} K G at each lag u
            kern = np.stack([E @ scipy.linalg.expm(-Lam * (d - ui)) @ KG for ui in u])  # (nq, n, m)
            Q = np.einsum("q,qj,qab->jab", wq, Lg, kern)  # (M+1, n, m)
            for j in range(M + 1):
                L[:n][:, col_block(j)] += Q[j]
        # derivative rows: y'(θ_j) = Σ_k Dm[j, k] y_k, j = 1..M
        for j in range(1, M + 1):
            r = n + (j - 1) * m + np.arange(m)
            for kk in range(M + 1):
                L[np.ix_(r, col_block(kk))] += Dm[j, kk] * np.eye(m)
    return L


def _default_points(system: DelaySystem) -> int:
    """A first resolution: enough nodes for ``e^{sθ}`` with ``|s| d̄`` of a few tens."""
    d = float(system.delay)
    return int(min(48, max(16, math.ceil(12 + 2.0 * d))))


# ---------------------------------------------------------------------------------------------
# Newton polishing on the exact characteristic equation   (docs/analysis.md §2.2)
# ---------------------------------------------------------------------------------------------


@dataclass
class _Polished:
    s: complex
    steps: int
    last_step: float
    ok: bool
    reason: str = ""


def _newton(ch: Characteristic, s0: complex, *, tol: float = 1e-13, maxit: int = 40) -> _Polished:
    """Newton on ``det Δ(s) = 0``: ``s ← s − 1/tr(Δ(s)⁻¹Δ'(s))`` (docs/analysis.md eq. 2.3).

    A start that wanders off (moves by more than half its own size) or does not converge is
    reported as not ok: such starts are the discretisation's spurious eigenvalues.
    """
    s = complex(s0)
    last = math.inf
    reach = 0.5 * (1.0 + abs(s0))
    for k in range(1, maxit + 1):
        if s.real * ch.d < -600.0:
            return _Polished(s, k, last, False, "left the region where e^{-s d} is representable")
        D, dD = ch.matrix_and_derivative(s)
        if not (np.all(np.isfinite(D)) and np.all(np.isfinite(dD))):
            return _Polished(s, k, last, False, "non-finite characteristic matrix")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lu, piv = scipy.linalg.lu_factor(D, check_finite=False)
        if np.any(np.diag(lu) == 0):
            return _Polished(s, k, 0.0, True)  # exactly singular: s is a root
        tr = np.trace(scipy.linalg.lu_solve((lu, piv), dD, check_finite=False))
        if not np.isfinite(tr) or tr == 0:
            return _Polished(s, k, last, False, "zero or non-finite Newton derivative")
        step = 1.0 / tr
        s = s - step
        last = abs(step)
        if abs(s - s0) > reach:
            return _Polished(s, k, last, False, f"wandered from {s0:.4g} to {s:.4g}")
        if last <= tol * max(1.0, abs(s)):
            return _Polished(s, k, last, True)
    # a multiple root converges linearly; accept stagnation at the √eps level
    ok = last <= 1e-6 * max(1.0, abs(s))
    return _Polished(s, maxit, last, ok, "" if ok else f"no convergence in {maxit} steps (last step {last:.2e})")


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Root:
    """One characteristic root ``s = σ + iω`` of the delay system (with its conjugate if ``ω > 0``).

    Attributes
    ----------
    value : complex
        The root (per unit Ωt), ``Im ≥ 0``.
    participation : tuple of (label, share)
        Participation of each state, ``|w̄_i v_i| / Σ|w̄_j v_j|`` with ``v``, ``w`` the right and
        left null vectors of ``Δ(s)``; largest first (scale-invariant).
    vector : array (n,)
        Right null vector ``Δ(s) v = 0``, normalised to ``‖v‖ = 1`` with its largest entry real.
    residual : float
        ``σ_min(Δ(s)) / σ_max(Δ(s))`` at the polished root.
    newton_steps : int
    correction : float
        ``|s − s_h|``: distance from the discretised generator's eigenvalue to the polished root.
    """

    value: complex
    participation: tuple[tuple[str, float], ...]
    vector: np.ndarray = field(repr=False)
    residual: float
    newton_steps: int
    correction: float

    @property
    def growth_rate(self) -> float:
        """σ = Re s (per unit Ωt); > 0 grows."""
        return float(self.value.real)

    @property
    def frequency(self) -> float:
        """ω = Im s ≥ 0 (rad per unit Ωt, i.e. per revolution)."""
        return float(self.value.imag)

    @property
    def damping_ratio(self) -> float:
        """ζ = −σ/|s| (1 for a real decaying root)."""
        a = abs(self.value)
        return float(-self.value.real / a) if a > 0 else 0.0

    @property
    def time_constant(self) -> float:
        """−1/σ (Ωt) for a decaying root; ``inf`` if σ ≥ 0."""
        return float(-1.0 / self.value.real) if self.value.real < 0 else math.inf

    @property
    def oscillatory(self) -> bool:
        return self.value.imag > 0.0

    def dominant(self, share: float = 0.6, most: int = 5) -> tuple[str, ...]:
        """The fewest states (at most ``most``) that together hold ``share`` of the participation."""
        out, tot = [], 0.0
        for lab, p in self.participation:
            if tot >= share or len(out) >= most:
                break
            out.append(lab)
            tot += p
        return tuple(out)

    def as_dict(self) -> dict:
        return {
            "growth_rate": self.growth_rate,
            "frequency": self.frequency,
            "damping_ratio": self.damping_ratio,
            "dominant": list(self.dominant()),
            "participation": {lab: p for lab, p in self.participation if p >= 1e-3},
            "residual": self.residual,
            "newton_steps": self.newton_steps,
        }


@dataclass(frozen=True)
class Spectrum:
    """The rightmost characteristic roots of a delay system (conjugates listed once).

    ``verification`` says how completeness was checked: ``"argument principle"`` (the number of
    roots right of ``sigma_check`` counted independently equals the roots listed there),
    ``"resolution"`` (the same polished roots at ``points`` and 1.5× as many nodes), or ``None``.
    """

    roots: tuple[Root, ...]
    delay: float
    points: int
    state_labels: tuple[str, ...]
    verification: str | None = None
    sigma_check: float | None = None
    count_check: int | None = None

    @property
    def rightmost(self) -> Root:
        return self.roots[0]

    @property
    def abscissa(self) -> float:
        """Spectral abscissa max Re s (per unit Ωt)."""
        return self.roots[0].growth_rate

    @property
    def unstable(self) -> tuple[Root, ...]:
        return tuple(r for r in self.roots if r.growth_rate > 0)

    def as_dict(self) -> dict:
        return {
            "delay": self.delay,
            "points": self.points,
            "verification": self.verification,
            "sigma_check": self.sigma_check,
            "count_check": self.count_check,
            "abscissa": self.abscissa,
            "roots": [r.as_dict() for r in self.roots],
        }


def _make_root(ch: Characteristic, pol: _Polished, s_h: complex, labels) -> Root:
    s = pol.s
    if abs(s.imag) <= 1e-10 * max(1.0, abs(s)):
        s = complex(s.real, 0.0)
    elif s.imag < 0:
        s = s.conjugate()
    D = ch.matrix(s)
    U, sv, Vh = np.linalg.svd(D)
    v = Vh[-1].conj()
    w = U[:, -1]
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k])
    part = np.abs(np.conj(w) * v)
    part = part / part.sum() if part.sum() > 0 else part
    order = np.argsort(-part)
    res = float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0
    return Root(
        value=s,
        participation=tuple((labels[i], float(part[i])) for i in order),
        vector=v,
        residual=res,
        newton_steps=pol.steps,
        correction=float(abs(s - (s_h if s_h.imag >= 0 else s_h.conjugate()))),
    )


@contextlib.contextmanager
def _one_thread():
    """Small dense problems: multithreaded BLAS only adds overhead (7× on a loaded 2-core machine).
    Uses threadpoolctl when it is installed (it comes with scikit-learn); otherwise a no-op."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        yield
        return
    with threadpool_limits(1):
        yield


def _multiplicity(s: complex) -> int:
    return 2 if s.imag > 0 else 1


def _spectrum_at(ch: Characteristic, points: int, count: int, extra: int, cluster: bool = True):
    """Polish the rightmost eigenvalues of the discretised generator; distinct roots, rightmost first."""
    L = generator_matrix(ch.system, points)
    ev = np.linalg.eigvals(L)
    if not np.all(np.isfinite(ev)):
        raise AnalysisError(f"the discretised generator ({L.shape[0]} × {L.shape[0]}) has non-finite eigenvalues")
    ev = ev[ev.imag >= -1e-9 * np.maximum(1.0, np.abs(ev))]
    ev = ev[np.argsort(-ev.real, kind="stable")]
    starts: list[complex] = []
    for sh in ev:  # one start per cluster (repeated spurious eigenvalues of the collocation)
        sh = complex(sh)
        if cluster and any(abs(sh - c) <= 1e-3 * (1.0 + abs(sh)) for c in starts):
            continue
        starts.append(sh)
        if len(starts) >= count + extra:
            break
    found: list[tuple[_Polished, complex]] = []
    for sh in starts:
        pol = _newton(ch, sh)
        if not pol.ok:
            continue  # a spurious eigenvalue of the discretisation; completeness is checked separately
        s = pol.s if pol.s.imag >= 0 else pol.s.conjugate()
        if abs(s.imag) <= 1e-10 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        pol.s = s
        if any(abs(s - f.s) <= 1e-8 * max(1.0, abs(s)) for f, _ in found):
            continue
        found.append((pol, sh))
    found.sort(key=lambda fs: (-fs[0].s.real, fs[0].s.imag))
    return found


def _gap_below(found, n: int) -> float:
    """A line between the n-th root and the next one to the left (for the completeness count)."""
    rn = found[n - 1][0].s.real
    below = [p.s.real for p, _ in found[n:] if p.s.real < rn - 1e-9 * max(1.0, abs(rn))]
    if below:
        return 0.5 * (rn + below[0])
    return rn - max(0.05, 0.1 * abs(rn))


def roots(config_or_system, *, n: int = 6, points: int | None = None, verify: bool = True,
          max_evaluations: int = 400_000) -> Spectrum:
    """The ``n`` rightmost characteristic roots (docs/analysis.md §2), conjugate pairs listed once.

    Parameters
    ----------
    config_or_system : Config, model or DelaySystem
        A validated config (the model is built from ``[model]``/``[output]``), a model, or a system.
        The roots do not depend on the trim: the system is linear.
    n : int
        How many roots (pairs count once).
    points : int, optional
        Chebyshev nodes on the delay interval for the discretised generator (default from d̄).
    verify : bool
        Check that no root is missing to the right of the ``n``-th: by the argument principle
        (:func:`count_roots`) on a line just left of it, or, where that sweep would take more
        than ``max_evaluations`` evaluations, by repeating at 1.5× the nodes.  The generator is
        refined (up to twice) while roots are missing; then :class:`AnalysisError`.

    Returns
    -------
    Spectrum
        Roots sorted by decreasing growth rate, each polished by Newton on ``det Δ(s) = 0`` to a
        relative step ≤ 1e-13, with participation factors of the states.
    """
    system = as_system(config_or_system)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    n = int(n)
    labels = tuple(system.state_labels)
    with _one_thread():
        ch = Characteristic(system)
        if _history_columns(system).size == 0:
            # no delayed term reaches the dynamics: Δ(s) = sI − A, a finite spectrum (eq. 1.6)
            ev = np.linalg.eigvals(system.A)
            ev = ev[ev.imag >= -1e-12 * np.maximum(1.0, np.abs(ev))]
            ev = ev[np.lexsort((ev.imag, -ev.real))]
            sel = [(_Polished(complex(e), 0, 0.0, True), complex(e)) for e in ev[:n]]
            return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, 0, labels,
                            "finite spectrum (no delayed term in the dynamics)")
        M = int(points) if points is not None else _default_points(system)
        extra = n + 6
        note = ""
        for attempt in range(3):
            found = _spectrum_at(ch, M, n, extra, cluster=attempt == 0)
            if len(found) < n:
                note = f"found only {len(found)} distinct roots at {M} nodes (asked for {n})"
                M, extra = int(math.ceil(M * 1.5)), 2 * extra
                continue
            sel = found[:n]
            if not verify:
                return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels)
            sigma = _gap_below(found, n)
            listed = sum(_multiplicity(p.s) for p, _ in found if p.s.real > sigma)
            try:
                rc = count_roots(system, sigma, max_evaluations=max_evaluations)
            except AnalysisError as err:
                if "not available" not in str(err) and "lies on the line" not in str(err):
                    raise
                rc = None
            if rc is not None:
                if rc.count == listed:
                    return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels,
                                    "argument principle", sigma, rc.count)
                if rc.count < listed:
                    raise AnalysisError(
                        f"inconsistent root count right of Re s = {sigma:.6g}: {listed} polished roots, "
                        f"{rc.count} by the argument principle (a multiple root, or ill-conditioning)"
                    )
                note = f"{rc.count - listed} root(s) right of Re s = {sigma:.6g} not found at {M} nodes"
            else:
                M2 = int(math.ceil(M * 1.5))
                found2 = _spectrum_at(ch, M2, n, extra)
                b = [p.s for p, _ in found2[: n + 2]]
                if len(found2) >= n and all(any(abs(p.s - y) <= 1e-8 * max(1.0, abs(p.s)) for y in b) for p, _ in sel):
                    return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels, "resolution")
                note = f"the rightmost roots changed between {M} and {M2} nodes"
            M, extra = int(math.ceil(M * 1.5)), 2 * extra
    raise AnalysisError(f"characteristic roots not resolved: {note} (delay d̄ = {ch.d:g}); try more points")


# ---------------------------------------------------------------------------------------------
# argument principle along a vertical line   (docs/analysis.md §2.4)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RootCount:
    """Number of characteristic roots with ``Re s > sigma`` (with multiplicity, conjugates twice)."""

    count: int
    sigma: float
    tail: float  # frequency beyond which the perturbation bound holds
    evaluations: int


def count_roots(config_or_system, sigma: float = 0.0, *, max_evaluations: int = 200_000) -> RootCount:
    r"""Number of characteristic roots with ``Re s > σ``, by the argument principle (eq. 2.5).

    Write ``Δ(s) = ((s+α)I − A)(I − X(s))`` with ``X = ((s+α)I − A)⁻¹(A_d e^{−sd̄} + E W(s) K G + αI)``
    and α chosen so that ``(s+α)I − A`` has no zero in ``Re s ≥ σ``.  Then the roots of ``Δ`` right
    of the line are the zeros of ``g = det(I − X)``, which tends to 1 as ``|s| → ∞`` there, so
    ``Z = −(1/π) Δ_{y:0→∞} arg g(σ + iy)`` (conjugate symmetry).  Where a bound ``ρ(y) ≥ ‖X‖``
    (eq. 2.7, sampled on a fine grid and bounded in closed form far out) is ≤ 1/2, the eigenvalues
    of ``I − X`` stay in the right half-plane, so the phase change over such a stretch (and over
    the whole tail) follows from its end points; elsewhere the phase is tracked adaptively.
    Independent of the discretised generator.  Raises :class:`AnalysisError` if a root lies on
    the line or the sweep would need more than ``max_evaluations`` evaluations.
    """
    system = as_system(config_or_system)
    ch = Characteristic(system)
    n = ch.n
    sigma = float(sigma)
    calls = [0]
    if n == 0:
        return RootCount(0, sigma, 0.0, 0)
    eigA = np.linalg.eigvals(ch.A)
    alpha = max(0.0, float(np.max(eigA.real)) - sigma) + 1.0
    I = np.eye(n)
    decay = math.exp(-sigma * ch.d)
    # bounds in a diagonally balanced basis (a similarity: the spectrum of X does not change)
    probe = np.abs(ch.A) + np.abs(ch.Ad) + np.abs(ch.E) @ np.abs(ch.KG) + np.eye(n)
    _, (tvec, _) = scipy.linalg.matrix_balance(probe, permute=False, separate=True)
    T = np.asarray(tvec, dtype=float)
    Ab = ch.A * T[None, :] / T[:, None]
    Adb = ch.Ad * T[None, :] / T[:, None]
    Eb = ch.E / T[:, None]
    KGb = ch.KG * T[None, :]
    PKGb = (scipy.linalg.expm(-ch.Lam * ch.d) @ ch.KG) * T[None, :] if ch.nc else KGb
    Lam = ch.Lam
    Inc = np.eye(ch.nc)
    window = bool(ch.nc and np.any(Eb != 0))

    def bump(k: int = 1):
        calls[0] += k
        if calls[0] > max_evaluations:
            raise AnalysisError(
                f"argument-principle count at Re s = {sigma:g}: more than {max_evaluations} evaluations needed; "
                "the certificate is not available for this system"
            )

    def rho(y: np.ndarray) -> np.ndarray:
        """``‖X(σ+iy)‖ ≤ ‖R A_d‖e^{−σd̄} + ‖R E (Λ−s)⁻¹KG‖e^{−σd̄} + ‖R E (Λ−s)⁻¹e^{−Λd̄}KG‖ + α‖R‖``
        with ``R = ((s+α)I − A)⁻¹`` and ``W(s)KG = (Λ − sI)⁻¹(e^{−sd̄} − e^{−Λd̄})KG`` (eq. 2.7): the
        only fast factor along the line, ``e^{−iyd̄}``, enters through its modulus.  Vectorised."""
        y = np.asarray(y, dtype=float)
        bump(y.size)
        s = sigma + 1j * y
        nrm = lambda M: np.linalg.norm(M, 2, axis=(1, 2))  # noqa: E731
        try:
            R = np.linalg.inv((s + alpha)[:, None, None] * I[None] - Ab[None])
            bound = nrm(R @ Adb[None]) * decay + alpha * nrm(R)
            if window:
                RE = R @ Eb[None] @ np.linalg.inv(Lam[None] - s[:, None, None] * Inc[None])
                bound = bound + nrm(RE @ KGb[None]) * decay + nrm(RE @ PKGb[None])
        except np.linalg.LinAlgError:
            return np.full(y.shape, np.inf)
        return np.where(np.isfinite(bound), bound, np.inf)

    # beyond `far`, the same bound with ‖R‖ ≤ 1/(|s+α| − ‖A‖) and ‖(Λ−s)⁻¹‖ ≤ 1/(|s| − ‖Λ‖) is ≤ 1/2
    nA, nAd, nE = (float(np.linalg.norm(M, 2)) if M.size else 0.0 for M in (Ab, Adb, Eb))
    nKG = float(np.linalg.norm(KGb, 2)) if KGb.size else 0.0
    nPKG = float(np.linalg.norm(PKGb, 2)) if PKGb.size else 0.0
    nL = float(np.linalg.norm(Lam, 2)) if Lam.size else 0.0

    def far_bound(r: float) -> float:
        ra, rl = r - abs(sigma + alpha) - nA, r - abs(sigma) - nL
        if ra <= 0 or (window and rl <= 0):
            return math.inf
        return (nAd * decay + alpha + (nE * (nKG * decay + nPKG) / rl if window else 0.0)) / ra

    far = max(2.0, 2.0 * (nA + nL + abs(sigma) + alpha))
    while far_bound(far) > 0.5:
        far *= 2.0
    ys = np.concatenate([np.linspace(0.0, 1.0, 101), np.geomspace(1.0, far, max(200, int(300 * math.log10(far))))[1:]])
    safe = rho(ys) <= 0.5

    def g(y) -> np.ndarray:
        """``g = det Δ(s) / det((s+α)I − A)`` at ``s = σ + iy`` for an array of ``y``."""
        y = np.asarray(y, dtype=float)
        bump(y.size)
        s = sigma + 1j * y
        sn, ln = np.linalg.slogdet(ch.matrices(s))
        if np.any(sn == 0) or not np.all(np.isfinite(ln)):
            k = int(np.flatnonzero((sn == 0) | ~np.isfinite(ln))[0])
            raise AnalysisError(f"a characteristic root lies on the line Re s = {sigma:g} (at Im s ≈ {y[k]:.6g})")
        den = np.sum(np.log(s[:, None] + alpha - eigA[None, :]), axis=1)  # det((s+α)I − A) from eig(A)
        return sn * np.exp((ln - den.real) - 1j * den.imag)

    def eig_phase(y: float) -> float:
        """Σ Arg eig(I − X(σ+iy)): the continuous phase of g where ‖X‖ < 1."""
        bump()
        s = complex(sigma, y)
        lam = np.linalg.eigvals(np.linalg.solve((s + alpha) * I - ch.A, ch.matrix(s)))
        return float(np.sum(np.angle(lam)))

    def tracked(a: np.ndarray, b: np.ndarray) -> float:
        """Phase change of g over the intervals [a_k, b_k], by adaptive bisection in batches."""
        ga, gb = g(a), g(b)
        total = 0.0
        for _ in range(60):
            if a.size == 0:
                return total
            m = 0.5 * (a + b)
            gm = g(m)
            left, right, whole = np.angle(gm / ga), np.angle(gb / gm), np.angle(gb / ga)
            bad = (np.abs(left) > 0.4) | (np.abs(right) > 0.4) | (np.abs(left + right - whole) > 0.02)
            total += float(np.sum((left + right)[~bad]))
            a, b, ga, gb, m, gm = a[bad], b[bad], ga[bad], gb[bad], m[bad], gm[bad]
            a, b = np.concatenate([a, m]), np.concatenate([m, b])
            ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
        raise AnalysisError(f"argument-principle count at Re s = {sigma:g}: the phase did not resolve (a root very near the line?)")

    step0 = math.pi / ch.d
    total = 0.0
    lo: list[np.ndarray] = []
    i = 0
    tail = False
    while i < ys.size - 1:
        if safe[i]:
            j = i
            while j + 1 < ys.size and safe[j + 1]:
                j += 1
            if j == ys.size - 1:  # the tail: the phase of g goes to 0 at infinity
                total += -eig_phase(float(ys[i]))
                tail = True
                break
            if j > i:
                total += eig_phase(float(ys[j])) - eig_phase(float(ys[i]))
                i = j
                continue
        # [ys[i], ys[i+1]] has an end point where the bound does not hold: track it
        a_, b_ = float(ys[i]), float(ys[i + 1])
        lo.append(np.linspace(a_, b_, max(2, int(math.ceil((b_ - a_) / step0)) + 1)))
        i += 1
    if not tail:
        raise AnalysisError(f"argument-principle count at Re s = {sigma:g}: the perturbation bound never held")
    if lo:
        a_ = np.concatenate([p[:-1] for p in lo])
        b_ = np.concatenate([p[1:] for p in lo])
        total += tracked(a_, b_)
    z = -total / math.pi
    zr = round(z)
    if abs(z - zr) > 0.05 or zr < 0:
        raise AnalysisError(f"argument-principle count at Re s = {sigma:g} did not come out whole ({z:.3f})")
    Y = float(ys[np.flatnonzero(~safe)[-1] + 1]) if np.any(~safe) else 0.0
    return RootCount(int(zr), sigma, Y, calls[0])


def unstable_root_count(config_or_system, **kw) -> int:
    """Number of characteristic roots with ``Re s > 0`` (conjugate pairs twice), see :func:`count_roots`."""
    return count_roots(config_or_system, 0.0, **kw).count


# ---------------------------------------------------------------------------------------------
# stability
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stability:
    """Stability of the delay system about any equilibrium (the system is linear).

    ``stable`` is True when every characteristic root has ``Re s < 0``; ``rightmost`` is the root
    that decides it; ``unstable_count`` the number of roots in the right half-plane (conjugate
    pairs count twice) by the argument principle, which agrees with ``spectrum``.
    """

    stable: bool
    abscissa: float
    rightmost: Root
    unstable_roots: tuple[Root, ...]
    unstable_count: int
    spectrum: Spectrum

    def as_dict(self) -> dict:
        return {
            "stable": self.stable,
            "abscissa": self.abscissa,
            "unstable_count": self.unstable_count,
            "rightmost": self.rightmost.as_dict(),
            **{k: v for k, v in self.spectrum.as_dict().items() if k != "abscissa"},
        }

    def message(self) -> str:
        r = self.rightmost
        what = f"s = {r.growth_rate:.6g}" + (f" ± {r.frequency:.6g}i" if r.oscillatory else "")
        if self.stable:
            return f"stable: rightmost root {what} (per unit Ωt), dominated by {', '.join(r.dominant())}"
        return (
            f"unstable: {self.unstable_count} root(s) in the right half-plane; rightmost {what} (per unit Ωt), "
            f"dominated by {', '.join(r.dominant())}"
        )


def stability(config_or_system, *, n: int = 3, points: int | None = None, verify: bool = False) -> Stability:
    """Is the system stable?  The rightmost roots (:func:`roots`, not otherwise verified) and the
    number of roots in the right half-plane by the argument principle (:func:`count_roots` at
    ``Re s = 0``), which must agree (the generator is refined up to twice if they do not).

    Cheap enough to call before a run: one discretised generator of moderate size and one phase
    sweep along the imaginary axis (docs/analysis.md §3).  ``verify=True`` also checks that the
    listed roots are the rightmost ones (as :func:`roots` does).
    """
    system = as_system(config_or_system)
    with _one_thread():
        count = count_roots(system, 0.0).count
        want = max(int(n), 1)
        M = points
        ig = -1
        for _ in range(3):
            spec = roots(system, n=max(want, count + 1), points=M, verify=verify)
            ig = sum(_multiplicity(r.value) for r in spec.unstable)
            if ig == count:
                if not verify:
                    spec = Spectrum(spec.roots, spec.delay, spec.points, spec.state_labels, "argument principle", 0.0, count)
                return Stability(
                    stable=count == 0 and spec.abscissa < 0,
                    abscissa=spec.abscissa,
                    rightmost=spec.rightmost,
                    unstable_roots=spec.unstable,
                    unstable_count=count,
                    spectrum=spec,
                )
            M = int(math.ceil(spec.points * 1.5))
    raise AnalysisError(
        f"the discretised generator finds {ig} roots with Re s > 0 but the argument principle counts {count}; increase points"
    )


def stability_warning(config_or_system) -> str | None:
    """One line for the ``run`` command to warn with when the system is unstable (else None).

    Numerical trouble of the analysis itself is reported in the line rather than raised.
    """
    try:
        st = stability(config_or_system, n=1)
    except AnalysisError as err:
        if "periodic" in str(err):
            return None
        return f"stability check inconclusive: {err}"
    if st.stable:
        return None
    r = st.rightmost
    what = f"{r.growth_rate:.4g}" + (f" ± {r.frequency:.4g}i" if r.oscillatory else "")
    return (
        f"the system is unstable: characteristic root s = {what} per unit Ωt (grows ×e every {1 / r.growth_rate:.3g}), "
        f"dominated by {', '.join(r.dominant())}; the run will diverge"
    )


# ---------------------------------------------------------------------------------------------
# frequency response
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FrequencyResponse:
    """Gain and phase of the exact transfer function ``T(iω)`` (docs/analysis.md eq. 1.9).

    ``response[k, i]`` is ``T(iω_k)`` for output row ``i`` (labelled ``coords[i]``): a pitch
    input ``θ̄ + a sin(ωt + φ)`` gives, once transients have decayed, the output
    ``ȳ + a |T| sin(ωt + φ + arg T)``.
    """

    input: str
    output: str
    coords: tuple[str, ...]
    freq: np.ndarray
    response: np.ndarray

    @property
    def gain(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        """Principal phase in (−180, 180] deg."""
        return np.degrees(np.angle(self.response))

    @property
    def phase_unwrapped_deg(self) -> np.ndarray:
        """Phase unwrapped along the frequencies in the order given (deg)."""
        return np.degrees(np.unwrap(np.angle(self.response), axis=0))

    def as_dict(self) -> dict:
        return {
            "input": self.input,
            "output": self.output,
            "freq": self.freq.tolist(),
            "rows": [
                {
                    "coord": c,
                    "gain": self.gain[:, i].tolist(),
                    "phase_deg": self.phase_deg[:, i].tolist(),
                    "real": self.response[:, i].real.tolist(),
                    "imag": self.response[:, i].imag.tolist(),
                }
                for i, c in enumerate(self.coords)
            ],
        }


def _with_station(config, station):
    """The config with ``[output]`` reduced to one station (for a station not on the grid)."""
    from coaxflow.config import parse_config

    data = config.model_dump(by_alias=True)
    data["output"]["r"] = [float(station[0])]
    data["output"]["psi_deg"] = [float(station[1])]
    data["output"]["profile_times"] = []
    return parse_config(data)


def frequency_response(
    config_or_system, *, input: str, output: str, station: tuple[float, float] | str | None = None, freq: Sequence[float]
) -> FrequencyResponse:
    """Gain and phase of the transfer function from ``input`` to ``output`` at angular frequencies ``freq``.

    Parameters
    ----------
    input : str
        An input label (``"theta_U"``, ``"theta_L"``).
    output : str
        An output name of the system (``"V_L"``, ``"F_U"``, ...) or a state label (``"b_U"``);
        ``"V_L@r=0.7,psi=0"`` selects a station too.
    station : (r, psi_deg) or "r=..,psi=..", optional
        One station of a multi-station output; for a config, a station off the ``[output]`` grid
        is built specially (the velocity shapes at that point).  Default: every row.
    freq : sequence of float
        Angular frequencies ω ≥ 0 (rad per unit Ωt, i.e. per revolution).
    """
    try:
        name, st = parse_output_spec(output)
        if station is not None:
            st = parse_output_spec(f"{name}@{station}")[1] if isinstance(station, str) else (float(station[0]), float(station[1]))
    except ValueError as err:
        raise AnalysisInputError(f"--output: {err}") from None
    w = np.atleast_1d(np.asarray(freq, dtype=float))
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise AnalysisInputError("--freq: frequencies must be finite and ≥ 0 (rad per unit Ωt)")
    system, config = _system_of(config_or_system)
    _require_constant(system)
    if st is not None and config is not None and name in system.outputs:
        coords = system.output_coords.get(name, ())
        on_grid = any((c := _coord_station(x)) is not None and _same_station(c, st) for x in coords)
        if not on_grid and any(_coord_station(x) is not None for x in coords):
            from coaxflow.config import ConfigError
            from coaxflow.models import build_model

            try:
                system = build_model(_with_station(config, st)).system()
            except ConfigError as err:
                raise AnalysisInputError(f"--output: station {st}: {err}") from None
    rows = _output_rows(system, name, st)
    j = _input_index(system, input)
    ch = Characteristic(system)
    resp = np.array([ch.transfer(1j * wi, rows, j) for wi in w])
    if not np.all(np.isfinite(resp)):
        raise AnalysisError("the transfer function is not finite at some frequency (a root on the imaginary axis?)")
    return FrequencyResponse(input=input, output=name, coords=rows.coords, freq=w, response=resp)
