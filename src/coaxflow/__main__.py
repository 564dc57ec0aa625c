"""``python -m coaxflow``: the ``coaxflow`` command line."""

from coaxflow.cli import app

app(prog_name="coaxflow")
