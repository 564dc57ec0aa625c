"""coaxflow: coupled inflow and blade-flapping dynamics of two rotors on one axis.

Python API: ``load_config(path)``, ``run(config) -> xarray.Dataset``, ``trim(config)`` (``config``
a :class:`Config`, a mapping as read from TOML, or the path of a TOML file); the model, system and
solver objects behind them live in :mod:`coaxflow.models`, :mod:`coaxflow.system` and
:mod:`coaxflow.solvers`.
"""

from coaxflow import _io

if _io.is_command_process():  # the `coaxflow` command: Ctrl-C while loading exits 130 with one line
    _io.quiet_startup_interrupts()

from coaxflow._version import __version__  # noqa: E402
from coaxflow.config import Config, ConfigError, load_config, parse_config  # noqa: E402
from coaxflow.simulation import run, trim  # noqa: E402
from coaxflow.sweep import sweep  # noqa: E402

__all__ = ["__version__", "Config", "ConfigError", "load_config", "parse_config", "run", "sweep", "trim"]
