"""Output files and interrupts (issue 13, item 3): a failed or interrupted write leaves no temporary
and keeps the old file; every interrupt becomes Interrupted(signum) (exit 128 + signum)."""

import errno
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr

from coaxflow import _io
from coaxflow._io import Interrupted, OutputError, check_writable, deferred_signals, signals_as_interrupts, write_bytes_atomic, write_netcdf


def _ds():
    return xr.Dataset({"a": ("t", np.arange(1000.0))}, attrs={"flag": "true"})


def _only(tmp_path, *names):
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)  # no temporary left behind


def test_write_netcdf_round_trips_and_replaces_atomically(tmp_path):
    out = tmp_path / "r.nc"
    out.write_bytes(b"old")
    write_netcdf(_ds(), out)
    back = xr.load_dataset(out, engine="h5netcdf")
    assert back.a.values[-1] == 999.0 and back.attrs["flag"] == "true"
    _only(tmp_path, "r.nc")


def test_a_full_disk_is_one_clean_error_that_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "r.nc"
    out.write_bytes(b"old")
    calls = []

    def full(fd, data):
        calls.append(len(data))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_io.os, "write", full)
    with pytest.raises(OutputError, match=r"No space left on device; the file needs .*nothing was written"):
        write_netcdf(_ds(), out)
    monkeypatch.undo()
    assert calls and out.read_bytes() == b"old"
    _only(tmp_path, "r.nc")


def test_a_write_beyond_the_file_size_limit_fails_cleanly_in_a_real_process(tmp_path):
    """The kernel refuses the write (RLIMIT_FSIZE, EFBIG: what a full disk does, ENOSPC, without
    needing one); before, HDF5 crashed the interpreter at exit after such a failure."""
    code = textwrap.dedent(f"""
        import resource, signal, sys
        import numpy as np, xarray as xr
        from coaxflow._io import write_netcdf, OutputError
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        try:
            write_netcdf(xr.Dataset({{"a": ("t", np.arange(100000.0))}}), {str(tmp_path / "r.nc")!r})
        except OutputError as err:
            print(err)
            sys.exit(2)
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert "File too large" in res.stdout and "nothing was written" in res.stdout
    assert not list(tmp_path.iterdir())


def test_an_interrupt_during_the_write_is_deferred_then_raised_before_the_file_moves(tmp_path, monkeypatch):
    out = tmp_path / "r.nc"
    out.write_bytes(b"old")
    real = _io.netcdf_bytes

    def serialize_then_get_a_signal(ds):
        data = real(ds)
        os.kill(os.getpid(), signal.SIGTERM)  # lands inside the HDF5 serialization's window
        return data

    monkeypatch.setattr(_io, "netcdf_bytes", serialize_then_get_a_signal)
    with pytest.raises(Interrupted) as err:
        write_netcdf(_ds(), out)
    assert err.value.signum == signal.SIGTERM and err.value.exit_code == 143
    assert out.read_bytes() == b"old"
    _only(tmp_path, "r.nc")
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored


def test_deferred_signals_hold_every_interrupt_until_the_block_ends():
    seen = []
    with pytest.raises(Interrupted) as err:
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGHUP)
            os.kill(os.getpid(), signal.SIGINT)
            seen.append("still running")
    assert seen == ["still running"] and err.value.signum == signal.SIGHUP  # the first one wins


def test_sigterm_and_sighup_raise_interrupted_so_clean_up_runs():
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        with pytest.raises(KeyboardInterrupt) as err:  # Interrupted is a KeyboardInterrupt
            with signals_as_interrupts():
                os.kill(os.getpid(), sig)
                for _ in range(1000):  # the handler runs between bytecodes
                    pass
        assert isinstance(err.value, Interrupted) and err.value.exit_code == 128 + sig


def test_chunked_writes_stop_between_chunks_on_a_deferred_interrupt(tmp_path, monkeypatch):
    monkeypatch.setattr(_io, "CHUNK_BYTES", 1000)
    out = tmp_path / "big.bin"
    written = []
    real_write = os.write

    def write(fd, data):
        written.append(len(data))
        if len(written) == 2:
            os.kill(os.getpid(), signal.SIGINT)
        return real_write(fd, data)

    monkeypatch.setattr(_io.os, "write", write)
    with pytest.raises(Interrupted):
        with deferred_signals() as flag:
            write_bytes_atomic(out, b"x" * 10_000, flag=flag)
    assert len(written) == 2  # stopped after the chunk in which the signal came
    _only(tmp_path)


def test_output_names_too_long_for_the_file_system_are_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match=r"--out: file name 'aaaa.*' is too long \(303 bytes; at most 242 here\)"):
        check_writable(tmp_path / ("a" * 300 + ".nc"), "--out", suffixes=(".nc",))
    assert check_writable(tmp_path / ("a" * 200 + ".nc"), "--out", suffixes=(".nc",))
    with pytest.raises(ValueError, match="not enough free space"):
        _io.check_free_space(tmp_path / "r.nc", 1e18, "--out")
    _only(tmp_path)


def test_an_output_directory_is_probed_before_any_work(tmp_path):
    assert _io.check_directory(tmp_path / "new" / "figs", "--out").is_dir()
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="exists and is not a directory"):
        _io.check_directory(tmp_path / "file", "--out")
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(ValueError, match="--out: cannot write in"):
            _io.check_directory(locked, "--out")
