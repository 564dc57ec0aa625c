"""One SIGTERM rule (issue 28, items 5 and 14): exit 143 and one line, and `reproduce` leaves none
of the figures it wrote (its message says "no partial output was left"); a sweep keeps its
finished cases for --resume and says so."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _start(*args):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "coaxflow.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _term_when(proc, ready, timeout=600.0):
    """SIGTERM ``proc`` once ``ready()`` holds; return (exit status, stderr)."""
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "never became ready"
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def test_reproduce_on_sigterm_exits_143_and_leaves_no_figure(tmp_path):
    out = tmp_path / "figs"
    out.mkdir()
    (out / "keep.txt").write_text("the user's file")
    proc = _start("reproduce", "chapter3", "--quick", "--out", out, "--no-progress")
    code, err = _term_when(proc, lambda: len(list(out.glob("*.png"))) >= 2)
    assert code == 143, err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1] == "coaxflow: interrupted by SIGTERM; no partial output was left", lines
    assert "Traceback" not in err


def test_sweep_on_sigterm_exits_143_keeping_its_finished_cases(tmp_path):
    text = (EXAMPLES / "sweep_spacing.toml").read_text()
    text = text.replace('"trim.C_T" = [0.005, 0.01]', '"trim.C_T" = [0.004, 0.005, 0.006, 0.007, 0.008, 0.009, 0.01]')
    assert "0.009" in text
    cfg = tmp_path / "sw.toml"
    cfg.write_text(text)
    out = tmp_path / "sw.nc"
    parts = tmp_path / "sw.nc.parts"
    proc = _start("sweep", cfg, "--out", out, "--workers", "2")  # worker processes, stopped mid-case
    code, err = _term_when(proc, lambda: parts.is_dir() and len(list(parts.iterdir())) >= 2)
    assert code == 143, err
    assert not out.exists() and parts.is_dir()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1].startswith("coaxflow: interrupted by SIGTERM; finished cases are kept in"), lines
    assert "Traceback" not in err and "leaked semaphore" not in err and "resource_tracker" not in err, err


def test_an_aborted_pool_does_not_wait_for_a_result_cut_off_mid_write():
    """A worker ended while writing its result leaves a partial message: the executor's manager
    thread, and with it the interpreter's exit, must not wait for the rest (a CI run hung 300 s)."""
    import struct

    from coaxflow.sweep.backends import Processes

    pool = Processes(1)
    pool._pool.submit(time.sleep, 0.05).result(timeout=120)  # the worker and the manager thread run
    manager = pool._pool._executor_manager_thread
    writer = pool._pool._result_queue._writer
    os.write(writer.fileno(), struct.pack("!i", 64))  # a result's header; its 64 bytes never come
    time.sleep(0.5)  # the manager is now in recv(), waiting for them
    try:
        pool.close(abort=True)
        manager.join(20)
        assert not manager.is_alive(), "the manager thread still waits for the cut-off result"
    finally:
        writer.close()  # never leave this process waiting at exit, whatever the outcome


def test_workers_beyond_the_cores_are_capped_saying_so(capsys):
    import pytest

    from coaxflow.cli._app import InputError
    from coaxflow.cli.sweep import cap_workers
    from coaxflow.sweep.backends import default_workers

    cores = default_workers()
    assert cap_workers(None) is None and cap_workers(1) == 1
    assert cap_workers(10_000) == cores
    assert capsys.readouterr().err == f"coaxflow: note: --workers 10000 is more than the {cores} cores here; using {cores}\n"
    with pytest.raises(InputError, match="--workers: must be at least 1"):
        cap_workers(0)


def test_progress_prints_plain_computing_lines_between_figures(capsys):
    """`reproduce` off a terminal: a line every HEARTBEAT seconds without a figure (item 6)."""
    from types import SimpleNamespace

    from coaxflow.cli.core import _Progress

    p = _Progress("chapter6", 3, False, heartbeat=0.2)
    time.sleep(0.7)
    p(SimpleNamespace(path=Path("fig6_1.png")))
    time.sleep(0.1)
    p.close()
    lines = capsys.readouterr().err.splitlines()
    computing = [ln for ln in lines if "computing" in ln]
    assert 2 <= len(computing) <= 4 and computing[0].startswith("chapter6: computing before figure 1 (")
    assert lines[-1].startswith("chapter6: figure 1/3 fig6_1.png")
    assert _Progress.HEARTBEAT == 30.0
