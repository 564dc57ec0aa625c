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

Periodic coefficients (finite blades, Chapter 5): the Floquet multipliers ``μ = e^{sT}`` of the
monodromy operator over the dynamics period ``T`` (2π/Q), from a piecewise Chebyshev collocation
of that operator on the history segment [−d̄, 0] (the window's distributed kernel by
Gauss-Legendre quadrature) at two resolutions, each listed multiplier polished by Newton's method
on Hill's matrix, the harmonic-balance form of the characteristic matrix with the exact delay
and window, at two truncations (:func:`floquet`, docs/analysis.md §7).  Frequency responses stay
constant-coefficient only.

Units: time is nondimensional ``Ωt``; a root ``s = σ + iω`` has growth rate ``σ`` and angular
frequency ``ω`` per unit ``Ωt`` (``ω = 1`` is once per revolution).  Frequency responses take the
same angular frequency; inputs are pitch angles (rad, or the proof of concept's scaled units),
outputs velocities per ``ΩR`` (or the model's loads and states).
"""

from __future__ import annotations

import contextlib
import dataclasses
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
    "floquet",
    "floquet_stability",
    "FloquetMode",
    "FloquetSpectrum",
    "FloquetStability",
    "StabilityNotCheckedWarning",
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

    Raises :class:`AnalysisInputError` for periodic (finite-blade) systems: they have no
    characteristic equation with constant coefficients (:func:`roots` and :func:`stability`
    treat them by :func:`floquet`).
    """
    system, _ = _system_of(config_or_system)
    _require_constant(system)
    return system


def _require_constant(system: DelaySystem) -> None:
    if getattr(system, "is_periodic", False):
        raise AnalysisInputError(
            "model.kind: the system has periodic coefficients (finite blades); a characteristic equation and "
            "frequency responses need constant coefficients (its stability: roots() / stability() give Floquet multipliers)"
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
        if any(f"{name}.{part}" in system.periodic for part in ("C", "C_delay", "E_costate", "E_terminal", "D")):
            raise AnalysisInputError(
                f"--output: {name!r} has periodic coefficients (e.g. a blade's flapping seen in the rotating frame); "
                "a frequency response needs a constant output map"
            )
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
    """States whose past enters the dynamics: columns of ``A_d`` and of ``E·K G`` (the window load),
    their harmonics included for periodic systems."""

    def parts(name):
        h = system.harmonics(name)
        return [np.asarray(system._block_mean(name))] + list(h.cos) + list(h.sin)

    used = np.zeros(system.n_states, dtype=bool)
    for X in parts("A_delay"):
        used |= np.any(X != 0.0, axis=0)
    if system.n_costates and any(np.any(X != 0.0) for X in parts("E_costate")):
        for G in parts("state_map"):
            used |= np.any((system.window.forcing @ G) != 0.0, axis=0)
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
    multiplicity: int = 1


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
    multiplicity : int
        How many eigenvalues of the discretised generator converge to the root (2 for the
        identical, uncoupled flapping of two rotors, for example); counted in completeness checks.
    """

    value: complex
    participation: tuple[tuple[str, float], ...]
    vector: np.ndarray = field(repr=False)
    residual: float
    newton_steps: int
    correction: float
    multiplicity: int = 1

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
            "multiplicity": self.multiplicity,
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
        multiplicity=pol.multiplicity,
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
    ev_all = ev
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
    _multiplicities(found, ev_all)
    return found


def _multiplicities(found, ev: np.ndarray) -> None:
    """Set each polished root's multiplicity: the generator eigenvalues (folded to Im ≥ 0) whose
    nearest polished root it is, within ten times its own generator error (at least 1e-8
    relative, at most 1e-3).  For a complex root only eigenvalues with Im > 0 count (the others
    are its conjugate's)."""
    if not found:
        return
    roots_ = np.array([p.s for p, _ in found])
    radius = np.array([min(max(10.0 * abs(p.s - (sh if sh.imag >= 0 else sh.conjugate())), 1e-8 * (1.0 + abs(p.s))),
                           1e-3 * (1.0 + abs(p.s))) for p, sh in found])  # fmt: skip
    counts = np.zeros(len(found), dtype=int)
    for e in ev:
        e = complex(e)
        f = e if e.imag >= 0 else e.conjugate()
        k = int(np.argmin(np.abs(roots_ - f)))
        if abs(roots_[k] - f) > radius[k]:
            continue
        if roots_[k].imag > 0 and e.imag <= 0:
            continue
        counts[k] += 1
    for (p, _), c in zip(found, counts):
        p.multiplicity = max(1, int(c))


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
        relative step ≤ 1e-13, with participation factors of the states.  For a periodic
        (finite-blade) system, the dominant Floquet multipliers instead (:func:`floquet`, a
        :class:`FloquetSpectrum`; ``points`` is then the Chebyshev degree per piece).
    """
    system, _ = _system_of(config_or_system)
    if getattr(system, "is_periodic", False):
        return floquet(system, n=n, points=points, verify=verify)
    system = as_system(system)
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
            listed = sum(_multiplicity(p.s) * p.multiplicity for p, _ in found if p.s.real > sigma)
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
    listed roots are the rightmost ones (as :func:`roots` does).  A periodic system is decided by
    its Floquet multipliers (:func:`floquet_stability`, always at two collocation levels).
    """
    system, _ = _system_of(config_or_system)
    if getattr(system, "is_periodic", False):  # always two collocation levels (no independent count)
        return floquet_stability(system, n=n, points=points, verify=True)
    system = as_system(system)
    with _one_thread():
        count = count_roots(system, 0.0).count
        want = max(int(n), 1)
        M = points
        ig = -1
        for _ in range(3):
            spec = roots(system, n=max(want, count + 1), points=M, verify=verify)
            ig = sum(_multiplicity(r.value) * r.multiplicity for r in spec.unstable)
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

    Constant coefficients: the argument-principle count and the rightmost root (:func:`stability`).
    Periodic coefficients (finite blades): the dominant Floquet multiplier from one collocation
    level, polished on Hill's matrix (:func:`floquet` with ``n=1, verify=False``, about 0.3 s
    for ``examples/finite_blade.toml``); a system whose discretisation would exceed
    :data:`WARNING_MAX_ENTRIES` is not checked and a :class:`StabilityNotCheckedWarning` says so
    (``coaxflow stability`` still analyses it up to :data:`FLOQUET_MAX_ENTRIES`).  Numerical
    trouble of the analysis itself is reported in the line rather than raised.
    """
    system, _ = _system_of(config_or_system)
    periodic = getattr(system, "is_periodic", False)
    if periodic:
        T = system.dynamics_period
        need = _monodromy_entries(system, T, FLOQUET_DEGREE)
        if need > WARNING_MAX_ENTRIES:
            warnings.warn(
                f"stability not checked before the run: the Floquet analysis of this periodic system ({system.n_states} "
                f"states, delay d̄ = {system.delay:g}) needs {need:.3g} entries, more than the pre-run limit "
                f"{WARNING_MAX_ENTRIES:.3g}; `coaxflow stability CONFIG` analyses it",
                StabilityNotCheckedWarning,
                stacklevel=3,
            )
            return None
    try:
        if periodic:  # the dominant multiplier decides; its count is `coaxflow stability`'s job
            r = floquet(system, n=1, verify=False, max_entries=WARNING_MAX_ENTRIES).rightmost
            if r.modulus < 1.0:
                return None
        else:
            st = stability(system, n=1)
            if st.stable:
                return None
            r = st.rightmost
    except AnalysisError as err:
        return f"stability check inconclusive: {err}"
    what = f"{r.growth_rate:.4g}" + (f" ± {r.frequency:.4g}i" if r.oscillatory else "")
    if periodic:
        return (
            f"the system is unstable: Floquet multiplier |μ| = {r.modulus:.4g} per period {r.period:.4g} "
            f"(exponent s = {what} per unit Ωt, ×{r.per_revolution:.3g} per revolution), "
            f"dominated by {', '.join(r.dominant())}; the run will diverge"
        )
    return (
        f"the system is unstable: characteristic root s = {what} per unit Ωt (grows ×e every {1 / r.growth_rate:.3g}), "
        f"dominated by {', '.join(r.dominant())}; the run will diverge"
    )


class StabilityNotCheckedWarning(UserWarning):
    """The pre-run stability check skipped a system too large for it (the run goes ahead)."""


# ---------------------------------------------------------------------------------------------
# periodic systems: Floquet multipliers   (docs/analysis.md §7)
# ---------------------------------------------------------------------------------------------

#: Longest piece (Ωt) of the piecewise Chebyshev meshes of the monodromy discretisation.
FLOQUET_PIECE = 1.25
#: Chebyshev degree per piece of the first discretisation level (the second adds FLOQUET_STEP).
FLOQUET_DEGREE = 10
FLOQUET_STEP = 4
#: Largest discretised monodromy operator (entries of its dense collocation blocks) analysed.
FLOQUET_MAX_ENTRIES = 3.0e7
#: Largest system the pre-run check (:func:`stability_warning`) analyses (same measure).
WARNING_MAX_ENTRIES = 2.5e6
#: Multipliers of the two levels are the same mode when they agree to this, relative to |μ|
#: (identification only: the listed values are polished on Hill's matrix).
_LEVEL_MATCH = 1e-3
#: Largest growth (e-foldings) of the dominant mode over one piece of the collocation mesh.
_PIECE_GROWTH = 3.0
#: Dense eigenvalues below this size of the discretised operator, Arnoldi (ARPACK) above.
_DENSE_MAX = 900


def _dynamics_period(system: DelaySystem, period: float | None) -> float:
    """The period T of the monodromy: the dynamics' own, or ``period`` for a constant system."""
    T_dyn = system.dynamics_period if system.is_periodic else None
    if period is None:
        if T_dyn is None:
            raise AnalysisInputError("period: a constant-coefficient system has no period of its own; give period=T")
        return float(T_dyn)
    T = float(period)
    if not (math.isfinite(T) and T > 0):
        raise AnalysisInputError(f"period: must be positive and finite, got {period}")
    if T_dyn is not None and abs(T / T_dyn - round(T / T_dyn)) > 1e-9 * (T / T_dyn):
        raise AnalysisInputError(f"period: {T:g} is not a multiple of the dynamics period {T_dyn:.10g}")
    if T_dyn is not None and round(T / T_dyn) != 1:
        raise AnalysisInputError(f"period: use the dynamics period {T_dyn:.10g} itself (got {T:g})")
    return T


def _fourier_blocks(system: DelaySystem, name: str, T: float) -> dict[int, np.ndarray]:
    """Complex coefficients ``{j: X_j}`` of block ``name`` in harmonics of ``Ω = 2π/T``,
    ``X(t) = Σ_j X_j e^{ijΩt}`` (the block's harmonics are multiples of Ω for the dynamics blocks)."""
    mean = np.asarray(system._block_mean(name), dtype=float)
    out = {0: mean.astype(complex)}
    h = system.harmonics(name)
    if not h:
        return out
    ratio = system.period / T  # declared period / T: a harmonic k of ω is k/ratio of Ω
    for k, C, S in zip(h.ks, h.cos, h.sin):
        j = k / ratio
        if abs(j - round(j)) > 1e-9 * max(1.0, abs(j)):
            raise AnalysisError(f"block {name}: harmonic {k} of the declared period is not a harmonic of T = {T:.10g}")
        j = int(round(j))
        out[j] = out.get(j, 0) + 0.5 * (C - 1j * S)
        out[-j] = out.get(-j, 0) + 0.5 * (C + 1j * S)
    return out


def _bandwidth(system: DelaySystem, T: float) -> int:
    """J: the highest harmonic of Ω = 2π/T in the blocks that enter the perturbation dynamics."""
    return max(max(_fourier_blocks(system, nm, T)) for nm in ("A", "A_delay", "E_costate", "state_map"))


class _Mesh:
    """A piecewise Chebyshev mesh: breaks ``b_0 < … < b_P``, degree ``M`` per piece, the extreme
    points ``b_i + (b_{i+1} − b_i)(1 − cos(kπ/M))/2`` as nodes (neighbours share an end node)."""

    def __init__(self, breaks: np.ndarray, M: int):
        self.breaks = np.asarray(breaks, dtype=float)
        self.P = self.breaks.size - 1
        self.M = int(M)
        t, Dm = _cheb(self.M)
        self.y = -t  # ascending on [−1, 1]; d/dy = −d/dt
        self.Dy = -Dm
        a, b = self.breaks[:-1], self.breaks[1:]
        self.lengths = b - a
        inner = a[:, None] + self.lengths[:, None] * (self.y[None, 1:] + 1.0) / 2.0
        self.nodes = np.concatenate([self.breaks[:1], inner.ravel()])

    @property
    def size(self) -> int:
        return self.P * self.M + 1

    def weights(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Lagrange weights (len(x), M+1) of the pieces holding ``x``, and their global node indices."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        i = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, self.P - 1)
        a, b = self.breaks[i], self.breaks[i + 1]
        W = _lagrange_at(self.y, np.clip(2.0 * (x - a) / (b - a) - 1.0, -1.0, 1.0))
        return W, i[:, None] * self.M + np.arange(self.M + 1)[None, :]


def _monodromy_meshes(system: DelaySystem, T: float, M: int, piece: float) -> tuple[_Mesh, _Mesh]:
    """Solution mesh of [0, T] and history mesh of [−d̄, 0], equal pieces no longer than ``piece``."""
    d = float(system.delay)
    q = max(1, math.ceil(T / piece - 1e-9))
    p = max(1, math.ceil(d / piece - 1e-9))
    return _Mesh(np.linspace(0.0, T, q + 1), M), _Mesh(np.linspace(-d, 0.0, p + 1), M)


def _monodromy_entries(system: DelaySystem, T: float, M: int, piece: float = FLOQUET_PIECE) -> float:
    """Entries of the dense blocks of :class:`_Monodromy` at degree ``M``: the collocation matrix
    S and the window's history map Y (the rest is sparse)."""
    sol, hist = _monodromy_meshes(system, T, M, piece)
    n, m = system.n_states, _history_columns(system).size
    ns = sol.size - 1
    N = n + (hist.size - 1) * m
    return float(ns * n) ** 2 + float(ns * max(system.n_costates, 1)) * N


class _Monodromy:
    r"""Chebyshev collocation of the monodromy operator ``U(T)`` of the perturbation equation

        ẋ(t) = A(t)x(t) + A_d(t)x(t−d̄) + E(t) ∫₀^d̄ e^{−Λ(d̄−σ)} K G(t−σ) x(t−σ) dσ      (7.1)

    on its history space (docs/analysis.md §7.2).  The state is ``x(0)`` (all states) and the
    history states (columns of ``A_d`` and ``K G``) at the nodes of a piecewise Chebyshev mesh of
    [−d̄, 0); the solution over [0, T] is a piecewise polynomial on a second mesh, collocated at its
    nodes: ``S Z + R Φ = 0`` for the solution values ``Z`` given the state ``Φ``, the window
    integral by Gauss-Legendre panels that never cross a break of either mesh.  The new state
    ``U Φ`` takes ``x(T)`` and the history ``x(T + θ)`` from the solution where ``T + θ ≥ 0`` and
    from the old history elsewhere: ``U = P_Z(−S⁻¹R) + P_Φ``.  ``R = R_d + E_b Y`` is kept
    factored: ``R_d`` (the derivative at t = 0 and the delayed states, sparse), ``Y`` the window's
    map from the history to the co-states c(t_r) (dense, nc rows per node), ``E_b`` the
    block-diagonal E(t_r).
    """

    def __init__(self, system: DelaySystem, T: float, M: int, piece: float = FLOQUET_PIECE):
        import scipy.sparse as sps

        self.system = system
        self.T = float(T)
        self.M = int(M)
        n = self.n = system.n_states
        d = self.d = float(system.delay)
        cols = self.cols = _history_columns(system)
        m = self.m = cols.size
        sol, hist = self.sol, self.hist = _monodromy_meshes(system, T, M, piece)
        ns, nh = sol.size - 1, hist.size - 1
        self.N = N = n + nh * m
        NZ = ns * n
        nc = system.n_costates
        S3 = np.zeros((NZ, ns, n))  # columns: the solution node j ≥ 1, state
        R0 = np.zeros((NZ, n))  # x(0), all states
        hr, hc, hv = [], [], []  # the delayed states' history columns (sparse)
        tr = sol.nodes[1:]
        A = system.block("A", tr)
        Ad = system.block("A_delay", tr)[:, :, cols] if m else None
        E = system.block("E_costate", tr)
        I = np.eye(n)
        for r in range(ns):  # x'(t_r) − A(t_r) x(t_r): the piece's differentiation row
            i, k = divmod(r, M)
            D = sol.Dy[k + 1] * (2.0 / sol.lengths[i])
            rows = slice(r * n, (r + 1) * n)
            for kk in range(M + 1):
                j = i * M + kk
                if j == 0:
                    R0[rows] += D[kk] * I
                else:
                    S3[rows, j - 1] += D[kk] * I
            S3[rows, r] -= A[r]

        def hist_col(g):
            return cols if g == nh else n + g * m + np.arange(m)

        def put(rows, mesh, W, idx, blocks):
            """Subtract Σ_k W_k · blocks_k (n × m) at the nodes idx of one piece of ``mesh``."""
            if mesh is hist:
                r_idx = np.arange(rows.start, rows.stop)
                for w_k, g, Bk in zip(W, idx, blocks):
                    hr.append(np.repeat(r_idx, m)), hc.append(np.tile(hist_col(g), n)), hv.append(-(w_k * Bk).ravel())
                return
            for w_k, j, Bk in zip(W, idx, blocks):
                if j == 0:
                    R0[rows][:, cols] -= w_k * Bk
                else:
                    S3[rows, j - 1][:, cols] -= w_k * Bk

        if m and np.any(Ad):
            for r in range(ns):  # − A_d(t_r) x(t_r − d̄)
                td = tr[r] - d
                mesh = sol if td >= 0 else hist
                W, idx = mesh.weights([td])
                put(slice(r * n, (r + 1) * n), mesh, W[0], idx[0], np.broadcast_to(Ad[r], (M + 1, n, m)))
        window = bool(m and nc and np.any(E))
        self.Yh = np.zeros((ns * nc, nh * m)) if window else None  # c(t_r) from the history nodes θ_g < 0
        self.Y0 = np.zeros((ns * nc, m)) if window else None  # … and from x(0)[cols]
        if window:
            self._window(tr, E, put, ns)
            self.EB = sps.block_diag(list(E), format="csr")  # (NZ, ns·nc)
        self.S = S3.reshape(NZ, NZ)
        R0s = sps.coo_matrix(R0)
        cat = lambda xs, dt=float: np.concatenate(xs) if xs else np.zeros(0, dtype=dt)  # noqa: E731
        self.Rd = sps.csr_matrix((np.concatenate([R0s.data, cat(hv)]),
                                  (np.concatenate([R0s.row, cat(hr, int)]), np.concatenate([R0s.col, cat(hc, int)]))),
                                 shape=(NZ, N))  # fmt: skip
        self.window = window
        # the new state: x(T) and the history x(T + θ) at the history nodes θ_g < 0
        rz, cz, vz = [np.arange(n)], [(ns - 1) * n + np.arange(n)], [np.ones(n)]
        rp, cp, vp = [], [], []
        if m:
            taus = hist.nodes[:-1] + T
            for g, tau in enumerate(taus):
                rows = n + g * m + np.arange(m)
                if tau >= 0:
                    W, idx = sol.weights([tau])
                    for w_k, j in zip(W[0], idx[0]):
                        if w_k == 0.0:
                            continue
                        if j == 0:
                            rp.append(rows), cp.append(cols), vp.append(np.full(m, w_k))
                        else:
                            rz.append(rows), cz.append((j - 1) * n + cols), vz.append(np.full(m, w_k))
                else:
                    W, idx = hist.weights([tau])
                    for w_k, gg in zip(W[0], idx[0]):
                        if w_k == 0.0:
                            continue
                        c = cols if gg == nh else n + gg * m + np.arange(m)
                        rp.append(rows), cp.append(c), vp.append(np.full(m, w_k))
        self.PZ = sps.csr_matrix((cat(vz), (cat(rz, int), cat(cz, int))), shape=(N, NZ))
        self.PP = sps.csr_matrix((cat(vp), (cat(rp, int), cat(cp, int))), shape=(N, N))

    def _window(self, tr, E, put, ns):
        """− E(t_r) ∫_{t_r−d̄}^{t_r} e^{−Λ(d̄−t_r+τ)} K G(τ) x(τ) dτ, panel by panel (τ = t_r − σ)."""
        system, d, n, M, cols = self.system, self.d, self.n, self.M, self.cols
        nc = system.n_costates
        Lam, Kf = system.window.generator, system.window.forcing
        mu, V = np.linalg.eig(Lam)
        modal = np.isfinite(np.linalg.cond(V)) and np.linalg.cond(V) < 1e8
        Vi = np.linalg.inv(V) if modal else None
        mu_max = float(np.max(np.abs(mu))) if mu.size else 0.0
        rate = max(1.0, mu_max, _bandwidth(system, self.T) * 2.0 * math.pi / self.T)
        gx, gw = np.polynomial.legendre.leggauss(int(math.ceil((M + 1) / 2)) + 10)
        for r in range(ns):
            if not np.any(E[r]):
                continue
            t = tr[r]
            rows = slice(r * n, (r + 1) * n)
            for mesh, lo, hi in ((self.hist, t - d, min(t, 0.0)), (self.sol, max(t - d, 0.0), t)):
                if hi <= lo:
                    continue
                b = mesh.breaks
                br = np.unique(np.concatenate([[lo, hi], b[(b > lo) & (b < hi)]]))
                for a, c in zip(br[:-1], br[1:]):
                    e = np.linspace(a, c, max(1, int(math.ceil(rate * (c - a) / 4.0))) + 1)
                    half = (e[1:] - e[:-1])[:, None] / 2.0
                    taus = ((e[:-1, None] + e[1:, None]) / 2.0 + half * gx[None, :]).ravel()
                    wts = (half * gw[None, :]).ravel()
                    u = d - t + taus
                    if modal:
                        eu = ((V[None] * np.exp(-mu[None, :] * u[:, None])[:, None, :]) @ Vi[None]).real
                    else:
                        eu = np.stack([scipy.linalg.expm(-Lam * ui) for ui in u])
                    G = system.block("state_map", taus)[:, :, cols]
                    kern = wts[:, None, None] * (eu @ (Kf[None] @ G))  # (nq, nc, m)
                    W, idx = mesh.weights(np.clip(taus, a, c))
                    C = np.einsum("qk,qam->kam", W, kern)  # (M+1, nc, m): this piece's nodes
                    if mesh is self.hist:  # kept in co-state space: Y, applied with E(t_r) later
                        Yr = slice(r * nc, (r + 1) * nc)
                        for g, Cg in zip(idx[0], C):
                            if g == self.hist.size - 1:
                                self.Y0[Yr] -= Cg
                            else:
                                self.Yh[Yr, g * self.m : (g + 1) * self.m] -= Cg
                    else:
                        put(rows, mesh, np.ones(M + 1), idx[0], np.einsum("na,kam->knm", E[r], C))

    def eigenvalues(self, k: int, seed: int = 0) -> np.ndarray:
        """The ``k`` multipliers of largest modulus (all of them for small operators)."""
        import scipy.sparse.linalg as spla

        try:
            lu = scipy.linalg.lu_factor(self.S, check_finite=True)
        except (ValueError, np.linalg.LinAlgError) as err:
            raise AnalysisError(f"Floquet collocation: the collocation matrix is not usable ({err})") from None
        if np.any(np.diag(lu[0]) == 0) or not np.all(np.isfinite(lu[0])):
            raise AnalysisError("Floquet collocation: the collocation matrix is singular")
        if self.N <= _DENSE_MAX or k >= self.N - 2:
            R = self.Rd.toarray()
            if self.window:
                R[:, self.n :] += self.EB @ self.Yh
                R[:, self.cols] += self.EB @ self.Y0
            U = self.PZ @ (-scipy.linalg.lu_solve(lu, R)) + self.PP.toarray()
            if not np.all(np.isfinite(U)):
                raise AnalysisError("Floquet collocation: the discretised monodromy operator is not finite")
            ev = np.linalg.eigvals(U)
        else:
            Rd, PZ, PP, n, cols, window = self.Rd, self.PZ, self.PP, self.n, self.cols, self.window
            EB, Yh, Y0 = (self.EB, self.Yh, self.Y0) if window else (None, None, None)

            def apply(v):
                rv = Rd @ v
                if window:
                    rv = rv + EB @ (Yh @ v[n:] + Y0 @ v[cols])
                return PZ @ (-scipy.linalg.lu_solve(lu, rv)) + PP @ v

            op = spla.LinearOperator((self.N, self.N), matvec=apply, dtype=float)
            v0 = np.random.default_rng(1234 + seed).standard_normal(self.N)
            ncv = min(self.N - 1, max(2 * k + 1, 40))
            try:
                ev = spla.eigs(op, k=k, which="LM", v0=v0, ncv=ncv, tol=1e-12, maxiter=20 * self.N, return_eigenvectors=False)
            except spla.ArpackNoConvergence as err:
                raise AnalysisError(f"Floquet multipliers: Arnoldi did not converge ({len(err.eigenvalues)} of {k})") from None
        if not np.all(np.isfinite(ev)):
            raise AnalysisError("Floquet collocation: non-finite multipliers")
        return ev[np.argsort(-np.abs(ev), kind="stable")][:k]


class _Hill:
    r"""Hill's characteristic matrix of the periodic delay system, truncated at ``|k| ≤ K``.

    For ``x = e^{st} Σ_k P_k e^{ikΩt}`` (Ω = 2π/T), eq. (7.1) holds when (docs/analysis.md eq. 7.4)

        Δ_H(s) = diag((s + ikΩ)I) − 𝒯(A) − 𝒯(A_d) diag(e^{−(s+ikΩ)d̄}) − 𝒯(E) diag(W(s+ikΩ)K) 𝒯(G)

    is singular, with 𝒯(X) the block Toeplitz matrix of the harmonics of X(t) and W the window
    transform (eq. 1.3).  For constant coefficients it is block diagonal, ``Δ(s + ikΩ)``.
    """

    def __init__(self, system: DelaySystem, T: float, K: int):
        import scipy.sparse as sps

        self.system, self.T, self.K = system, float(T), int(K)
        self.Om = 2.0 * math.pi / self.T
        self.d = float(system.delay)
        n, nc = system.n_states, system.n_costates
        self.n, self.nc = n, nc
        self.ks = np.arange(-self.K, self.K + 1)
        nk = self.ks.size
        self.N = nk * n
        self.TA = self._toeplitz(_fourier_blocks(system, "A", T), (n, n))
        self.TAd = self._toeplitz(_fourier_blocks(system, "A_delay", T), (n, n))
        TE = self._toeplitz(_fourier_blocks(system, "E_costate", T), (n, nc))
        TG = self._toeplitz(_fourier_blocks(system, "state_map", T), (nc, n))
        self.window = bool(nc and TE.nnz and TG.nnz)
        Lam, Kf = system.window.generator, system.window.forcing
        mu, V = np.linalg.eig(Lam) if nc else (np.zeros(0), np.zeros((0, 0)))
        self.modal = bool(nc) and np.isfinite(np.linalg.cond(V)) and np.linalg.cond(V) < 1e8
        if self.window and self.modal:
            self.mu = mu
            self.EV = (TE @ sps.block_diag([V] * nk, format="csr")).tocsr()
            self.VKG = (sps.block_diag([np.linalg.solve(V, Kf)] * nk, format="csr") @ TG).tocsr()
        elif self.window:
            self.TE, self.TKG = TE, (sps.block_diag([Kf] * nk, format="csr") @ TG).tocsr()
        self.I = sps.identity(self.N, dtype=complex, format="csr")

    def _toeplitz(self, blocks: dict, shape):
        import scipy.sparse as sps

        r, c = shape
        nk = self.ks.size
        rows, cols, vals = [], [], []
        for j, X in blocks.items():
            nz = np.nonzero(X)
            for a in range(max(0, j), min(nk, nk + j)):  # block row k = a − K, column m = k − j
                rows.append(nz[0] + a * r)
                cols.append(nz[1] + (a - j) * c)
                vals.append(X[nz])
        if not rows:
            return sps.csr_matrix((nk * r, nk * c), dtype=complex)
        return sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(nk * r, nk * c), dtype=complex)  # fmt: skip

    def matrix(self, s: complex, derivative: bool = False):
        """``Δ_H(s)`` (CSC) and, with ``derivative``, ``Δ_H'(s)`` (CSR), docs/analysis.md eqs. 7.4-7.5."""
        import scipy.sparse as sps

        sk = complex(s) + 1j * self.ks * self.Om
        ed = sps.diags(np.repeat(np.exp(-sk * self.d), self.n))
        D = sps.diags(np.repeat(sk, self.n)) - self.TA - self.TAd @ ed
        dD = self.I + self.d * (self.TAd @ ed) if derivative else None
        if self.window and self.modal:
            phi, dphi = _phi(self.mu[None, :], sk[:, None], self.d)
            D = D - self.EV @ sps.diags(phi.ravel()) @ self.VKG
            if derivative:
                dD = dD - self.EV @ sps.diags(dphi.ravel()) @ self.VKG
        elif self.window:
            Ws = [_vanloan_window(self.system.window.generator, self.d, z) for z in sk]
            D = D - self.TE @ sps.block_diag([w for w, _ in Ws], format="csr") @ self.TKG
            if derivative:
                dD = dD - self.TE @ sps.block_diag([w for _, w in Ws], format="csr") @ self.TKG
        return (D.tocsc(), dD.tocsr()) if derivative else D.tocsc()

    def _lu(self, s: complex):
        """LU of ``Δ_H(s)`` (and ``Δ_H(s)``, ``Δ_H'(s)``); at an exactly singular matrix (``s`` a
        root to the last bit) the point is moved by 1e-11 relative, which Newton then undoes."""
        import scipy.sparse.linalg as spla

        for k in range(4):
            D, dD = self.matrix(s, derivative=True)
            if not (np.all(np.isfinite(D.data)) and np.all(np.isfinite(dD.data))):
                raise _HillFailure("non-finite Hill matrix")
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    return spla.splu(D), D, dD
            except RuntimeError:  # exactly singular
                s = s + 1e-11 * (1 + 1j) * max(1.0, abs(s)) * 10**k
        raise _HillFailure("Hill's matrix is singular at every point tried")

    def newton(self, s0: complex, v0: np.ndarray | None = None, *, tol: float = 1e-13, maxit: int = 30,
               reach: float | None = None) -> tuple[complex, np.ndarray, int]:
        """Nonlinear inverse iteration on ``Δ_H(s) v = 0`` from ``s0``: ``Δ_H(s_k) x = Δ_H'(s_k) v_k``,
        ``s_{k+1} = s_k − (u*v_k)/(u*x)``, ``v_{k+1} = x/‖x‖`` (quadratic for a simple root)."""
        s = complex(s0)
        reach = 0.25 * self.Om if reach is None else reach
        lu, _, dD = self._lu(s)
        if v0 is None:
            v = lu.solve(np.random.default_rng(7).standard_normal(self.N) + 0j)
            v = lu.solve(v / np.linalg.norm(v))
        else:
            v = np.asarray(v0, dtype=complex)
        v = v / np.linalg.norm(v)
        u = v.copy()
        for it in range(1, maxit + 1):
            x = lu.solve(dD @ v)
            den = np.vdot(u, x)
            if not np.isfinite(den) or den == 0:
                raise _HillFailure("zero or non-finite Newton denominator")
            step = np.vdot(u, v) / den
            s = s - step
            v = x / np.linalg.norm(x)
            if abs(s - s0) > reach:
                raise _HillFailure(f"wandered from {s0:.6g} to {s:.6g}")
            if abs(step) <= tol * max(1.0, abs(s)):
                return s, v, it
            lu, _, dD = self._lu(s)
        raise _HillFailure(f"no convergence in {maxit} steps (last step {abs(step):.2e})")

    def blocks(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v).reshape(self.ks.size, self.n)

    def left(self, s: complex) -> tuple[np.ndarray, float]:
        """Left null vector of ``Δ_H(s)`` by two inverse iterations, and the residual of the right one."""
        lu, D, _ = self._lu(s)
        w = lu.solve(np.random.default_rng(11).standard_normal(self.N) + 0j, trans="H")
        w = lu.solve(w / np.linalg.norm(w), trans="H")
        return w / np.linalg.norm(w), float(abs(D).sum(axis=1).max())


class _HillFailure(ArithmeticError):
    pass


def _vanloan_window(Lam: np.ndarray, d: float, s: complex) -> tuple[np.ndarray, np.ndarray]:
    """``W(s)`` and ``W'(s)`` by one block exponential (eq. 1.5), for an ill-conditioned Λ."""
    m = Lam.shape[0]
    F = np.zeros((3 * m, 3 * m), dtype=complex)
    F[:m, :m] = -Lam
    F[:m, m : 2 * m] = np.eye(m)
    F[m : 2 * m, m : 2 * m] = -s * np.eye(m)
    F[m : 2 * m, 2 * m :] = np.eye(m)
    F[2 * m :, 2 * m :] = -s * np.eye(m)
    X = scipy.linalg.expm(F * d)
    return X[:m, m : 2 * m], -X[:m, 2 * m :]


@dataclass(frozen=True)
class FloquetMode(Root):
    """One Floquet mode ``x(t) = e^{st} p(t)``, ``p`` T-periodic, of a periodic delay system.

    ``value`` is the Floquet exponent ``s`` (per unit Ωt) taken with the frequency at which the
    mode carries most of its energy: ``Im s`` is the harmonic ``harmonic`` of Ω = 2π/T plus the
    principal part (for constant coefficients exactly the characteristic root);
    ``multiplier = e^{sT}`` is the same for every ``s + ikΩ``.  ``growth_rate`` = Re s per unit
    Ωt, :attr:`per_revolution` = e^{2π Re s} the amplitude factor per revolution.  The other
    fields are those of :class:`Root`, for Hill's matrix (``participation`` summed over the
    harmonics, ``vector`` the harmonic-0 block of ``p``); ``correction`` is ``|μ − μ_h|`` between
    the polished multiplier and the collocated one, ``truncation`` the change of ``s`` between
    two Hill truncations.
    """

    multiplier: complex = 0j
    period: float = 0.0
    harmonic: int = 0
    truncation: float = 0.0
    harmonics: int = 0

    @property
    def per_revolution(self) -> float:
        """Amplitude factor per revolution (2π of Ωt), e^{2π Re s} = |μ|^{2π/T}."""
        return float(math.exp(2.0 * math.pi * self.value.real))

    @property
    def modulus(self) -> float:
        return float(abs(self.multiplier))

    def as_dict(self) -> dict:
        return {
            **super().as_dict(),
            "multiplier": {"real": self.multiplier.real, "imag": self.multiplier.imag, "abs": abs(self.multiplier)},
            "per_revolution": self.per_revolution,
            "harmonic": self.harmonic,
            "truncation": self.truncation,
            "correction": self.correction,
        }


@dataclass(frozen=True)
class FloquetSpectrum(Spectrum):
    """The dominant Floquet multipliers of a periodic delay system (conjugate pairs once), largest first.

    ``points`` is the Chebyshev degree per piece of the finer collocation level, ``levels`` both
    degrees, ``level_change`` the largest change of a listed multiplier between them (relative to
    its modulus), ``harmonics`` the truncation of Hill's matrix used for polishing.
    """

    period: float = 0.0
    harmonics: int = 0
    levels: tuple[int, ...] = ()
    level_change: float = 0.0

    @property
    def spectral_radius(self) -> float:
        return self.roots[0].modulus

    def as_dict(self) -> dict:
        d = super().as_dict()
        d.update(analysis="floquet", period=self.period, spectral_radius=self.spectral_radius, harmonics=self.harmonics,
                 levels=list(self.levels), level_change=self.level_change)
        return d


def _tolerance(mu: complex, rho: float) -> float:
    """How far apart two collocated versions of the multiplier ``mu`` may be (ρ: the largest)."""
    return _LEVEL_MATCH * abs(mu) + 1e-7 * rho


def _clusters(ev: np.ndarray) -> list[tuple[complex, int]]:
    """Collocated multipliers folded to Im ≥ 0, eigenvalues within 1e-6·|μ| merged: (mean,
    multiplicity), largest modulus first.  A complex cluster counts only its members with Im > 0
    (the others belong to the conjugate); a real one counts every member."""
    ev = np.asarray(ev, dtype=complex)
    folded = np.where(ev.imag < 0, ev.conj(), ev)
    order = np.argsort(-np.abs(folded), kind="stable")
    taken = np.zeros(ev.size, dtype=bool)
    out: list[tuple[complex, int]] = []
    for i in order:
        if taken[i]:
            continue
        z = folded[i]
        near = (~taken) & (np.abs(folded - z) <= 1e-6 * max(abs(z), 1e-300))
        taken |= near
        mean = complex(folded[near].mean())
        real = abs(mean.imag) <= 1e-9 * max(abs(mean), 1e-300)
        if real:
            mean = complex(mean.real, 0.0)
        count = int(np.sum(near)) if real else int(np.sum(near & (ev.imag > 0)))
        out.append((mean, max(1, count)))
    return out


def _match_levels(coarse, fine, count: int) -> float:
    """Worst ratio of the distance from each of the ``count`` leading fine multipliers to the
    nearest coarse one over its tolerance (:func:`_tolerance`); ≤ 1 when the levels agree."""
    if not fine:
        return 0.0
    rho = abs(fine[0][0])
    worst = 0.0
    for z, _ in fine[:count]:
        dist = min(abs(z - c) for c, _ in coarse) if coarse else math.inf
        worst = max(worst, dist / _tolerance(z, rho))
    return worst


#: Multipliers smaller than this fraction of the largest are not listed: within one period their
#: modes decay 1e4 times more than the dominant one, and the collocation resolves them poorly.
FLOQUET_FLOOR = 1e-4


#: Largest estimated fill (complex entries) of the sparse LU of Hill's matrix.
HILL_MAX_FILL = 4.0e7


def _check_hill_size(system: DelaySystem, K: int, J: int) -> None:
    """Refuse a Hill matrix whose LU would not fit: (2K+1)n rows, coupling 4J+1 harmonics wide."""
    n = system.n_states
    rows = (2 * K + 1) * n
    fill = float(rows) * min(rows, (4 * J + 1) * n)
    if fill > HILL_MAX_FILL:
        raise AnalysisError(
            f"Floquet multipliers: Hill's matrix at |k| ≤ {K} ({rows} rows, harmonics up to {J} of the period) "
            f"would need about {fill:.3g} entries in its factors (limit {HILL_MAX_FILL:.3g}); "
            "use fewer inflow harmonics or states"
        )


def _polish_floquet(system: DelaySystem, T: float, mu: complex, J: int, labels) -> FloquetMode:
    """Polish one collocated multiplier on Hill's matrix: Newton from ``log(μ)/T``, re-centred on
    the harmonic that carries the mode, and repeated with a larger truncation as a check."""
    Om = 2.0 * math.pi / T
    if mu == 0:
        raise AnalysisError("Floquet multipliers: a zero multiplier cannot be polished")
    s0 = complex(math.log(abs(mu)), math.atan2(mu.imag, mu.real)) / T
    K = max(8, 2 * J + 4)
    for _ in range(4):
        _check_hill_size(system, K + max(4, J), J)
        try:
            hill = _Hill(system, T, K)
            s, v, steps = hill.newton(s0)
            P = hill.blocks(v)
            kstar = int(hill.ks[np.argmax(np.linalg.norm(P, axis=1))])
            if kstar:  # centre the copy s + ik*Ω whose energy sits at harmonic 0
                P2 = np.zeros_like(P)
                if kstar > 0:
                    P2[: P.shape[0] - kstar] = P[kstar:]
                else:
                    P2[-kstar:] = P[: P.shape[0] + kstar]
                s, v, more = hill.newton(s + 1j * kstar * Om, P2.ravel(), reach=0.25 * Om)
                steps += more
            K2 = K + max(4, J)
            big = _Hill(system, T, K2)
            pad = np.zeros((big.ks.size, hill.n), dtype=complex)
            pad[K2 - K : K2 + K + 1] = hill.blocks(v)
            s2, v2, more = big.newton(s, pad.ravel(), reach=0.25 * Om)
        except _HillFailure as err:
            raise AnalysisError(f"Floquet multiplier {mu:.6g}: Newton on Hill's matrix (K = {K}) failed: {err}") from None
        trunc = abs(s2 - s)
        if trunc <= 1e-10 * max(1.0, abs(s2)):
            break
        K = 2 * K
    else:
        raise AnalysisError(f"Floquet multiplier {mu:.6g}: Hill's truncation did not converge (change {trunc:.2e} at K = {K})")
    s, v, hill = s2, v2, big
    if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
        s = complex(s.real, 0.0)
    w, scale = hill.left(s)
    D = hill.matrix(s)
    res = float(np.linalg.norm(D @ v) / (scale * np.linalg.norm(v))) if scale > 0 else 0.0
    part = np.abs(np.conj(hill.blocks(w)) * hill.blocks(v)).sum(axis=0)
    part = part / part.sum() if part.sum() > 0 else part
    order = np.argsort(-part)
    P0 = hill.blocks(v)[hill.K]
    kmax = int(np.argmax(np.abs(P0)))
    P0 = P0 * (abs(P0[kmax]) / P0[kmax]) / max(np.linalg.norm(P0), 1e-300) if P0[kmax] != 0 else P0
    if s.imag < 0:  # the conjugate mode, with frequency ≥ 0 (a real system)
        s, P0 = s.conjugate(), P0.conjugate()
    mult = complex(np.exp(s * T))
    if not (np.isfinite(s) and np.isfinite(mult)):
        raise AnalysisError(f"Floquet multiplier {mu:.6g}: the polished exponent is not finite")
    near = min(abs(mult - mu), abs(mult - mu.conjugate()))
    return FloquetMode(
        value=s,
        participation=tuple((labels[i], float(part[i])) for i in order),
        vector=P0,
        residual=res,
        newton_steps=steps,
        correction=float(near),
        multiplier=mult,
        period=T,
        harmonic=int(round((s.imag - (math.atan2(mult.imag, mult.real) / T)) / Om)),
        truncation=float(trunc),
        harmonics=hill.K,
    )


def floquet(config_or_system, *, n: int = 6, points: int | None = None, period: float | None = None,
            verify: bool = True, max_entries: float = FLOQUET_MAX_ENTRIES) -> FloquetSpectrum:
    r"""The ``n`` dominant Floquet multipliers of a periodic delay system (docs/analysis.md §7).

    Parameters
    ----------
    config_or_system : Config, model or DelaySystem
        A periodic (finite-blade) system; a constant one needs ``period``.
    n : int
        How many multipliers (conjugate pairs once), largest modulus first.
    points : int, optional
        Chebyshev degree per piece of the first collocation level (default :data:`FLOQUET_DEGREE`).
    period : float, optional
        The period T of the monodromy; default the dynamics period (2π/Q for Q blades).
    verify : bool
        Collocate at two levels (degree ``points`` and ``points + 4``) and require the listed
        multipliers to agree (relative 1e-4; up to two refinements); without it one level.
    max_entries : float
        Refuse (:class:`AnalysisError`) a discretisation with more entries than this.

    Every listed multiplier is polished by Newton's method on Hill's matrix of the system (the
    harmonic-balance characteristic matrix with the exact delay and window, §7.3), at two
    truncations that must agree to 1e-10; the collocated and polished multipliers must agree.
    """
    system, _ = _system_of(config_or_system)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    n = int(n)
    T = _dynamics_period(system, period)
    labels = tuple(system.state_labels)
    J = _bandwidth(system, T)
    M = FLOQUET_DEGREE if points is None else int(points)
    if M < 4:
        raise ValueError(f"points must be ≥ 4, got {points}")
    K0 = max(8, 2 * J + 4)
    _check_hill_size(system, K0 + max(4, J), J)  # before the collocation: fail fast
    with _one_thread():
        note = ""
        piece = FLOQUET_PIECE
        adapted = False
        for attempt in range(4):
            levels = (M, M + FLOQUET_STEP) if verify else (M,)
            need = max(_monodromy_entries(system, T, lv, piece) for lv in levels)
            if need > max_entries:
                raise AnalysisError(
                    f"Floquet multipliers: the collocated monodromy operator would need {need:.3g} entries "
                    f"(limit {max_entries:.3g}) for {system.n_states} states and the delay d̄ = {system.delay:g}; "
                    "use fewer inflow states or harmonics, or a shorter spacing"
                )
            sets = []
            for i, lv in enumerate(levels):
                mo = _Monodromy(system, T, lv, piece)
                sets.append(_clusters(mo.eigenvalues(min(2 * n + 8, mo.N), seed=i)))
            fine = sets[-1]
            rho = abs(fine[0][0])
            grow = math.log(max(rho, 1e-300)) / T
            if not adapted and grow * piece > _PIECE_GROWTH:  # a fast-growing mode: shorter pieces
                piece, adapted = _PIECE_GROWTH / grow, True
                continue
            fine = [(z, c) for z, c in fine if abs(z) >= FLOQUET_FLOOR * rho]
            count = min(n, len(fine))
            ratio = _match_levels(sets[0], fine, count) if verify else 0.0
            if ratio > 1.0:
                note = (f"the leading multipliers changed by up to {ratio:.3g} times the tolerance between degrees "
                        f"{levels[0]} and {levels[1]} (pieces of {piece:.3g})")
                M, piece = M + FLOQUET_STEP, piece / 2.0
                continue
            change = max((min(abs(z - c) for c, _ in sets[0]) / abs(z) for z, _ in fine[:count]), default=0.0) if verify else 0.0
            modes: list[FloquetMode] = []
            for mu, mult in fine[:count]:
                mode = _polish_floquet(system, T, mu, J, labels)
                if mode.correction > _tolerance(mu, rho):
                    raise AnalysisError(
                        f"Floquet multiplier {mu:.8g}: Hill's matrix polishes it to {mode.multiplier:.8g} "
                        f"(|Δμ| = {mode.correction:.2e}); the two methods disagree"
                    )
                for other in modes:
                    same = min(abs(other.multiplier - mode.multiplier), abs(other.multiplier - mode.multiplier.conjugate()))
                    if same <= 1e-9 * max(mode.modulus, 1e-300):
                        raise AnalysisError(
                            f"Floquet multipliers {other.multiplier:.8g} and {mu:.8g} polish to the same mode; "
                            "increase points"
                        )
                modes.append(dataclasses.replace(mode, multiplicity=mult))
            modes.sort(key=lambda r: (-r.modulus, r.value.imag))
            how = "two collocation levels, Hill's matrix" if verify else "Hill's matrix"
            return FloquetSpectrum(tuple(modes), float(system.delay), levels[-1], labels, how, None, None,
                                   period=T, harmonics=max(r.harmonics for r in modes), levels=levels, level_change=change)
    raise AnalysisError(f"Floquet multipliers not resolved: {note} (delay d̄ = {system.delay:g}); try more points")




@dataclass(frozen=True)
class FloquetStability(Stability):
    """Stability of a periodic delay system from its Floquet multipliers: stable when every
    multiplier has ``|μ| < 1`` (every exponent ``Re s < 0``).  ``unstable_count`` counts the
    listed multipliers outside the unit circle (pairs twice, with multiplicity); the list reaches
    inside the unit circle, so none of those resolved by the collocation is missing."""

    def as_dict(self) -> dict:
        d = super().as_dict()
        d["spectral_radius"] = self.spectrum.spectral_radius
        return d

    def message(self) -> str:
        r = self.rightmost
        what = f"s = {r.growth_rate:.6g}" + (f" ± {r.frequency:.6g}i" if r.oscillatory else "")
        dom = ", ".join(r.dominant())
        desc = (f"|μ| = {r.modulus:.6g} per period {r.period:.6g} ({what} per unit Ωt, "
                f"×{r.per_revolution:.4g} per revolution), dominated by {dom}")
        if self.stable:
            return f"stable: dominant Floquet multiplier {desc}"
        return f"unstable: {self.unstable_count} Floquet multiplier(s) outside the unit circle; dominant {desc}"


def _count_outside(modes) -> int:
    return sum((2 if abs(r.multiplier.imag) > 0 else 1) * r.multiplicity for r in modes if r.modulus > 1.0)


def floquet_stability(config_or_system, *, n: int = 3, points: int | None = None, verify: bool = True) -> FloquetStability:
    """Is the periodic system stable?  Its dominant Floquet multipliers (:func:`floquet`), listed
    until one lies inside the unit circle (``n`` doubled up to 48 while all listed are outside).
    ``verify=False`` uses one collocation level (the pre-run check); the listed multipliers are
    polished on Hill's matrix either way."""
    system, _ = _system_of(config_or_system)
    want = max(int(n), 1)
    while True:
        spec = floquet(system, n=want, points=points, verify=verify)
        inside = any(r.modulus < 1.0 for r in spec.roots)
        if inside or len(spec.roots) < want or want >= 48:
            break
        want = min(48, 2 * want)
    if not inside and len(spec.roots) >= want:
        raise AnalysisError(f"all {len(spec.roots)} listed Floquet multipliers lie outside the unit circle; the count is open")
    unstable = tuple(r for r in spec.roots if r.modulus > 1.0)
    top = spec.rightmost
    return FloquetStability(
        stable=top.modulus < 1.0,
        abscissa=spec.abscissa,
        rightmost=top,
        unstable_roots=unstable,
        unstable_count=_count_outside(spec.roots),
        spectrum=spec,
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


def _refuse_periodic_response(system, config) -> None:
    """Frequency responses are for constant coefficients only (issue 14): one line naming the kind."""
    if not getattr(system, "is_periodic", False):
        return
    if config is not None:
        m = config.model
        what = (f"model.kind: '{m.kind}' with harmonics = {getattr(m, 'harmonics', '?')} "
                f"(blades = {getattr(m, 'blades', '?')}) has periodic coefficients")
    else:
        what = f"model.kind: the system has periodic coefficients (period {system.dynamics_period:.6g})"
    raise AnalysisInputError(
        f"{what}; a frequency response needs constant coefficients (use harmonics = 0 for the axisymmetric "
        "model, or `coaxflow stability` for its Floquet multipliers)"
    )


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
    _refuse_periodic_response(system, config)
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
