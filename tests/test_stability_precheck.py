"""The pre-run stability check (issue 25): the argument-principle count first, the verdict kept
per system content, the same verdicts as the full analysis."""

import warnings

import numpy as np
import pytest

import coaxflow
from coaxflow import analysis as an
from coaxflow.analysis import stability_summary as ss
from coaxflow.models import build_model
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor

STABLE = {"model": {"kind": "infinite-blade", "states": 4, "spacing": 1.0, "flapping": True, "lock_number": 5.0,
                    "p_squared": 1.08}, "trim": {"C_T": 0.01}, "solver": {"dt": 0.05, "t_end": 2.0}}  # fmt: skip
UNSTABLE = {"model": {"kind": "poc-coaxial", "k": 0.0, "h": 100.0}, "solver": {"t_end": 2.0}}  # grows with s = 25.88


@pytest.fixture(autouse=True)
def empty_cache(monkeypatch):
    monkeypatch.setattr(ss, "_VERDICTS", type(ss._VERDICTS)())


def _system(cfg):
    return build_model(coaxflow.parse_config(cfg)).system()


def _full_verdict(system):
    """The pre-check as it was: the full analysis (rightmost roots and count) decides."""
    return None if an.stability(system, n=1).stable else "unstable"


@pytest.mark.parametrize("system", [
    PocCoaxialRotor(spacing=1.0, flapping=Flapping(5.0, 1.08)).system(),
    PocCoaxialRotor(k=0.0, h=100.0).system(),
    InfiniteBladeCoaxial(states=4, spacing=1.0, flapping=Flapping(5.0, 1.08)).system(),
    InfiniteBladeCoaxial(states=2, spacing=0.2).system(),
], ids=["poc flapping", "poc unstable", "infinite N=4", "infinite N=2"])
def test_the_count_first_gives_the_verdicts_of_the_full_analysis(system):
    line = ss.stability_warning(system)
    assert (line is None) == (_full_verdict(system) is None)
    if line is not None:
        assert line.startswith("the system is unstable: characteristic root s = ")


def test_a_stable_system_is_decided_by_the_count_alone(monkeypatch):
    def no_roots(*a, **k):
        raise AssertionError("the discretised generator was not needed")

    monkeypatch.setattr(ss, "stability", no_roots)
    assert ss.stability_warning(_system(STABLE)) is None
    with pytest.raises(AssertionError, match="not needed"):  # an unstable one still names its root
        ss.stability_warning(_system(UNSTABLE))


def test_an_unstable_system_still_names_its_growth_rate():
    line = ss.stability_warning(_system(UNSTABLE))
    assert "s = 25.88" in line and "the run will diverge" in line


def test_the_verdict_is_kept_per_system_content(monkeypatch):
    calls = []
    real = ss._stability_warning
    monkeypatch.setattr(ss, "_stability_warning", lambda system: calls.append(1) or real(system))
    assert ss.stability_warning(_system(STABLE)) is None
    assert ss.stability_warning(_system(STABLE)) is None  # a new object with the same content
    assert ss.stability_warning(coaxflow.parse_config(STABLE)) is None  # from a config
    assert len(calls) == 1
    other = {**STABLE, "model": {**STABLE["model"], "spacing": 0.5}}
    ss.stability_warning(_system(other))
    assert len(calls) == 2
    for _ in range(2):  # an unstable verdict is not kept: each run warns anew
        assert "unstable" in ss.stability_warning(_system(UNSTABLE))
    assert len(calls) == 4


def test_the_digest_sees_every_entry_and_the_harmonics():
    a, b = _system(STABLE), _system(STABLE)
    assert a is not b and ss.system_digest(a) == ss.system_digest(b)
    A = np.array(a.A)
    A[3, 2] = np.nextafter(A[3, 2], 1.0)
    import dataclasses

    assert ss.system_digest(dataclasses.replace(a, A=A)) != ss.system_digest(a)
    fb = build_model(coaxflow.load_config("examples/finite_blade.toml")).system()
    name = sorted(fb.periodic)[0]
    hm = fb.periodic[name]
    cos = np.array(hm.cos)
    cos.flat[0] += 1e-12
    changed = dataclasses.replace(fb, periodic={**fb.periodic, name: type(hm)(hm.ks, cos, hm.sin)})
    assert ss.system_digest(changed) != ss.system_digest(fb)


def test_warnings_of_the_analysis_are_not_cached_away():
    big = {"model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "states": 2, "spacing": 5.0, "flapping": True,
                     "lock_number": 5.0, "p_squared": 1.08},
           "trim": {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605},
           "solver": {"dt": 2 * np.pi / 3 / 40, "t_end": 2 * np.pi / 3, "terminal": "zero"}}  # fmt: skip
    system = _system(big)
    for _ in range(2):
        with pytest.warns(an.StabilityNotCheckedWarning, match="stability not checked before the run"):
            assert ss.stability_warning(system) is None


def test_the_not_checked_warning_points_at_the_caller():
    big = {"model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "states": 2, "spacing": 5.0},
           "trim": {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605},
           "solver": {"dt": 2 * np.pi / 3 / 40, "t_end": 2 * np.pi / 3, "terminal": "zero"}}  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        coaxflow.run(big)
    mine = [w for w in caught if issubclass(w.category, an.StabilityNotCheckedWarning)]
    assert len(mine) == 1 and mine[0].filename.endswith("simulation.py"), [(w.filename, w.lineno) for w in mine]
