"""Checks that replace two tests of tests/test_cli.py that could not fail (issue 15).

* An unwritable ``--out`` directory is refused before any work: the original assertion was
  skipped when running as root (CI runs as root, and root writes through ``chmod 0500``).  Here,
  as root, the command runs without the capabilities that bypass file permissions
  (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, dropped from the bounding set before exec, as
  ``setpriv --bounding-set`` does), so the permission check is real and the assertion always runs.
* Benchmark speed-ups were checked only for ``> 0``.  Here every reported figure is checked
  against the others (µs per step = seconds/steps, the real-time factor, speed-up = ratio of the
  methods' µs per step), the step counts against the spans, and ``fast`` against ``march`` with a
  margin of 60 below the measured ratio (1319 in one run, POC coaxial with flapping, d̄/dt = 20).
"""

import ctypes
import os
import subprocess
import sys

import pytest

from tests.reference import POC_CONFIG

GOOD = POC_CONFIG

_PR_CAPBSET_DROP, _CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH = 24, 1, 2


def _without_permission_override():
    """preexec_fn for root: drop the capabilities that ignore file modes (None for other users)."""
    if os.geteuid() != 0:
        return None
    libc = ctypes.CDLL(None, use_errno=True)

    def drop():
        for cap in (_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH):
            if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed: cannot test permissions as root here")

    return drop


def test_unwritable_out_directory_is_refused_even_for_root(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(GOOD)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        res = subprocess.run([sys.executable, "-m", "coaxflow.cli", "run", str(cfg), "--out", str(locked / "r.nc")],
                             capture_output=True, text=True, preexec_fn=_without_permission_override())  # fmt: skip
    finally:
        locked.chmod(0o755)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("coaxflow: error: --out:") and "cannot write" in lines[0], res.stderr
    assert "Permission denied" in lines[0]
    assert list(locked.iterdir()) == []  # nothing written, not even the probe


def test_benchmark_records_are_consistent_and_fast_beats_march():
    from coaxflow.bench import OMEGA, BenchCase, run_benchmarks
    from coaxflow.models.poc import Flapping, PocCoaxialRotor

    case = BenchCase(name="poc", build=lambda: PocCoaxialRotor(k=0.8, h=1.3, spacing=1.0, flapping=Flapping(5.0, 1.08)).system(),
                     dt=0.05, t_fast=20.0, t_reference=2.0, pitch=(1.0, 1.5))  # fmt: skip
    recs = {r["method"]: r for r in run_benchmarks([case], repeat=3)}
    assert set(recs) == {"fast", "march", "convolution"}
    assert recs["fast"]["steps"] == 400  # t_fast / dt
    for m in ("march", "convolution"):  # steps between d̄ = 1 and t = 2 (full window), or all 40 (set-up dominated)
        assert recs[m]["steps"] == {"full window": 20, "whole run": 40}[recs[m]["timing"]], recs[m]
    assert recs["march"]["timing"] == "full window"  # march's per-step work dominates its set-up here
    for r in recs.values():
        assert r["window_steps"] == 20 and r["n_states"] == 6 and r["n_costates"] == 1
        assert r["us_per_step"] == pytest.approx(1e6 * r["seconds"] / r["steps"], rel=1e-12)
        assert r["realtime_factor"] == pytest.approx((r["dt"] / OMEGA) / (r["us_per_step"] * 1e-6), rel=1e-12)
    sp = recs["fast"]["speedup"]
    assert set(sp) == {"march", "convolution"}
    for m in sp:
        assert sp[m] == pytest.approx(recs[m]["us_per_step"] / recs["fast"]["us_per_step"], rel=1e-12)
    assert sp["march"] > 20, sp  # measured 1319
