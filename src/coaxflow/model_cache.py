"""What a model assembles, kept per model content: the delay system of a run and the velocity maps
of its blade elements (issue 25: 9 ms and 4 ms of a 60 ms run of 4 states per rotor, paid again by
every run, trim and sweep case of the same model).

A model is a frozen dataclass; its key is every field, recursively, with each number by its
exact ``repr`` (so ``-0.0`` and ``0.0`` differ, as they may in what is built from them).  A model
with any other field (an array, a solved mass flow) has no key and is built each time.  The
results are shared, so only immutable ones are kept (a :class:`~coaxflow.system.DelaySystem` has
read-only arrays; :class:`~coaxflow.velocity.VelocityMaps` is never written to).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections import OrderedDict
from typing import Callable, TypeVar

__all__ = ["model_key", "kept", "MODEL_CACHE_SIZE", "clear"]

#: Results kept (the most recently used; the oldest is dropped beyond it).
MODEL_CACHE_SIZE = 16

T = TypeVar("T")
_KEPT: OrderedDict[tuple, object] = OrderedDict()


def _key(value):
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):  # bool is an int: handled above
        return (type(value).__name__, repr(value))
    if isinstance(value, tuple):
        parts = tuple(_key(v) for v in value)
        return _NO_KEY if any(p is _NO_KEY for p in parts) else ("tuple", parts)
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and type(value).__dataclass_params__.frozen:
        fields = tuple((f.name, _key(getattr(value, f.name))) for f in dataclasses.fields(value))
        if any(k is _NO_KEY for _, k in fields):
            return _NO_KEY
        return (f"{type(value).__module__}.{type(value).__qualname__}", fields)
    return _NO_KEY


_NO_KEY = object()


def model_key(model) -> tuple | None:
    """The content key of a frozen dataclass of numbers, strings, tuples and such dataclasses (None
    for anything else)."""
    key = _key(model)
    return None if key is _NO_KEY or not isinstance(key, tuple) else key


def kept(what: str, model, build: Callable[[], T], *extra) -> T:
    """``build()``, kept under ``(what, model_key(model), *extra)`` (``extra``: hashable, e.g. the
    quadrature order); built each time for a model without a key, and kept only when building
    it warned of nothing (a warning is then given again by the next build, as before)."""
    key = model_key(model)
    if key is None:
        return build()
    full = (what, key, *extra)
    if full in _KEPT:
        _KEPT.move_to_end(full)
        return _KEPT[full]  # type: ignore[return-value]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = build()
    for w in caught:  # shown as they would have been, under the caller's filters
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    if caught:
        return value
    _KEPT[full] = value
    while len(_KEPT) > MODEL_CACHE_SIZE:
        _KEPT.popitem(last=False)
    return value


def clear() -> None:
    """Forget every kept result."""
    _KEPT.clear()
