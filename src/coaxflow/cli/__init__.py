"""The ``coaxflow`` command line.

Exit status: 0 on success; 2 with one line naming the offending field for invalid input (no
traceback, no output file written); 1 for an internal error.  Each command group lives in its
own module and registers itself on :data:`app`.
"""

from coaxflow.cli._app import app
from coaxflow.cli import core  # noqa: F401  (registers run, trim, plot, reproduce, bench)
from coaxflow.cli import sweep  # noqa: F401  (registers sweep)
from coaxflow.cli import analysis  # noqa: F401  (registers stability, response, fmu)
from coaxflow.cli import surrogate  # noqa: F401  (registers surrogate train, evaluate, models)
from coaxflow.cli import tools  # noqa: F401  (registers init, schema, export)
from coaxflow.cli import performance  # noqa: F401  (registers performance)

__all__ = ["app"]
