"""Trim: pitch angles from load targets, steady states and steady terminal conditions (App. D).

The generic solver works on any :class:`~coaxflow.system.DelaySystem`: the steady outputs are
linear in the constant inputs, so the pitch that meets one load target per input solves a small
linear system (App. D's derivation, done numerically).  The dissertation's closed forms are kept
beside it as independent checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coaxflow.system import DelaySystem, SteadyState, steady_state

__all__ = ["Trim", "pitch_for_loads", "poc_load_sharing_pitch", "periodic_steady_state", "PeriodicSteadyState", "operating_point"]


@dataclass(frozen=True)
class Trim:
    """A trimmed operating point: pitch inputs (rad, or the model's scaled units) and steady state."""

    pitch: np.ndarray  # control inputs (θ_U, θ_L), rad
    steady: "SteadyState | PeriodicSteadyState"


def operating_point(system: DelaySystem, u, *, terminal: str = "steady"):
    """The steady state under constant input ``u``: constant (App. D) or periodic (harmonic balance)."""
    if system.is_periodic:
        return periodic_steady_state(system, u, terminal=terminal)
    return steady_state(system, u, terminal=terminal)


def pitch_for_loads(
    system: DelaySystem, targets: dict[str, tuple[int, float]], *, terminal: str = "steady"
) -> Trim:
    """Control inputs whose steady state meets ``targets`` (D.13-D.17, D.34-D.39).

    ``targets`` maps an output name to ``(row, value)``; there must be one target per control
    input (:attr:`DelaySystem.controls`; fixed inputs keep their values).  For a periodic system
    the targets are met by the revolution means of the periodic steady state.  The steady
    outputs are affine in the controls, so the pitch solves a small linear system.
    ``terminal`` selects the co-state terminal condition used in the steady solution.
    """
    p = len(system.controls)
    if len(targets) != p:
        raise ValueError(f"need {p} load targets for {p} control inputs, got {len(targets)}")
    probes = [system.full_input(np.zeros(p))] + [system.full_input(np.eye(p)[j]) for j in range(p)]
    if system.is_periodic:
        states = _harmonic_balance(system, probes, terminal=terminal)
    else:
        states = [steady_state(system, u, terminal=terminal) for u in probes]
    def loads(ss):
        return np.array([ss.output(system, name)[row] for name, (row, _) in targets.items()])
    g0 = loads(states[0])
    G = np.column_stack([loads(ss) - g0 for ss in states[1:]])
    cond = np.linalg.cond(G)
    if not np.isfinite(cond) or cond > 1e10:
        raise np.linalg.LinAlgError(f"load-sharing trim is singular (cond = {cond:.3g})")
    goal = np.array([v for (_, v) in targets.values()], dtype=float)
    pitch = np.linalg.solve(G, goal - g0)
    return Trim(pitch=pitch, steady=operating_point(system, system.full_input(pitch), terminal=terminal))


def poc_load_sharing_pitch(*, k: float, h: float, q: float, total: float = 1.0) -> tuple[float, float]:
    """Proof-of-concept load sharing in closed form, eqs. D.16-D.17 as corrected.

    With ``F_U = F_L = α_U = α_L = δ_U = F/2`` (D.15), eq. 3.19 gives ``θ_U = ½F(1 + k + q)`` and
    eq. 3.26 gives ``θ_L = ½F(1 + k + 2h − q)``; for ``h = k`` this is ``½F(1 + 3k − q)`` — the
    printed D.17 has ``+q``, a sign error (docs/errata.md; Table 3-1 confirms ``−q``).

    Parameters
    ----------
    k : float
        Inflow feedback of each rotor (eq. 3.13), ≥ 0.
    h : float
        Cross feedback on the lower rotor (eq. 3.26), ≥ 0.
    q : float
        The delayed wake factor ``e^{−λd}`` (λ = 2π/3, d the spacing in radii), in (0, 1].
    total : float, default 1.0
        Total lift F = F_U + F_L (nondimensional).

    Returns
    -------
    (float, float)
        θ_U and θ_L (nondimensional pitch of eq. 3.13).

    References
    ----------
    C. Seidel, dissertation (2020): eqs. 3.19, 3.26, D.15-D.17 and Table 3-1.

    Examples
    --------
    Table 3-1 at d = 1 (printed: 1.06, 1.94):

    >>> import math
    >>> th = poc_load_sharing_pitch(k=1.0, h=1.0, q=math.exp(-2 * math.pi / 3))
    >>> [round(t, 4) for t in th]
    [1.0616, 1.9384]
    """
    half = 0.5 * total
    return half * (1.0 + k + q), half * (1.0 + k + 2.0 * h - q)


# --------------------------------------------------------------------------------------------
# Periodic steady state (finite blades): harmonic balance with the exact delay and window
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PeriodicSteadyState:
    """The periodic solution of a periodic :class:`DelaySystem` under constant input ``u``.

    ``x(t) = Σ_k X_k e^{ikΩt}`` over the dynamics period ``T = 2π/Ω``, with the co-state felt by
    the lower rotor ``c(t) = Σ_k C_k e^{ikΩt}`` and the constant terminal value ``δ_T``.
    Attributes ``x``, ``costate``, ``load`` are the revolution means (real), as in
    :class:`~coaxflow.system.SteadyState`; the ``*_at`` methods give the values over time.
    """

    system: DelaySystem
    u: np.ndarray
    terminal: np.ndarray
    ks: np.ndarray  # harmonic numbers (of Ω), −K..K
    X: np.ndarray  # (2K+1, n) complex
    C: np.ndarray  # (2K+1, nc) complex
    F: np.ndarray  # (2K+1, nc) complex
    Omega: float
    truncation: float  # relative size of the highest harmonics kept

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.Omega

    def _series(self, coef, t, shift=0.0):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ph = np.exp(1j * self.Omega * np.multiply.outer(t - shift, self.ks))
        return (ph @ coef).real

    @property
    def x(self) -> np.ndarray:
        return self.X[len(self.ks) // 2].real.copy()

    @property
    def costate(self) -> np.ndarray:
        return self.C[len(self.ks) // 2].real.copy()

    @property
    def load(self) -> np.ndarray:
        return self.F[len(self.ks) // 2].real.copy()

    def x_at(self, t) -> np.ndarray:
        return self._series(self.X, t)

    def costate_at(self, t) -> np.ndarray:
        return self._series(self.C, t)

    def output_at(self, system: DelaySystem, name: str, t) -> np.ndarray:
        """Output ``name`` at times ``t`` over the periodic steady state, shape (nt, ny)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        u = np.broadcast_to(self.u, (t.size, self.u.size))
        return system.evaluate_output(
            name, self.x_at(t), self._series(self.X, t, shift=system.delay), self.costate_at(t), self.terminal, u, t=t
        )

    def output(self, system: DelaySystem, name: str) -> np.ndarray:
        """Revolution mean of output ``name`` over the declared period (one revolution).

        Exact: the mean of a trigonometric polynomial of degree < L/2 over L equispaced samples.
        """
        g = round(system.period * self.Omega / (2.0 * math.pi))
        k_out = max(max(system.harmonics(f"{name}.{p}").ks, default=0) for p in ("C", "C_delay", "E_costate", "E_terminal", "D"))
        if k_out == 0:  # constant maps: the mean of C x(t) is C X̄ (the delay shifts phases only)
            o = system.outputs[name]
            return o.C @ self.x + o.C_delay @ self.x + o.E_costate @ self.costate + o.E_terminal @ self.terminal + o.D @ self.u
        L = 2 * (int(self.ks[-1]) * g + k_out) + 1
        t = system.period * np.arange(L) / L
        return self.output_at(system, name, t).mean(axis=0)


def periodic_steady_state(
    system: DelaySystem, u, *, terminal: str = "steady", harmonics: int | None = None, tol: float = 1e-11
) -> PeriodicSteadyState:
    """The periodic steady state under constant input ``u``; see :func:`_harmonic_balance`."""
    return _harmonic_balance(system, [u], terminal=terminal, harmonics=harmonics, tol=tol)[0]


def _harmonic_balance(
    system: DelaySystem, inputs, *, terminal: str = "steady", harmonics: int | None = None, tol: float = 1e-11
) -> list[PeriodicSteadyState]:
    """The periodic steady state under constant input ``u`` by harmonic balance (Chapter 5).

    With ``x(t) = Σ_k X_k e^{ikΩt}`` (Ω = 2π over the dynamics period) every term of the delay
    system is exact in the frequency domain: the delay multiplies harmonic k by ``e^{−ikΩd̄}`` and
    the co-state window (eqs. 3.35-3.36 in matrix form) by

        W_k = ∫₀^{d̄} e^{−Λ(d̄−s)} e^{−ikΩs} ds = e^{−ikΩd̄} (Λ − ikΩ)⁻¹ (I − e^{−(Λ − ikΩ)d̄}),

    and products with periodic coefficients are harmonic convolutions.  The unknowns are the
    harmonics X_k and F_k (the upper rotor's load) for |k| ≤ K, and δ_T: ``terminal="steady"``
    takes the steady co-state of the revolution-mean load, δ_T = Λ⁻¹K F₀ (the constant-load
    value of eqs. 4.65-4.66), ``"zero"`` δ_T = 0.  K starts at four times the coefficients'
    harmonic bandwidth and doubles until the highest harmonics kept are below ``tol`` relative.
    """
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    if terminal not in ("steady", "zero"):
        raise ValueError(f"terminal must be 'steady' or 'zero', got {terminal!r}")
    if not system.is_periodic:
        raise ValueError("periodic_steady_state needs a periodic system; use coaxflow.system.steady_state")
    n, nc, p = system.n_states, system.n_costates, system.n_inputs
    U = np.array([np.asarray(u, dtype=float).reshape(p) for u in inputs]).T  # (p, n_rhs)
    T = system.dynamics_period
    Om = 2.0 * math.pi / T
    blocks = {name: system.fourier_blocks(name, T) for name in ("A", "A_delay", "B", "E_costate", "E_terminal", "state_map", "input_map")}
    J = max(abs(j) for b in blocks.values() for j in b)
    window, d = system.window, system.delay
    Kf = window.forcing
    Phi_d = window.propagate([d])[0]
    K = max(16, 6 * J) if harmonics is None else int(harmonics)
    while True:
        ks = np.arange(-K, K + 1)
        nk = ks.size
        WK = {m: W @ Kf for m, W in window.harmonic_transforms(d, Om, ks).items()}
        N_x, N_f = nk * n, nk * nc
        size = N_x + N_f + nc
        z = lambda r, c: np.zeros((r, c))  # noqa: E731

        shifts: dict = {}

        def shift(j):  # S_j: row k, column k − j (harmonic convolution with a coefficient of harmonic j)
            if j not in shifts:
                shifts[j] = sps.eye(nk, nk, k=-j, format="csr", dtype=complex)
            return shifts[j]

        # state rows: ikΩ X_k − Σ_j [A_j + A_d,j e^{−i(k−j)Ωd̄}] X_{k−j} − Σ_j E_j W_{k−j} K F_{k−j}
        #             − (E_k Φ_d + E_T,k) δ_T = B_k u
        phase = sps.diags(np.exp(-1j * ks * Om * d))  # the delay on harmonic m of x
        XX = sps.kron(sps.diags(1j * ks * Om), sps.eye(n), format="csr")
        for j in set(blocks["A"]) | set(blocks["A_delay"]):
            if j in blocks["A"]:
                XX = XX - sps.kron(shift(j), blocks["A"][j], format="csr")
            if j in blocks["A_delay"]:
                XX = XX - sps.kron(shift(j) @ phase, blocks["A_delay"][j], format="csr")
        BD = sps.block_diag([WK[int(m)] for m in ks], format="csr")  # the window, harmonic by harmonic
        XF = sps.csr_matrix((N_x, N_f), dtype=complex)
        for j, Ej in blocks["E_costate"].items():
            XF = XF - sps.kron(shift(j), Ej, format="csr") @ BD
        XT = np.vstack([-(blocks["E_costate"].get(int(k), z(n, nc)) @ Phi_d + blocks["E_terminal"].get(int(k), z(n, nc))) for k in ks])
        # load rows: F_k − Σ_j G_j X_{k−j} = H_k u
        FX = sps.csr_matrix((N_f, N_x), dtype=complex)
        for j, Gj in blocks["state_map"].items():
            FX = FX - sps.kron(shift(j), Gj, format="csr")
        # terminal rows: δ_T − Λ⁻¹ K F_0 = 0 (steady) or δ_T = 0 (zero)
        TF = sps.lil_matrix((nc, N_f), dtype=complex)
        if terminal == "steady":
            TF[:, K * nc : (K + 1) * nc] = -window.steady_gain
        Mx = sps.bmat([[XX, XF, sps.csr_matrix(XT)], [FX, sps.eye(N_f), None], [None, TF.tocsr(), sps.eye(nc)]], format="csc")
        rhs = np.zeros((size, U.shape[1]), dtype=complex)
        for a, k in enumerate(ks):
            rhs[a * n : (a + 1) * n] = blocks["B"].get(int(k), z(n, p)) @ U
            rhs[N_x + a * nc : N_x + (a + 1) * nc] = blocks["input_map"].get(int(k), z(nc, p)) @ U
        try:
            sol = spla.splu(Mx).solve(rhs)
        except RuntimeError as err:
            raise np.linalg.LinAlgError(f"periodic steady state: the harmonic-balance system is singular ({err})") from None
        if not np.all(np.isfinite(sol)):
            raise np.linalg.LinAlgError("periodic steady state: non-finite solution")
        X = sol[:N_x].reshape(nk, n, -1)
        scale = max(float(np.abs(X).max()), 1e-300)
        top = float(max(np.abs(X[:2]).max(), np.abs(X[-2:]).max())) / scale
        if top <= tol or harmonics is not None:
            break
        if K >= 512:
            raise ArithmeticError(f"periodic steady state did not converge in harmonics (top/max = {top:.2g} at K = {K})")
        K *= 2
    out = []
    for r in range(U.shape[1]):
        Xr = X[:, :, r]
        F = sol[N_x : N_x + N_f, r].reshape(nk, nc)
        dT = sol[N_x + N_f :, r].real
        C = np.stack([WK[int(k)] @ F[a] for a, k in enumerate(ks)])
        C[K] += Phi_d @ dT
        out.append(PeriodicSteadyState(system=system, u=U[:, r].copy(), terminal=dT, ks=ks, X=Xr, C=C, F=F, Omega=Om, truncation=top))
    return out
