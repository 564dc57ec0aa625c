"""Inflow state set: ordering, labels, masks (ERRATA open decisions 1 and 2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from coaxflow.basis import InflowBasis


def test_axisymmetric_two_states_one_odd_one_even():
    b = InflowBasis(max_harmonic=0, states_per_harmonic=2)
    assert b.size == 2
    assert b.labels == ("c0_1", "c0_2")
    assert list(b.pressure_mask) == [True, False]  # "2 inflow states (1 even and 1 odd)"
    assert b.index(0, 1) == 0  # the first odd state (m=0, n=1) comes first


@pytest.mark.parametrize("N", [2, 4, 6, 10, 20])
def test_counts_of_chapter_4(N):
    b = InflowBasis(0, N)
    assert b.pressure_mask.sum() == N // 2 and b.mass_source_mask.sum() == N // 2
    assert list(b.n) == list(range(1, N + 1))


@given(M=st.integers(0, 16), N=st.integers(1, 12))
def test_structure(M, N):
    b = InflowBasis(max_harmonic=M, states_per_harmonic=N)
    assert b.size == (2 * M + 1) * N == len(b.labels) == len(set(b.labels))
    assert np.all(b.n >= b.m + 1) and np.all(b.n <= b.m + N)
    assert np.all(b.m[b.sin_index] >= 1)
    assert b.cos_index.size == (M + 1) * N and b.sin_index.size == M * N
    # cosine block first, harmonics ascending
    assert np.all(np.diff(b.cos_index) == 1) and b.cos_index[0] == 0
    for i, s in enumerate(b.states):
        assert b.index(s.m, s.n, s.part) == i
        assert b.shapes[b.shape_index[i]] == (s.m, s.n)
        assert b.pressure_mask[i] == ((s.m + s.n) % 2 == 1) == s.is_pressure
        assert b.adjoint_diagonal[i] == (-1) ** (s.n + 1)
    sl = b.harmonic_slice(M, "c")
    assert list(b.m[sl]) == [M] * N
    assert len(b.shapes) == (M + 1) * N
    assert b.n_max == M + N


def test_hashable_and_frozen():
    a, b = InflowBasis(2, 3), InflowBasis(2, 3)
    assert a == b and hash(a) == hash(b) and {a: 1}[b] == 1
    with pytest.raises(AttributeError):
        a.max_harmonic = 3  # type: ignore[misc]


def test_invalid():
    with pytest.raises(ValueError):
        InflowBasis(-1, 2)
    with pytest.raises(ValueError):
        InflowBasis(1, 0)
    with pytest.raises(KeyError):
        InflowBasis(1, 2).index(0, 0)
