"""coaxflow: coupled inflow and blade-flapping dynamics of two rotors on one axis.

Python API: ``load_config(path)``, ``run(config) -> xarray.Dataset``, ``trim(config)`` (``config``
a :class:`Config`, a mapping as read from TOML, or the path of a TOML file); the model, system and
solver objects behind them live in :mod:`coaxflow.models`, :mod:`coaxflow.system` and
:mod:`coaxflow.solvers`.

``import coaxflow`` loads only the version and the start-up signal handling: the public names
below are imported on first access (PEP 562 module ``__getattr__``), so the command line's
``--help`` and ``--version`` do not pay for numba, scipy, xarray or pandas.
"""

import sys
import types

from coaxflow import _io

if _io.is_command_process():  # the `coaxflow` command: Ctrl-C while loading exits 130 with one line
    _io.quiet_startup_interrupts()

from coaxflow._version import __version__  # noqa: E402

#: Public name -> the module that defines it (imported on first access).
_LAZY = {
    "Config": "coaxflow.config",
    "ConfigError": "coaxflow.config",
    "load_config": "coaxflow.config",
    "parse_config": "coaxflow.config",
    "run": "coaxflow.simulation",
    "trim": "coaxflow.simulation",
    "sweep": "coaxflow.sweep",
}

__all__ = ["__version__", "Config", "ConfigError", "load_config", "parse_config", "run", "sweep", "trim"]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'coaxflow' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses are plain attribute look-ups
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """The package's module type.  ``coaxflow.trim`` and ``coaxflow.sweep`` are the functions (as
    when they were imported eagerly), although importing the submodules of the same names binds
    those modules on the package: that binding is ignored, and the first access imports the function."""

    def __setattr__(self, name: str, value) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
