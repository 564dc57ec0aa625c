"""Solver benchmarks (issue 5): µs per step, real-time factor and the speed-up of ``fast``.

Run: ``python benchmarks/bench_solvers.py [--quick]``.  The ``march`` and ``convolution`` runs
are kept short (a little past one delay); every figure comes from this one process.
"""

from __future__ import annotations

import argparse

from coaxflow.bench import print_benchmarks, run_benchmarks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short spans (a smoke test, noisy figures)")
    ap.add_argument("--methods", default="fast,march,convolution", help="comma-separated solver methods")
    args = ap.parse_args()
    records = run_benchmarks(methods=tuple(args.methods.split(",")), quick=args.quick, log=print)
    print()
    print_benchmarks(records)


if __name__ == "__main__":
    main()
