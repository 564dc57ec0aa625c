"""BLAS on one thread for a block of work: the plan, a run, a trim and the analyses multiply and
factor small matrices, for which BLAS threads only cost (docs/performance.md, "BLAS threads").

:func:`one_blas_thread` keeps one :class:`threadpoolctl.ThreadpoolController` while no module has
been imported since it was made.  Making one reads ``/proc/self/maps`` and inspects every loaded
library: 2-6 ms once numba, scipy and xarray are loaded, four times per ``coaxflow.run`` (issue
25); entering the kept one costs about 20 µs.  A new import may load a new BLAS, so it makes the
controller anew.
"""

from __future__ import annotations

import sys

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread"]

_KEPT: dict[str, object] = {"modules": -1, "controller": None}


def _controller() -> ThreadpoolController:
    """The kept controller, made anew when ``sys.modules`` changed size since it was made."""
    n = len(sys.modules)
    if _KEPT["controller"] is None or _KEPT["modules"] != n:
        _KEPT["controller"] = ThreadpoolController()
        _KEPT["modules"] = len(sys.modules)  # making it may import (threadpoolctl's own lazy imports)
    return _KEPT["controller"]


def one_blas_thread():
    """A context in which every loaded BLAS (and OpenMP) pool uses one thread, restored on exit:
    ``threadpoolctl.threadpool_limits(1)`` without inspecting the loaded libraries anew."""
    return _controller().limit(limits=1)
