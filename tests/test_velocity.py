"""VelocityMaps: one statement of the disk velocities, evaluated three ways that must agree."""

from __future__ import annotations

import numpy as np
import pytest

from coaxflow.system import SignalSpace
from coaxflow.velocity import VelocityMaps


def _maps():
    rng = np.random.default_rng(3)
    comps = {"V_UU": {"alpha_U": rng.normal(size=(4, 2))}, "V_UL": {"alpha_L": rng.normal(size=(4, 2))},
             "V_LU": {"alpha_U_delayed": rng.normal(size=(4, 2)), "delta_U": rng.normal(size=(4, 2)),
                      "delta_U_terminal": rng.normal(size=(4, 2))}, "V_LL": {"alpha_L": rng.normal(size=(4, 2))}}  # fmt: skip
    return VelocityMaps(r=np.linspace(0.1, 0.9, 4), psi_deg=np.zeros(4), components=comps,
                        totals={"V_U": ("V_UU", "V_UL"), "V_L": ("V_LL", "V_LU")})


def test_evaluate_forms_and_pointwise_agree_and_totals_add_up():
    maps = _maps()
    rng = np.random.default_rng(4)
    sig = {name: rng.normal(size=2) for name in maps.signals}
    direct = maps.evaluate(sig)
    c = maps.components
    np.testing.assert_allclose(direct["V_LU"], c["V_LU"]["alpha_U_delayed"] @ sig["alpha_U_delayed"]
                               + c["V_LU"]["delta_U"] @ sig["delta_U"] + c["V_LU"]["delta_U_terminal"] @ sig["delta_U_terminal"],
                               rtol=1e-14)  # fmt: skip
    np.testing.assert_allclose(direct["V_L"], direct["V_LL"] + direct["V_LU"], rtol=1e-14)
    np.testing.assert_allclose(direct["V_U"], direct["V_UU"] + direct["V_UL"], rtol=1e-14)
    # as LinearForm outputs of a system with x = (α_U, α_L), one co-state pair
    sp = SignalSpace(n=4, p=1, nc=2)
    forms = maps.forms({"alpha_U": sp.x(slice(0, 2)), "alpha_L": sp.x(slice(2, 4)), "alpha_U_delayed": sp.xd(slice(0, 2)),
                        "delta_U": sp.c(), "delta_U_terminal": sp.T()})  # fmt: skip
    x = np.concatenate([sig["alpha_U"], sig["alpha_L"]])
    xd = np.concatenate([sig["alpha_U_delayed"], np.zeros(2)])
    for name, form in forms.items():
        y = form.x @ x + form.xd @ xd + form.c @ sig["delta_U"] + form.T @ sig["delta_U_terminal"]
        np.testing.assert_allclose(y, direct[name], rtol=1e-13, atol=1e-15)
    # each point with its own signals: the same numbers when every point has the same ones
    point = maps.evaluate_pointwise({k: np.broadcast_to(v, (4, 2)) for k, v in sig.items()})
    for name in maps.names:
        np.testing.assert_allclose(point[name], direct[name], rtol=1e-13)
    # a weighted sum over the points
    w = np.array([0.1, 0.2, 0.3, 0.4])
    red = maps.reduce(w).evaluate(sig)
    for name in maps.names:
        assert red[name][0] == pytest.approx(w @ direct[name], rel=1e-13)


def test_missing_signals_and_unknown_totals_are_named():
    maps = _maps()
    with pytest.raises(KeyError, match="delta_U_terminal"):
        maps.evaluate({k: np.zeros(2) for k in maps.signals if k != "delta_U_terminal"})
    with pytest.raises(ValueError, match="V_XX"):
        VelocityMaps(r=np.zeros(1), psi_deg=np.zeros(1), components={"V_UU": {"alpha_U": np.zeros((1, 2))}}, totals={"V_U": ("V_XX",)})


def test_only_the_named_velocities_are_the_same_numbers():
    # evaluate(names=...) sums in place; every bit must be that of the full evaluation, with a
    # history against a terminal value that broadcasts
    maps = _maps()
    rng = np.random.default_rng(5)
    sig = {name: rng.normal(size=(7, 2)) for name in maps.signals}
    sig["delta_U_terminal"] = rng.normal(size=2)
    full = maps.evaluate(sig)
    for names in (["V_U", "V_L"], ["V_LU"], ["V_L", "V_LL", "V_UU"]):
        only = maps.evaluate(sig, names=names)
        assert list(only) == names
        for name in names:
            assert only[name].shape == full[name].shape == (7, 4) and np.array_equal(only[name], full[name])
    one = {k: v[0] for k, v in sig.items() if k != "delta_U_terminal"} | {"delta_U_terminal": sig["delta_U_terminal"]}
    assert np.array_equal(maps.evaluate(one, names=["V_L"])["V_L"], maps.evaluate(one)["V_L"])  # one instant
    with pytest.raises(KeyError, match="V_XY"):
        maps.evaluate(sig, names=["V_XY"])
