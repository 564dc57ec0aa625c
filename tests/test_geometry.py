"""Ellipsoidal coordinates (Appendix A): round trips, sign conventions, coupling points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from coaxflow.geometry import nu_on_disk, off_disk_coordinates, r_from_nu, to_cartesian, to_ellipsoidal


def test_round_trip_ellipsoidal_cartesian_ellipsoidal():
    rng = np.random.default_rng(3)
    nu = rng.uniform(-1, 1, 20000)
    eta = np.concatenate([10 ** rng.uniform(-6, 3, 15000), rng.uniform(0, 2, 5000)])
    psi = rng.uniform(0, 2 * np.pi, 20000)
    nu2, eta2, psi2 = to_ellipsoidal(*to_cartesian(nu, eta, psi))
    # The map is singular on the rim (ν = η = 0), where (ν, η) ~ √(distance): there the
    # inverse amplifies rounding by ~ ε/√(ν²+η²) (measured: 1.3e-11 at ν²+η² ≈ 2.5e-10).
    # Away from the rim the round trip is at rounding level.
    away = nu**2 + eta**2 > 1e-6
    assert np.max(np.abs(nu2 - nu)[away]) < 1e-12
    assert np.max((np.abs(eta2 - eta) / (1 + eta))[away]) < 1e-12
    assert np.max(np.abs(nu2 - nu) * np.sqrt(nu**2 + eta**2) / (1 + eta)) < 2e-15
    ok = np.abs(nu) < 1 - 1e-6
    dpsi = np.angle(np.exp(1j * (psi2[ok] - psi[ok])))
    assert np.max(np.abs(dpsi)) < 1e-9


@example(x=0.0, y=0.001538, z=30.0)  # found by hypothesis: beyond the plain bound, within the intrinsic one
@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    z=st.floats(-50, 50),
)
def test_round_trip_cartesian(x, y, z):
    # Near the axis √(1−ν²) ≈ ρ/√(1+η²) cannot be recovered from ν to better than
    # ε/(1−ν²) relative, an intrinsic limit of (ν, η) as coordinates: ρ then carries an error of
    # about ε(1+η²)/ρ (measured 0.2–0.43 of it at ρ = 1e-3 … 1.5e-3, |z| = 10 … 50, where it exceeds
    # the plain bound: 3.3e-11 at (0, 0.0015, 30)). Exclude ρ < 1e-3 and allow twice that limit.
    assume(x * x + y * y >= 1e-6)
    p = np.array([x, y, z])
    nu, eta, psi = to_ellipsoidal(x, y, z)
    q = np.array(to_cartesian(nu, eta, psi), dtype=float)
    intrinsic = 2.0 * np.finfo(float).eps * (1.0 + eta**2) / np.hypot(x, y)
    assert np.max(np.abs(q - p)) <= 1e-12 * (1 + np.linalg.norm(p)) + intrinsic


def test_sign_convention_z_down_nu_positive_above():
    # a point on the axis a distance 0.5 above the disk: z = -0.5, nu = 1, eta = 0.5
    nu, eta, _ = to_ellipsoidal(0.0, 0.0, -0.5)
    assert nu == pytest.approx(1.0) and eta == pytest.approx(0.5)
    nu, eta, _ = to_ellipsoidal(0.0, 0.0, 0.5)
    assert nu == pytest.approx(-1.0) and eta == pytest.approx(0.5)
    x, y, z = to_cartesian(0.6, 2.0, 0.0)
    assert z == pytest.approx(-1.2)  # Eq. (A.3): z = -nu*eta
    assert x < 0 and y == pytest.approx(0.0)  # psi measured from the negative x axis


def test_disk_and_plane():
    r = np.linspace(0, 1, 11)
    nu, eta, _ = to_ellipsoidal(r, 0 * r, 0 * r)
    np.testing.assert_allclose(nu, np.sqrt(1 - r**2), atol=1e-15)
    np.testing.assert_allclose(eta, 0, atol=1e-15)
    nu, _, _ = to_ellipsoidal(r, 0 * r, 0 * r, disk_side=-1)
    np.testing.assert_allclose(nu, -np.sqrt(1 - r**2), atol=1e-15)
    R = np.linspace(1, 5, 9)
    nu, eta, _ = to_ellipsoidal(R, 0 * R, 0 * R)
    np.testing.assert_allclose(nu, 0, atol=1e-15)
    np.testing.assert_allclose(eta, np.sqrt(R**2 - 1), atol=1e-14)
    np.testing.assert_allclose(nu_on_disk(r), np.sqrt(1 - r**2))
    np.testing.assert_allclose(r_from_nu(nu_on_disk(r)), r, atol=1e-15)


def test_radius_identity_A7():
    rng = np.random.default_rng(1)
    nu, eta = rng.uniform(-1, 1, 100), rng.uniform(0, 5, 100)
    x, y, z = to_cartesian(nu, eta, rng.uniform(0, 6, 100))
    np.testing.assert_allclose(x**2 + y**2 + z**2, (1 + eta**2) * (1 - nu**2) + nu**2 * eta**2)  # Eq. (A.7)


def test_off_disk_coordinates():
    r = np.linspace(0, 1, 21)
    nu0, eta0 = off_disk_coordinates(r, 0.0)
    np.testing.assert_allclose(nu0, np.sqrt(1 - r**2), atol=1e-15)
    np.testing.assert_allclose(eta0, 0, atol=1e-15)
    for d in (0.01, 0.2, 1.0, 10.0):
        nu, eta = off_disk_coordinates(r, d)
        assert np.all(nu > 0)
        x, y, z = to_cartesian(nu, eta, np.pi)  # psi = pi is the +x axis
        np.testing.assert_allclose(x, r, atol=1e-13)
        np.testing.assert_allclose(z, -d, atol=1e-13)
    nu, eta = off_disk_coordinates(0.0, 0.7)  # on the axis
    assert nu == pytest.approx(1.0) and eta == pytest.approx(0.7)
    with pytest.raises(ValueError):
        off_disk_coordinates(0.5, -0.1)
