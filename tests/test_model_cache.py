"""coaxflow.model_cache: a model's assembly kept per model content (issue 25)."""

import dataclasses
import warnings

import numpy as np
import pytest

from coaxflow import model_cache
from coaxflow.coupling import BladeGeometry
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping


@pytest.fixture(autouse=True)
def _empty():
    model_cache.clear()
    yield
    model_cache.clear()


def _model(**kw):
    return InfiniteBladeCoaxial(**({"states": 3, "flapping": Flapping(5.0, 1.08)} | kw))


@pytest.mark.parametrize("change", [
    {"states": 4}, {"spacing": 1.0000000000000002}, {"flapping": Flapping(5.0, 1.09)}, {"flapping": None},
    {"geometry": BladeGeometry(twist=-0.0)}, {"rotors": 1}, {"sigma": 0.11},
], ids=["states", "spacing-ulp", "nested-field", "none", "minus-zero", "rotors", "sigma"])  # fmt: skip
def test_every_field_is_in_the_key(change):
    base = _model()
    assert model_cache.model_key(base) == model_cache.model_key(_model())
    assert model_cache.model_key(_model(**change)) != model_cache.model_key(base)
    calls = []
    build = lambda m: (lambda: calls.append(m) or object())  # noqa: E731
    first = model_cache.kept("x", base, build(base))
    assert model_cache.kept("x", _model(), build(base)) is first and len(calls) == 1  # a hit: the same object
    other = model_cache.kept("x", _model(**change), build(change))
    assert other is not first and len(calls) == 2  # a changed field misses
    assert model_cache.kept("x", base, build(base), 24) is not first  # so does another extra key


def test_what_has_no_key_is_built_each_time():
    @dataclasses.dataclass(frozen=True)
    class WithArray:
        a: np.ndarray

    @dataclasses.dataclass
    class NotFrozen:
        x: float = 1.0

    for model in (WithArray(np.zeros(2)), NotFrozen(), [1.0]):
        assert model_cache.model_key(model) is None
        calls = []
        model_cache.kept("x", model, lambda: calls.append(1))
        model_cache.kept("x", model, lambda: calls.append(1))
        assert len(calls) == 2


def test_a_build_that_warns_is_not_kept_and_warns_again():
    def build():
        warnings.warn("conditioning", UserWarning)
        return object()

    m = _model()
    with pytest.warns(UserWarning, match="conditioning"):
        a = model_cache.kept("x", m, build)
    with pytest.warns(UserWarning, match="conditioning"):
        b = model_cache.kept("x", m, build)
    assert a is not b


def test_the_cache_holds_the_most_recent(monkeypatch):
    monkeypatch.setattr(model_cache, "MODEL_CACHE_SIZE", 2)
    objs = [model_cache.kept("x", _model(states=k), object) for k in (1, 2, 3)]
    assert model_cache.kept("x", _model(states=3), object) is objs[2]
    assert model_cache.kept("x", _model(states=1), object) is not objs[0]  # dropped


def test_a_kept_system_gives_the_runs_of_a_fresh_one():
    from coaxflow import run

    table = {"model": {"kind": "infinite-blade", "states": 3, "spacing": 1.0, "flapping": True, "lock_number": 5.0,
                       "p_squared": 1.08}, "trim": {"C_T": 0.01}, "solver": {"dt": 0.05, "t_end": 3.0}}  # fmt: skip
    first = run(table)
    assert len(model_cache._KEPT) >= 2  # the system and the blade-element maps
    again = run(table)
    model_cache.clear()
    fresh = run(table)
    for name in first.data_vars:
        assert np.array_equal(again[name].values, first[name].values, equal_nan=True)
        assert np.array_equal(fresh[name].values, first[name].values, equal_nan=True)
    moved = run(table | {"model": table["model"] | {"spacing": 1.2}})
    assert not np.array_equal(moved["V_L"].values, first["V_L"].values)
