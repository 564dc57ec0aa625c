"""Every path the program writes stays where the user pointed it (issue 29, docs/security.md).

Three classes of trouble, each for every command that writes:

* a symbolic link where coaxflow creates or reuses a directory (a sweep's or dataset's
  ``OUT.parts``, a study folder, the kernel cache) is refused, exit 2 with one line naming the
  path, and nothing is written through it; a link found at an output *file* is replaced, never
  written through (results, tables, figures, FMU archives, surrogate files, study summaries);
* a name derived from input never becomes a path component unsanitised (no separator, no ``..``,
  bounded length);
* a kernel-cache entry that is not a regular file owned by this user is not loaded but rebuilt.

The command-line checks run in a child process; as root (which ignores file modes) the child
first drops the capabilities that bypass them (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH,
CAP_FOWNER) from its bounding set, as ``setpriv --bounding-set`` does, so it runs with the rights
of an ordinary user of those files.
"""

import ctypes
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coaxflow import paths
from coaxflow.paths import UnsafePathError
from tests.reference import POC_CONFIG

GOOD = POC_CONFIG

SWEEP = GOOD + """
[sweep]
"model.k" = [0.5, 0.8]
"""

_PR_CAPBSET_DROP = 24
_CAPS = (1, 2, 3)  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER


def _unprivileged():
    """preexec_fn: as root, drop the capabilities that ignore file modes and owners."""
    if os.geteuid() != 0:
        return None
    libc = ctypes.CDLL(None, use_errno=True)

    def drop():
        for cap in _CAPS:
            if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")

    return drop


def _cli(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})}, preexec_fn=_unprivileged())  # fmt: skip


def _python(code: str, env=None):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, preexec_fn=_unprivileged())  # fmt: skip


def _refused(res, path) -> None:
    """Exit 2, one line on stderr naming ``path`` as a symbolic link."""
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("coaxflow: error:"), res.stderr
    assert repr(str(path)) in lines[0] and "symbolic link" in lines[0], res.stderr


def _elsewhere(tmp_path) -> Path:
    """A directory the link points at; the tests check that nothing lands there."""
    target = tmp_path / "elsewhere"
    target.mkdir()
    return target


# ----------------------------------------------------------------------------------------- names


@pytest.mark.parametrize("text", ["../../etc/passwd", "/abs/path", "../x", ".hidden", "a/../b", "C:\\x\\..\\y", "x\0y", "-rf"])
def test_a_name_from_input_is_one_harmless_component(text):
    name = paths.safe_name(text, "sweep key")
    assert "/" not in name and "\\" not in name and "\0" not in name
    assert not name.startswith((".", "-")) and name not in ("", ".", "..")
    assert Path(name).name == name and not Path(name).is_absolute()


def test_a_long_name_is_bounded_and_stays_distinct():
    a, b = paths.safe_name("x" * 300 + "a", "study name"), paths.safe_name("x" * 300 + "b", "study name")
    assert len(a.encode()) <= paths.NAME_LIMIT and len(b.encode()) <= paths.NAME_LIMIT and a != b
    assert paths.safe_name("V_L", "--var") == "V_L"  # an ordinary name is kept


@pytest.mark.parametrize("text", ["", "..", "/", "...///"])
def test_a_name_with_nothing_usable_is_refused_naming_the_field(text):
    with pytest.raises(UnsafePathError, match="^model name: .* gives no usable file name"):
        paths.safe_name(text, "model name")


def test_fmu_model_name_from_input_is_sanitised(tmp_path):
    pytest.importorskip("pythonfmu")
    from coaxflow.config import parse_config
    from coaxflow.fmu import _model_name

    assert _model_name("../../evil") == "______evil"
    assert _model_name("x" * 500) == "x" * paths.NAME_LIMIT
    name = _model_name("a\nimport os  # injected")
    assert name.isidentifier()
    import tomllib

    from coaxflow.fmu import build_fmu

    cwd = tmp_path / "work"
    cwd.mkdir()
    out = cwd / "rotor.fmu"
    old = os.getcwd()
    os.chdir(cwd)
    try:
        build_fmu(parse_config(tomllib.loads(GOOD)), out, name="../../evil")
    finally:
        os.chdir(old)
    import zipfile

    with zipfile.ZipFile(out) as z:
        members = z.namelist()
        xml = z.read("modelDescription.xml").decode()
    assert 'modelName="______evil"' in xml and not any(".." in m for m in members)
    assert sorted(p.name for p in cwd.iterdir()) == ["rotor.fmu"] and not (tmp_path / "evil.fmu").exists()


@pytest.mark.parametrize("args", [
    ("reproduce", "../../escape", "--out", "figs"),
    ("dataset", "../../escape", "--out", "d.parquet"),
    ("sweep", "bad.toml", "--out", "s.nc"),
])  # fmt: skip
def test_names_from_the_command_line_never_reach_the_file_system(tmp_path, args):
    """A study or recipe name with separators is refused by name; a sweep value with ``..`` fails
    validation (case files are named by their index only); nothing is written anywhere."""
    (tmp_path / "bad.toml").write_text(SWEEP.replace('"model.k" = [0.5, 0.8]', '"solver.method" = ["../../escape", "fast"]'))
    before = sorted(p.name for p in tmp_path.iterdir())
    res = _cli(*args, cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert not (tmp_path.parent / "escape").exists() and not (tmp_path.parent.parent / "escape").exists()


def test_plot_default_name_keeps_an_ordinary_variable(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(GOOD)
    assert _cli("run", cfg, "--out", tmp_path / "r.nc").returncode == 0
    res = _cli("plot", tmp_path / "r.nc", "--var", "V_L", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "r_V_L.png").is_file()


# ----------------------------------------------------------------------------------------- symbolic links: directories


def test_owned_directory_refuses_a_link_and_a_file_and_creates_the_rest(tmp_path):
    target = _elsewhere(tmp_path)
    (tmp_path / "link").symlink_to(target, target_is_directory=True)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "file").write_text("")
    for name in ("link", "dangling"):
        with pytest.raises(UnsafePathError, match=f"^study folder: '{tmp_path / name}' is a symbolic link"):
            paths.owned_directory(tmp_path / name, "study folder")
    with pytest.raises(UnsafePathError, match="exists and is not a directory"):
        paths.owned_directory(tmp_path / "file", "study folder")
    made = paths.owned_directory(tmp_path / "new" / "deeper", "study folder")
    assert made.is_dir() and not made.is_symlink()
    assert list(target.iterdir()) == [] and not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("command", ["sweep", "sweep --resume", "dataset"])
def test_sweep_and_dataset_refuse_a_linked_checkpoint_directory(tmp_path, command):
    if command == "dataset":
        pytest.importorskip("pyarrow")
        out, args = tmp_path / "d.parquet", ["dataset", "chapter7", "--quick", "--workers", "1"]
    else:
        (tmp_path / "s.toml").write_text(SWEEP)
        out, args = tmp_path / "s.nc", ["sweep", tmp_path / "s.toml", "--workers", "1", *command.split()[1:]]
    target = _elsewhere(tmp_path)
    parts = out.with_name(out.name + ".parts")
    parts.symlink_to(target, target_is_directory=True)
    res = _cli(*args, "--out", out)
    _refused(res, parts)
    assert list(target.iterdir()) == [] and not out.exists() and parts.is_symlink()


def test_a_linked_case_file_is_not_read_but_replaced(tmp_path):
    """Resuming, a case file that is a symbolic link is run again and replaced by a regular file;
    the file it pointed at is unchanged."""
    (tmp_path / "s.toml").write_text(SWEEP)
    out = tmp_path / "s.nc"
    parts = out.with_name(out.name + ".parts")
    from coaxflow.sweep import load_sweep, plan_sweep
    from coaxflow.sweep.checkpoint import case_path, prepare_checkpoint

    plan = plan_sweep(*load_sweep(tmp_path / "s.toml"))
    prepare_checkpoint(parts, plan)
    victim = tmp_path / "victim.npz"
    victim.write_bytes(b"keep me")
    case_path(parts, 0).symlink_to(victim)
    res = _cli("sweep", tmp_path / "s.toml", "--workers", "1", "--resume", "--out", out)
    assert res.returncode == 0, res.stderr
    assert victim.read_bytes() == b"keep me" and out.is_file() and not parts.exists()


def test_reproduce_refuses_a_linked_study_folder(tmp_path):
    target = _elsewhere(tmp_path)
    figs = tmp_path / "figs"
    figs.symlink_to(target, target_is_directory=True)
    _refused(_cli("reproduce", "chapter3", "--out", figs), figs)
    assert list(target.iterdir()) == []


@pytest.mark.parametrize("study", ["reproduce_chapter3", "reproduce_chapter4", "reproduce_chapter5", "reproduce_chapter6",
                                   "reproduce_chapter7", "chapter7_study", "reproduce_forward_flight", "reproduce_harrington"])
def test_every_study_refuses_a_linked_folder_before_any_work(tmp_path, study):
    import coaxflow.studies as studies

    target = _elsewhere(tmp_path)
    figs = tmp_path / "figs"
    figs.symlink_to(target, target_is_directory=True)
    with pytest.raises(UnsafePathError, match="is a symbolic link"):
        getattr(studies, study)(figs)
    assert list(target.iterdir()) == []


def test_kernel_cache_that_is_a_link_is_refused(tmp_path):
    target = _elsewhere(tmp_path)
    cache = tmp_path / "kernels"
    cache.symlink_to(target, target_is_directory=True)
    code = ("from coaxflow.models.poc import PocSingleRotor; from coaxflow.stepper import Stepper\n"
            "from coaxflow._io import OutputError\n"
            "try:\n    Stepper(PocSingleRotor().system(), dt=0.05, kernel='specialised')\n"
            "except OutputError as err:\n    print(err)\n    raise SystemExit(2)\n")  # fmt: skip
    res = _python(code, env={"COAXFLOW_KERNEL_CACHE": str(cache)})
    assert res.returncode == 2, res.stderr
    assert f"kernel cache: '{cache}' is a symbolic link" in res.stdout
    assert list(target.iterdir()) == []


# ----------------------------------------------------------------------------------------- symbolic links: files


def test_atomic_write_replaces_a_link_and_keeps_an_existing_mode(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    link = tmp_path / "out.txt"
    link.symlink_to(victim)
    paths.write_text_atomic(link, "new")
    assert victim.read_text() == "keep me" and not link.is_symlink() and link.read_text() == "new"
    assert stat.S_IMODE(link.stat().st_mode) == 0o666 & ~_umask()  # a link lends no mode
    link.chmod(0o640)
    paths.write_text_atomic(link, "again")
    assert stat.S_IMODE(link.stat().st_mode) == 0o640 and link.read_text() == "again"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt", "victim"]  # no temporary left


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("command", ["run", "export", "plot", "sweep"])
def test_a_link_at_an_output_file_is_replaced_not_written_through(tmp_path, command):
    cfg = tmp_path / "c.toml"
    cfg.write_text(GOOD)
    (tmp_path / "s.toml").write_text(SWEEP)
    if command != "run":
        assert _cli("run", cfg, "--out", tmp_path / "r.nc").returncode == 0
    victim = tmp_path / "victim"
    victim.write_bytes(b"keep me")
    suffix = {"run": ".nc", "export": ".csv", "plot": ".png", "sweep": ".nc"}[command]
    out = tmp_path / f"out{suffix}"
    out.symlink_to(victim)
    args = {"run": ["run", cfg], "export": ["export", tmp_path / "r.nc", "--format", "csv"],
            "plot": ["plot", tmp_path / "r.nc", "--var", "V_L"], "sweep": ["sweep", tmp_path / "s.toml", "--workers", "1"]}[command]
    res = _cli(*args, "--out", out)
    assert res.returncode == 0, res.stderr
    assert victim.read_bytes() == b"keep me" and out.is_file() and not out.is_symlink()


def test_a_study_summary_that_is_a_link_is_replaced(tmp_path):
    from coaxflow.studies import reproduce_chapter3

    figs = tmp_path / "figs"
    figs.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    (figs / "chapter3_summary.json").symlink_to(victim)
    (figs / "fig3_02_costate_zero_terminal.png").symlink_to(victim)
    reproduce_chapter3(figs, quick=True)
    assert victim.read_text() == "keep me"
    assert not (figs / "chapter3_summary.json").is_symlink() and not (figs / "fig3_02_costate_zero_terminal.png").is_symlink()


# ----------------------------------------------------------------------------------------- the kernel cache


def _header_and_key():
    """Some header (the generated source is only written and compared here, never compiled)."""
    from coaxflow.solvers import _fast_layout as L
    from coaxflow.solvers import _fast_specialise as spec

    return spec, np.arange(L.I_VBASE, dtype=np.int64), "test_issue29"


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache" / "kernels"
    monkeypatch.setenv("COAXFLOW_KERNEL_CACHE", str(folder))
    return folder


def test_kernel_cache_is_created_private(cache):
    spec, header, key = _header_and_key()
    path = spec.module_file(header, key)
    assert path.parent == cache and stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert paths.trusted_entry(path) and path.read_text() == spec._source(header)
    before = path.stat().st_mtime_ns
    assert spec.module_file(header, key) == path and path.stat().st_mtime_ns == before  # a trusted entry is reused


def test_a_linked_cache_entry_is_rebuilt_not_loaded(cache, tmp_path):
    spec, header, key = _header_and_key()
    cache.mkdir(parents=True, mode=0o700)
    evil = tmp_path / "evil.py"
    evil.write_text("raise SystemExit('loaded a foreign kernel')\n")
    (cache / f"fastk_{key}.py").symlink_to(evil)
    path = spec.module_file(header, key)
    assert not path.is_symlink() and path.read_text() == spec._source(header)
    assert evil.read_text().startswith("raise SystemExit")


@pytest.mark.skipif(os.geteuid() != 0, reason="planting a file of another user needs chown (root)")
def test_a_cache_entry_of_another_user_is_rebuilt_not_loaded(cache):
    spec, header, key = _header_and_key()
    cache.mkdir(parents=True, mode=0o700)
    entry = cache / f"fastk_{key}.py"
    entry.write_text("raise SystemExit('loaded a foreign kernel')\n")
    os.chown(entry, 65534, 65534)
    assert not paths.trusted_entry(entry)
    code = ("import numpy as np; from coaxflow.solvers import _fast_specialise as spec\n"
            f"h = np.array({header.tolist()}, dtype=np.int64)\n"
            f"p = spec.module_file(h, {key!r}); print(p.stat().st_uid, p.read_text() == spec._source(h))\n")  # fmt: skip
    res = _python(code)  # as an ordinary user of these files (the capabilities dropped)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(os.geteuid()), "True"]


def test_a_foreign_bytecode_folder_in_the_cache_is_removed(cache, tmp_path):
    target = _elsewhere(tmp_path)
    cache.mkdir(parents=True, mode=0o700)
    (cache / "__pycache__").symlink_to(target, target_is_directory=True)
    assert paths.cache_directory(cache, "kernel cache") == cache
    assert not os.path.lexists(cache / "__pycache__") and target.is_dir()
    (cache / "__pycache__").mkdir(mode=0o777)
    (cache / "__pycache__").chmod(0o777)  # world-writable: anyone could have planted bytecode
    assert paths.cache_directory(cache, "kernel cache") == cache and not (cache / "__pycache__").exists()


def test_an_unwritable_cache_falls_back_to_a_private_directory(cache):
    cache.mkdir(parents=True, mode=0o500)
    try:
        code = "from coaxflow.paths import cache_directory; import os, sys; p = cache_directory(sys.argv[1], 'kernel cache'); st = os.lstat(p); print(p, oct(st.st_mode & 0o777), st.st_uid == os.geteuid())"
        res = subprocess.run([sys.executable, "-c", code, str(cache)], capture_output=True, text=True, preexec_fn=_unprivileged())
    finally:
        cache.chmod(0o700)
    assert res.returncode == 0, res.stderr
    where, mode, mine = res.stdout.split()
    assert Path(where) != cache and mode == "0o700" and mine == "True"


# ----------------------------------------------------------------------------------------- temporaries


def test_private_directory_is_0700_and_removed(tmp_path):
    with paths.private_directory() as d:
        assert stat.S_IMODE(d.stat().st_mode) == 0o700 and d.stat().st_uid == os.geteuid()
    assert not d.exists()


def test_sibling_temporary_is_exclusive_and_unpredictable(tmp_path):
    target = tmp_path / "r.nc"
    names = set()
    for _ in range(5):
        fd, name = paths.sibling_temporary(target)
        os.close(fd)
        assert stat.S_IMODE(os.lstat(name).st_mode) == 0o600 and Path(name).parent == tmp_path
        names.add(Path(name).name)
    assert len(names) == 5 and all(n.startswith(".r.nc.") and n.endswith(".nc") for n in names)


def test_checkpoint_cases_keep_index_names(tmp_path):
    """Case files are named by the case's index only, whatever the sweep's keys and values."""
    from coaxflow.sweep.checkpoint import case_path

    assert case_path(tmp_path, 7).name == "case-000007.npz"
    assert np.all([case_path(tmp_path, k).parent == tmp_path for k in (0, 10**7)])
