"""coaxflow: coupled inflow and blade-flapping dynamics of two rotors on one axis.

Python API: ``load_config(path)``, ``run(config) -> xarray.Dataset``, ``trim(config)``; the model,
system and solver objects behind them live in :mod:`coaxflow.models`, :mod:`coaxflow.system` and
:mod:`coaxflow.solvers`.
"""

from coaxflow._version import __version__
from coaxflow.config import Config, ConfigError, load_config, parse_config
from coaxflow.simulation import run, trim
from coaxflow.sweep import sweep

__all__ = ["__version__", "Config", "ConfigError", "load_config", "parse_config", "run", "sweep", "trim"]
