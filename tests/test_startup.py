"""Start-up cost (issue 25): ``import coaxflow`` and the light commands of the command line load
neither numba, scipy, xarray, pandas nor matplotlib; the public names are still where they were.

Each check runs in a fresh interpreter (a module already imported by the test session would hide
an eager import) and looks at ``sys.modules`` after the work is done.
"""

import json
import subprocess
import sys
import textwrap

import pytest

HEAVY = ("numba", "scipy", "xarray", "pandas", "matplotlib")


def _loaded_after(code: str, heavy: tuple[str, ...] = HEAVY) -> dict:
    """Run ``code`` in a fresh interpreter; the ``heavy`` modules it left in ``sys.modules``."""
    probe = textwrap.dedent(code) + textwrap.dedent(f"""
        import json as _json, sys as _sys
        _sys.__stdout__.write("\\nLOADED " + _json.dumps(sorted(m for m in {heavy!r} if m in _sys.modules)) + "\\n")
    """)
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("LOADED ")][-1]
    return {"loaded": json.loads(line[len("LOADED "):]), "stdout": res.stdout}


def _command(*args: str) -> str:
    return f"""
        import sys
        sys.argv = ["coaxflow", *{list(args)!r}]
        from coaxflow.cli import app
        try:
            app()
        except SystemExit as exc:
            assert exc.code in (0, None), exc.code
    """


def test_import_coaxflow_loads_no_heavy_module():
    assert _loaded_after("import coaxflow")["loaded"] == []


def test_import_of_the_config_loads_no_heavy_module():
    # what `init`, `schema` and every command's option parsing need
    assert _loaded_after("import coaxflow.config, coaxflow.models")["loaded"] == []


@pytest.mark.parametrize("args", [("--help",), ("-h",), ("--version",), ("init", "finite-blade"), ("schema",), ("run", "-h")])
def test_light_commands_load_no_heavy_module(args):
    res = _loaded_after(_command(*args))
    assert res["loaded"] == [], (args, res["loaded"])
    assert res["stdout"].strip()  # and they did print something


@pytest.mark.parametrize("args", [("-h",), ("--version",), ("run", "-h"), ("response", "-h")])
def test_help_loads_not_even_numpy_pydantic_or_rich(args):
    # the models (numpy, pydantic) load with the first configuration; rich rendered the help in
    # 0.55 s of imports; without them `coaxflow -h` took 0.16 s of CPU (0.8 s before). A
    # command's own help loads pydantic through typer itself (its parameter coercion), not ours.
    heavy = ("numpy", "rich", "coaxflow.config", "coaxflow.models") + (("pydantic",) if len(args) == 1 else ())
    res = _loaded_after(_command(*args), heavy=heavy)
    assert res["loaded"] == [], (args, res["loaded"])
    assert res["stdout"].strip()


def test_public_names_are_still_importable_from_the_package():
    res = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import sys
        import coaxflow, coaxflow.config, coaxflow.simulation, coaxflow.sweep.engine, coaxflow.trim
        assert coaxflow.Config is coaxflow.config.Config and coaxflow.load_config is coaxflow.config.load_config
        assert coaxflow.parse_config is coaxflow.config.parse_config and coaxflow.ConfigError is coaxflow.config.ConfigError
        assert coaxflow.run is coaxflow.simulation.run and coaxflow.trim is coaxflow.simulation.trim
        assert coaxflow.sweep is sys.modules["coaxflow.sweep.engine"].sweep  # the function, though the subpackage is imported
        assert coaxflow.trim is coaxflow.simulation.trim  # likewise the module coaxflow.trim
        from coaxflow import Config, run, sweep, trim, __version__
        assert set(coaxflow.__all__) <= set(dir(coaxflow))
        try:
            coaxflow.no_such_name
        except AttributeError as exc:
            assert "no_such_name" in str(exc)
        else:
            raise AssertionError("no AttributeError")
    """)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_the_first_use_loads_what_it_needs():
    """The deferral is not a loss: running a case in the same interpreter loads the solvers' stack."""
    res = _loaded_after("""
        import coaxflow
        coaxflow.run({"model": {"kind": "poc-single"}, "solver": {"dt": 0.1, "t_end": 0.5}})
    """)
    assert {"scipy", "xarray", "numba"} <= set(res["loaded"])
