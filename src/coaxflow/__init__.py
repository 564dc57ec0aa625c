"""coaxflow: coupled inflow and blade-flapping dynamics of two rotors on one axis."""

from coaxflow._version import __version__

__all__ = ["__version__"]
