"""The configuration error, in a module that imports nothing: the command line catches it without
loading the models (``coaxflow -h`` stays fast); :mod:`coaxflow.config` exports it."""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """Invalid configuration; ``str(err)`` is a single line naming the field and the allowed values.

    Raised by the configuration, the models and the sweep plan alike; :mod:`coaxflow.config`
    exports it.
    """
