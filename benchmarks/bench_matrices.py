"""Benchmark (not a test): time to build the Galerkin and coupling matrices.

Cases: the finite-blade study size of Chapter 5 (Q = 4 blades, M = 16 harmonics) with a
few states per harmonic, and a sweep over 20 rotor spacings (on-disk parts cached).

    /tmp/venv/bin/python benchmarks/bench_matrices.py
"""

from __future__ import annotations

import os
import platform
import time
import warnings

import numpy as np

from coaxflow import coupling as cp
from coaxflow import matrices as mx
from coaxflow.basis import InflowBasis


def _clear():
    mx._build.cache_clear()
    mx._gamma_block.cache_clear()
    mx._damping_block.cache_clear()
    cp.on_disk_integrals.cache_clear()
    cp._off_disk.cache_clear()
    from coaxflow import special

    special._H_fraction.cache_clear()


def timed(f, repeat=3):
    best = np.inf
    for _ in range(repeat):
        _clear()
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def conditioning() -> None:
    """cond(M) and the spectrum of M⁻¹D against the number of states (docs/matrices.md)."""
    print(f"{'M':>3} {'N':>3} {'size':>5} {'cond(M)':>10} {'min Re':>9} {'max Re':>10} {'max|Im|':>8}")
    for M in (0, 4, 16):
        for N in (1, 2, 4, 6, 10, 16, 20, 30):
            g = mx.galerkin(InflowBasis(M, N), warn=False)
            ev = np.linalg.eigvals(np.linalg.solve(g.M, g.D))
            print(f"{M:>3} {N:>3} {g.basis.size:>5} {g.cond_M:>10.2e} {ev.real.min():>9.4f} "
                  f"{ev.real.max():>10.4g} {np.abs(ev.imag).max():>8.1e}")


def main() -> None:
    import sys

    warnings.simplefilter("ignore", mx.IllConditionedBasisWarning)
    if "--conditioning" in sys.argv:
        conditioning()
        return
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    spacings = np.linspace(0.05, 2.0, 20)
    print(f"{'basis':>28} {'size':>5} {'galerkin(0)':>12} {'galerkin(30deg)':>15} "
          f"{'coupling(1 d)':>14} {'sweep 20 d':>11}")
    for M, N in [(0, 10), (16, 2), (16, 4), (16, 6), (16, 10)]:
        b = InflowBasis(M, N)
        t_g0 = timed(lambda: mx.galerkin(b, 0.0))
        t_gs = timed(lambda: mx.galerkin(b, np.radians(30)))
        t_c1 = timed(lambda: cp.coupling(b, 0.2))
        t_sw = timed(lambda: [cp.coupling(b, float(d)) for d in spacings])
        print(f"{f'InflowBasis(M={M}, N={N})':>28} {b.size:>5} {t_g0 * 1e3:>10.1f}ms "
              f"{t_gs * 1e3:>13.1f}ms {t_c1 * 1e3:>12.1f}ms {t_sw * 1e3:>9.1f}ms")


if __name__ == "__main__":
    main()
