"""The window quadrature's sums, kept or batched for the plan's set-up cost (issue 25), against
the one-by-one loops they replaced: the same numbers to the bit."""

import itertools

import numpy as np
import pytest
import scipy.linalg

from coaxflow.solvers import _fast_kernel as K
from coaxflow.solvers._fast_moments import STENCILS
from coaxflow.solvers._fast_plan import step_grid
from coaxflow.solvers._fast_window import WindowQuadrature, _interior, _standard_weights


def _quad(delay: float, dt: float, modal: bool) -> WindowQuadrature:
    rng = np.random.default_rng(2)
    nc = 3
    Lam = np.diag([0.3, 0.7, 1.9]) if modal else np.array([[0.5, 0.2, 0.0], [0.1, 0.9, 0.3], [0.0, 0.2, 1.4]])
    return WindowQuadrature.build(Lam, rng.standard_normal((nc, nc)), step_grid(delay, dt, None), delay, modal=modal)


def _node_weight_by_loop(q: WindowQuadrature, m: int, node: int) -> np.ndarray:
    W = np.zeros((q.nc, q.nc))
    first = m - q.N - (0 if q.split else 1)
    for j in range(max(first, node - 4), min(m - 1, node + 3) + 1):
        start, deg = K.load_stencil_general(j, m, q.N, q.e, q.split)
        if deg < 0 or not (start <= node <= start + deg):
            continue
        t = K.stencil_type(start - j, deg)
        W += q.mom_p[t, node - start] if j < m - q.N else q.prop[j - (m - q.N)] @ q.mom_k[t, node - start]
    return W


@pytest.mark.parametrize("delay, dt, modal", [(1.0, 0.1, True), (1.0, 0.1, False), (1.03, 0.1, True), (0.7, 0.05, False)])
def test_kept_node_weights_are_the_loop_sums(delay, dt, modal):
    q = _quad(delay, dt, modal)
    N = q.N
    seen = 0
    for m in range(1, 2 * N + 8):
        for node in range(max(0, m - N - q.e - 2), m + 1):
            got = q.node_weight(m, node)
            assert np.array_equal(got, _node_weight_by_loop(q, m, node)), (m, node)
            seen += 1
    assert len(q._weights_of) < seen / 3  # most nodes shared a kept sum
    w = q.node_weight(N + 3, N + 3)
    w += 1.0  # the caller's copy: the kept sum stays
    assert np.array_equal(q.node_weight(N + 3, N + 3), _node_weight_by_loop(q, N + 3, N + 3))
    # another quadrature (other Λ) keeps its own sums: no weight of the first one leaks into it
    other = _quad(delay, dt, not modal)
    assert np.array_equal(other.node_weight(N + 3, N + 3), _node_weight_by_loop(other, N + 3, N + 3))
    assert not np.array_equal(other.node_weight(N + 3, N + 3), q.node_weight(N + 3, N + 3))


def _standard_weights_by_loop(N, e, frac, prop, mom_k, mom_p, core_k, core_p, modal):
    nc = prop.shape[1]
    weights = np.zeros((N + e + 1, nc, nc))
    wcore = np.zeros((N + e + 1, nc, nc)) if modal else None
    for a in range(N):
        s_w = min(max(a + e - 1, 0), N + e - 3)
        t = K.stencil_type(s_w - (a + e), 3)
        for k in range(4):
            weights[s_w + k] += prop[a] @ mom_k[t, k]
            if wcore is not None:
                wcore[s_w + k] += prop[a] @ core_k[t, k]
    if frac:
        t = K.stencil_type(-1, 3)
        for k in range(4):
            weights[k] += mom_p[t, k]
            if wcore is not None:
                wcore[k] += core_p[t, k]
    return weights, wcore


@pytest.mark.parametrize("N, nc, frac, modal", list(itertools.product((3, 7, 60), (1, 4), (False, True), (False, True))))
def test_batched_standard_weights_are_the_loop_sums(N, nc, frac, modal):
    rng = np.random.default_rng(N + 10 * nc)
    e = 2 if frac else 0
    prop = rng.standard_normal((N + 1, nc, nc))
    mk, mp, ck, cp = (rng.standard_normal((len(STENCILS), 4, nc, nc)) for _ in range(4))
    got = _standard_weights(N, e, frac, prop, mk, mp, ck, cp, modal)
    want = _standard_weights_by_loop(N, e, frac, prop, mk, mp, ck, cp, modal)
    assert np.array_equal(got[0], want[0]) and (got[1] is want[1] is None or np.array_equal(got[1], want[1]))


def _interior_by_loop(W, prop):
    n, best, k = W.shape[0], (0, -1), 0
    scale = max(1e-300, float(np.abs(W).max()))
    while k < n:
        j = k + 1
        while j < n and j - k < prop.shape[0] and np.abs(W[j] - prop[j - k] @ W[k]).max() <= 1e-13 * scale:
            j += 1
        if j - 1 - k > best[1] - best[0]:
            best = (k, j - 1)
        k = j
    return best


def test_batched_interior_is_the_loop_run():
    rng = np.random.default_rng(1)
    for _ in range(200):
        nc, n, P = int(rng.integers(1, 4)), int(rng.integers(1, 60)), int(rng.integers(2, 70))
        L = 0.1 * rng.standard_normal((nc, nc))
        prop = np.stack([scipy.linalg.expm(-L * a) for a in range(P)])
        W = rng.standard_normal((n, nc, nc))
        k = 0
        while k < n:  # runs of propagated weights, some longer than the propagators reach
            length = int(rng.integers(1, 25))
            for j in range(k + 1, min(n, k + length, k + P)):
                W[j] = prop[j - k] @ W[k]
            k += length
        assert _interior(W, prop) == _interior_by_loop(W, prop)
