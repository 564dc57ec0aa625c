"""The finite-blade assembly of Chapter 5 in stages: blade loads, flapping, coupling, inflow, outputs.

:class:`BladeAssembly` builds the delay system of one :class:`~coaxflow.models.finite.FiniteBladeCoaxial`
(the equations are in that module's docstring): the blade-element loads (Eqs. 5.31–5.32) and the
multiblade flapping rows (Eqs. 5.40, 5.45–5.48) written at sample times with numeric blade
azimuths, the other rotor's velocity on each blade (axial couplings 5.27–5.30, 5.36–5.44, or the
skewed fields of :mod:`coaxflow.skew_coupling`), the inflow damping of each rotor (Eqs. 5.1–5.6,
2.42), the outputs, and the :class:`~coaxflow.system.DelaySystem`.  The flow-independent forms
(:meth:`BladeAssembly.build_forms`) are built once; :meth:`BladeAssembly.system` adds what depends
on the flow.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from coaxflow.coupling import TWIST_REFERENCE, coupling, wake_velocity_maps
from coaxflow.matrices import galerkin
from coaxflow.models.massflow import MassFlow, mass_flow_operator
from coaxflow.skew import mass_flow as mass_flow_vector
from coaxflow.skew_coupling import skewed_coupling, skewed_wake_velocity_maps
from coaxflow.system import DelaySystem, LinearForm, SampledForm, SignalSpace
from coaxflow.tandem_coupling import offset_coupling

if TYPE_CHECKING:
    from coaxflow.models.finite import FiniteBladeCoaxial

__all__ = ["BladeAssembly", "CYCLIC_KEYS"]

#: The cyclic pitch inputs, rad: θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q in each rotor's own azimuth ψ'.
CYCLIC_KEYS = ("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L")

#: Relative size above which a harmonic that blade symmetry forbids is treated as a bug.
_SYMMETRY_CHECK = 1e-11


class BladeAssembly:
    """The finite-blade delay system of one :class:`FiniteBladeCoaxial`, built in stages.

    Signals (:class:`~coaxflow.system.SignalSpace`): x = (α_X per rotor, [z_X, ż_X per rotor]) with
    the multiblade flapping coordinates z; u = (θ_X per rotor, [θ_1c_U, θ_1s_U, θ_1c_L, θ_1s_L], η,
    [twist]).  The blade loads and flapping are written at sample times (:meth:`blade_terms`) and
    their harmonics recovered exactly (:meth:`build_forms`); :meth:`system` adds the flow-dependent
    inflow damping, the delay and the outputs.
    """

    def __init__(self, model: "FiniteBladeCoaxial"):
        self.model = m = model
        self.basis = basis = m.basis
        self.S = S = basis.size
        self.Q = int(m.blades)
        self.modes = m.modes
        self.nz = nz = len(self.modes)
        self.flap = m.flapping
        self.roles = roles = tuple(m.roles)
        R = len(roles)
        self.geom = geom = m.geometry
        n = R * S + (2 * R * nz if self.flap else 0)
        self.inputs = labels = m.input_labels
        self.sp = sp = SignalSpace(n=n, p=len(labels), nc=S)
        self.gal = galerkin(basis)
        self.Lam = self.gal.inflow_operator()  # M⁻¹D: Λ in axial flow (L̃ = M)
        self.chi = m.chi
        # the other rotor's field cut at M + Q harmonics of the blade azimuth (the model's own M and, for each
        # loaded harmonic m ≤ M, its first blade-passage alias Q + m; docs/forward-flight.md)
        self.skewed = skewed_coupling(basis, float(m.spacing), self.chi, harmonics=int(m.harmonics) + self.Q) \
            if (self.chi != 0.0 and R == 2 and not m.offset_pair) else None  # fmt: skip
        if m.offset_pair:  # tandem, side by side (docs/tandem.md): the same series, fields off the other axis
            self.skewed = offset_coupling(basis, float(m.spacing), m.offset, self.chi, harmonics=int(m.harmonics) + self.Q)
        self.cp = coupling(basis, m.spacing, geometry=geom)
        self.alpha = {X: sp.x(slice(j * S, (j + 1) * S)) for j, X in enumerate(roles)}
        self.aUd = sp.xd(slice(0, S))
        self.c, self.T = sp.c(), sp.T()
        o = R * S
        self.z = {X: sp.x(slice(o + 2 * j * nz, o + (2 * j + 1) * nz)) for j, X in enumerate(roles)} if self.flap else {}
        self.zd = {X: sp.x(slice(o + (2 * j + 1) * nz, o + (2 * j + 2) * nz)) for j, X in enumerate(roles)} if self.flap else {}
        self.theta = {X: sp.u(j) for j, X in enumerate(roles)}
        self.cyclic = None
        if m.cyclic is not None:
            i = labels.index(CYCLIC_KEYS[0])
            U, L = roles
            self.cyclic = {U: (sp.u(i), sp.u(i + 1)), L: (sp.u(i + 2), sp.u(i + 3))}
        self.eta = sp.u(labels.index("eta"))
        self.twist = sp.u(labels.index("twist")) if "twist" in labels else None
        self.tw_scale = 1.0 / (1.0 - geom.root_cutout)
        msign = np.where(basis.m % 2 == 0, 1.0, -1.0)  # cos/sin(m(ψ + π)) = (−1)^m cos/sin(mψ)
        self.adj = np.diag(msign)
        P = basis.pressure_mask.astype(float)
        kappa = np.where(basis.m == 0, m.sigma * m.lift_slope / 8.0, m.sigma * m.lift_slope / 4.0)
        self.rowscale = np.diag(P * kappa / self.Q)  # κ_m/Q on pressure rows only (5.7-5.9, 5.31)

    def azimuth(self, psi: np.ndarray) -> np.ndarray:
        """(L, n_shapes, S): each state's azimuthal factor at blade azimuth ψ, in its shape's row."""
        basis = self.basis
        mpsi = psi[:, None] * basis.m[None, :]
        fac = np.where(basis.is_cos[None, :], np.cos(mpsi), np.sin(mpsi))
        Az = np.zeros((psi.size, len(basis.shapes), self.S))
        Az[:, basis.shape_index, np.arange(self.S)] = fac
        return Az

    def coupling_terms(self, X: str, psi, s, Az):
        """The velocity sources of rotor X's blade load and flapping moment at blade azimuths ψ.

        Axial flow: the separable couplings (own-disk shapes for the upper rotor's delayed states and
        co-states on the lower disk, off-disk shapes otherwise; 5.27–5.30, 5.36–5.44).  Skewed flow:
        the projected fields of :mod:`coaxflow.skew_coupling` at ψ.  Returns the own-disk form
        w_own (its loads use B, B2, B̃, B̃2) and the other rotor's load and flap forms (None for an
        isolated rotor), without the sign (they are subtracted).
        """
        cp, mu, flap, col = self.cp, self.model.advance_ratio, self.flap, _col
        U = self.roles[0]
        if len(self.roles) == 1:  # an isolated rotor: its own states only (Eq. 5.27)
            return Az @ self.alpha[U], None, None
        L = self.roles[1]
        if self.skewed is None:
            own = {U: self.alpha[U], L: self.alpha[L] + self.aUd + self.adj @ self.c}[X]  # Eqs. (5.27), (5.28) + (5.30) delayed
            off = {U: self.alpha[L], L: -(self.adj @ self.T)}[X]  # Eqs. (5.29), (5.30) current co-states (ψ*)
            w_off = Az @ off
            load = (cp.C + col(mu * s) * cp.C2) @ w_off
            flap_term = (cp.Ct[None, :] + col(mu * s) * cp.Ct2[None, :]) @ w_off if flap else None
            return Az @ own, load, flap_term
        sc = self.skewed
        side, signals = ("upper", {"alpha_other": self.alpha[L]}) if X == U else \
            ("lower", {"alpha_delayed": self.aUd, "costate": self.c, "terminal": self.T, "alpha_other": self.alpha[U]})  # fmt: skip
        load = flap_term = None
        for name, form in signals.items():
            if (side, "load", name) not in sc.cos:  # the coaxial pair has no "alpha_other" below; spacing 0 only it
                continue
            term = (sc.matrices(side, "load", name, psi) + col(mu * s) * sc.matrices(side, "load_mu", name, psi)) @ form
            load = term if load is None else load + term
            if flap:
                ft = (sc.matrices(side, "flap", name, psi) + col(mu * s) * sc.matrices(side, "flap_mu", name, psi)) @ form
                flap_term = ft if flap_term is None else flap_term + ft
        return Az @ self.alpha[X], load, flap_term

    def pitch(self, X: str, s, co):
        """Blade pitch θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q (ψ' the rotor's own azimuth: cos ψ' = cos ψ,
        sin ψ' = s, the same mirror as the in-plane flow of eq. 5.13)."""
        if self.cyclic is None:
            return self.theta[X]
        c1, s1 = self.cyclic[X]
        return self.theta[X] + co * c1 + s * s1

    def blade_terms(self, t: np.ndarray):
        """Loads (5.31-5.32), MBC flapping accelerations (5.47-5.48) and per-blade outputs at the
        sample times ``t`` (all at once)."""
        m, sp, cp, Q, S, nz, flap = self.model, self.sp, self.cp, self.Q, self.S, self.nz, self.flap
        mu, eta_in, col = m.advance_ratio, self.eta, _col
        A, A2, A3, A4 = cp.A[:, None], cp.A2[:, None], cp.A3[:, None], cp.A4[:, None]
        Bt, Bt2 = cp.Bt[None, :], cp.Bt2[None, :]
        direction = dict(zip(self.roles, m.directions))  # Eqs. (5.10), (5.11); rotation = "same": +1
        ref = TWIST_REFERENCE
        loads, flaps, b_out, bd_out = {}, {}, {}, {}
        for X in self.roles:
            tau = sp.zero(S)
            zdd = sp.zero(nz) if flap else None
            bq_rows, bdq_rows = [], []
            for q in range(1, Q + 1):
                psi = direction[X] * (t + 2.0 * math.pi * (q - 1) / Q)
                # U_T = r̄ + μ s: the lower rotor turns the other way, so its blades meet the
                # in-plane flow as the mirror image, s = −sin ψ_{q,L} (Eq. (5.13), errata)
                s, co = direction[X] * np.sin(psi), np.cos(psi)
                Az = self.azimuth(psi)
                w_own, other_load, other_flap = self.coupling_terms(X, psi, s, Az)
                theta = self.pitch(X, s, co)
                if flap:
                    Tq, Tdq, Tddq, Wq = _mbc(self.modes, Q, q, psi, direction[X])
                    bq = Tq[:, None, :] @ self.z[X]
                    bdq = Tq[:, None, :] @ self.zd[X] + Tdq[:, None, :] @ self.z[X]
                    bq_rows.append(bq)
                    bdq_rows.append(bdq)
                else:
                    bq = bdq = sp.zero(1)
                bracket = (A + col(2 * mu * s) * A2 + col(mu * mu * s * s) * A3) @ theta  # Eqs. (5.31), (5.32)
                if self.twist is not None:  # θ(r̄) − θ = t(r̄ − ¾)/(1 − r̄₀) through the same U_T² weights
                    tw = (A4 - ref * A) + col(2 * mu * s) * (A - ref * A2) + col(mu * mu * s * s) * (A2 - ref * A3)
                    bracket = bracket + (self.tw_scale * tw) @ self.twist
                bracket = bracket - (A2 + col(mu * s) * A3) @ eta_in - (cp.B + col(mu * s) * cp.B2) @ w_own
                if other_load is not None:
                    bracket = bracket - other_load
                bracket = bracket - (A + col(mu * s) * A2) @ bdq - (col(mu * co) * A2 + col(mu * mu * co * s) * A3) @ bq
                tau = tau + self.rowscale @ (Az.transpose(0, 2, 1) @ bracket)
                if flap:
                    g2, p2 = flap.lock_number / 2.0, flap.p_squared
                    k_th, k_eta, k_bd, k_b = _flap_coefficients(cp, mu, s, co)
                    rhs = k_th * theta  # Eqs. (5.47), (5.48) with ψ_{q,L} and b (errata)
                    if self.twist is not None:
                        rhs = rhs + _twist_moment(cp, mu, s, self.tw_scale) * self.twist
                    rhs = rhs - k_eta * eta_in - (Bt + col(mu * s) * Bt2) @ w_own
                    if other_flap is not None:
                        rhs = rhs - other_flap
                    rhs = rhs - k_bd * bdq - k_b * bq
                    bdd = -p2 * bq + g2 * rhs  # Eq. (5.40) in the form (5.47)
                    # MBC: z̈_j = Σ_q W_j b̈_q − 2(Σ_q W_j Ṫ) ż − (Σ_q W_j T̈) z
                    zd = self.zd[X]
                    zdd = (zdd + Wq[:, :, None] @ bdd - (2.0 * np.einsum("li,lj->lij", Wq, Tdq)) @ zd
                           - np.einsum("li,lj->lij", Wq, Tddq) @ self.z[X])  # fmt: skip
            loads[X] = tau
            if flap:
                flaps[X] = zdd
                b_out[X] = SampledForm.stack(bq_rows)
                bd_out[X] = SampledForm.stack(bdq_rows)
        return loads, flaps, b_out, bd_out

    def harmonic_bound(self) -> int:
        """An upper bound on the harmonic degree of any coefficient (for exact sampling)."""
        extra = self.skewed.harmonics if self.skewed is not None else 0
        return self.model.harmonic_bound() + extra

    def build_forms(self) -> None:
        """The flow-independent forms: loads τ_X, Λτ_X, the flapping rows and per-blade outputs."""
        K = self.harmonic_bound()
        L_s = 2 * K + 3
        sample = self.blade_terms(2.0 * math.pi * np.arange(L_s) / L_s)
        period_harmonic = self.model.dynamics_harmonic

        def periodic(pick, *, blade_sum: bool) -> LinearForm:
            form = LinearForm.sampled(SampledForm.lift(pick(sample), L_s))
            return form.keep_multiples(period_harmonic, check=_SYMMETRY_CHECK * _scale(form)) if blade_sum else form

        roles = self.roles
        self.tau = {X: periodic(lambda smp, X=X: smp[0][X], blade_sum=True) for X in roles}
        self.lam_tau = {X: self.Lam @ self.tau[X] for X in roles}
        self.flap_rows, self.flap_outputs = {}, {}
        if self.flap:
            for X in roles:
                self.flap_rows[X] = (self.zd[X], periodic(lambda smp, X=X: smp[1][X], blade_sum=True))
                self.flap_outputs[X] = (periodic(lambda smp, X=X: smp[2][X], blade_sum=False),
                                        periodic(lambda smp, X=X: smp[3][X], blade_sum=False))  # fmt: skip

    def damping(self, model: "FiniteBladeCoaxial") -> dict:
        """Each rotor's inflow operator (the α* + Λ_X α rows and the co-state generator)."""
        v, roles, Lam = model.freestream, self.roles, self.Lam
        if isinstance(v, MassFlow):  # Λ_X = M⁻¹ D V_mf,X (Peters & He 1995; models/massflow.py)
            gal = self.gal
            return {X: mass_flow_operator(gal.M, gal.D, v.diagonal(self.basis, j)) for j, X in enumerate(roles)}
        if self.chi == 0.0:
            return {X: v * Lam for X in roles}  # Eqs. (5.1)-(5.6): vΛ
        # Eq. (2.42) with the Peters–He mass flow, V_T = V = √(μ² + v²): Λ_v = M⁻¹D V L̃⁻¹M
        V = model.mass_flow
        G = galerkin(self.basis, self.chi).inflow_operator(mass_flow_vector(self.basis, V, V))
        return {X: G for X in roles}

    def outputs(self, model: "FiniteBladeCoaxial") -> tuple[dict, dict]:
        """Velocities at the stations, loads, C_T, flapping per blade (and its first harmonic when cyclic)."""
        basis, S, Q, flap, roles = self.basis, self.S, self.Q, self.flap, self.roles
        U = roles[0]
        outputs = {}
        if flap:
            for X in roles:
                outputs[f"b_{X}"], outputs[f"bdot_{X}"] = self.flap_outputs[X]
        r, psi_deg = model.stations.grid()
        sel = {f"alpha_{X}": self.alpha[X] for X in roles} | {f"alpha_{U}_delayed": self.aUd, f"delta_{U}": self.c,
                                                              f"delta_{U}_terminal": self.T}  # fmt: skip
        vel = model.velocity_maps(r, psi_deg).forms(sel)
        if len(roles) == 1:
            below = wake_velocity_maps if self.chi == 0.0 else \
                (lambda b, d, r, p, X: skewed_wake_velocity_maps(b, d, self.chi, r, p, X))  # fmt: skip
            vel |= below(basis, model.spacing, r, psi_deg, U).forms(sel)
        i1 = model.first_pressure_state
        CT = 4.0 / math.sqrt(3.0)  # τ₁⁰ = (√3/4) C_T (D.24)
        outputs |= vel
        outputs |= {f"tau_{X}": self.tau[X] for X in roles}
        outputs |= {f"C_T_{X}": CT * (np.eye(S)[i1 : i1 + 1] @ self.tau[X]) for X in roles}
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*model.stations.points()))
        coords = {name: pts for name in vel}
        coords |= {f"tau_{X}": basis.labels for X in roles} | {f"C_T_{X}": (f"C_T_{X}",) for X in roles}
        blades = tuple(str(q) for q in range(1, Q + 1))
        if flap:
            coords |= {f"{b}_{X}": blades for X in roles for b in ("b", "bdot")}
        if model.cyclic is not None and flap and Q >= 3:  # the first-harmonic (tip-path-plane) flapping, fixed frame
            for X in roles:
                for mode in ("1c", "1s"):
                    name = f"b_{mode}_{X}"
                    outputs[name] = self.sp.x(self._mode_row(X, mode))
                    coords[name] = (name,)
        return outputs, coords

    def _mode_row(self, X: str, mode: str) -> int:
        j = self.roles.index(X)
        return len(self.roles) * self.S + 2 * j * self.nz + self.modes.index(mode)

    def system(self, model: "FiniteBladeCoaxial") -> DelaySystem:
        """The delay system of ``model`` (this assembly's, or one that differs only in the flow)."""
        basis, flap, roles = self.basis, self.flap, self.roles
        U = roles[0]
        damp = self.damping(model)
        rows = [-(damp[X] @ self.alpha[X]) + self.lam_tau[X] for X in roles]  # Eqs. (5.1)-(5.2), (5.4)-(5.5), (2.42)
        if flap:
            for X in roles:
                rows += list(self.flap_rows[X])
        outputs, coords = self.outputs(model)
        labels = [f"alpha_{X}[{s}]" for X in roles for s in basis.labels]
        if flap:
            for X in roles:
                labels += [f"z_{X}[{mode}]" for mode in self.modes] + [f"zdot_{X}[{mode}]" for mode in self.modes]
        fixed = {}
        if model.cyclic is not None and model.cyclic_trim == "given":
            fixed = dict(zip(CYCLIC_KEYS, (float(v) for v in model.cyclic)))
        fixed |= {"eta": float(model.climb)} | ({"twist": float(model.geometry.twist)} if self.twist is not None else {})
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows),
            load=self.tau[U],
            generator=damp[U],  # Eqs. (5.3), (5.6), (2.45): −δ* + Λ_v δ = M⁻¹D S τ_U
            forcing=self.Lam @ np.diag(basis.adjoint_diagonal),
            delay=model.delay,
            state_labels=labels,
            input_labels=self.inputs,
            costate_labels=tuple(f"delta_{U}[{s}]" for s in basis.labels),
            outputs=outputs,
            output_coords=coords,
            period=2.0 * math.pi,
            fixed_inputs=fixed,
        )


def _col(v):
    """One coefficient per sample time, as (L, 1, 1) for matrix sums."""
    return v[:, None, None]


def _flap_coefficients(cp, mu: float, s: np.ndarray, co: np.ndarray):
    """Coefficients of θ, η, ḃ_q, b_q in the flapping moment (5.47-5.48): ∫ s(r̄) U_T(…) r̄ dr̄ over the
    lifting blade, from the moments Sₖ = ∫ s r̄ᵏ dr̄; the default blade keeps the printed constants."""
    if cp.neutral:
        return (0.25 + 2.0 / 3.0 * mu * s + 0.5 * mu * mu * s * s, 1.0 / 3.0 + 0.5 * mu * s, 0.25 + mu * s / 3.0,
                mu * co / 3.0 + 0.5 * mu * mu * co * s)  # fmt: skip
    S1, S2, S3, _ = cp.moments
    return (S3 + 2.0 * S2 * mu * s + S1 * mu * mu * s * s, S2 + S1 * mu * s, S3 + S2 * mu * s,
            S2 * mu * co + S1 * mu * mu * co * s)  # fmt: skip


def _twist_moment(cp, mu: float, s: np.ndarray, scale: float) -> np.ndarray:
    """The flapping moment of a unit twist: ∫ s(r̄) U_T² (r̄ − ¾)/(1 − r̄₀) r̄ dr̄ (Eq. 5.40 with θ(r̄))."""
    S1, S2, S3, S4 = cp.moments
    ref = TWIST_REFERENCE
    return scale * ((S4 - ref * S3) + 2.0 * mu * s * (S3 - ref * S2) + mu * mu * s * s * (S2 - ref * S1))


def _scale(form: LinearForm) -> float:
    return max(1.0, max(float(np.abs(form.parts[k].coef).max(initial=0.0)) for k in form.parts))


def _mbc(modes, blades: int, q: int, psi: np.ndarray, direction: int):
    """Rows T(ψ_q), Ṫ, T̈ of b_q = Σ_j T_j z_j and the weights W_j with z_j = Σ_q W_j b_q.

    ``psi`` holds blade q's azimuth at each sample time (shape (L,)); the results have shape
    (L, modes).  ``direction`` = ±1 is dψ/dt (the lower rotor counter-rotates).  The
    differential mode uses (−1)^(q−1), constant in time.
    """
    L = psi.shape[0]
    T, Td, Tdd, W = (np.zeros((L, len(modes))) for _ in range(4))
    for j, mode in enumerate(modes):
        if mode == "0":
            T[:, j], W[:, j] = 1.0, 1.0 / blades
        elif mode == "d":
            T[:, j] = (-1.0) ** (q - 1)
            W[:, j] = T[:, j] / blades
        else:
            k = int(mode[:-1])
            c, s = np.cos(k * psi), np.sin(k * psi)
            if mode.endswith("c"):
                T[:, j], Td[:, j], Tdd[:, j], W[:, j] = c, -k * direction * s, -k * k * c, 2.0 * c / blades
            else:
                T[:, j], Td[:, j], Tdd[:, j], W[:, j] = s, k * direction * c, -k * k * s, 2.0 * s / blades
    return T, Td, Tdd, W
