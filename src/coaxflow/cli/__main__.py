"""``python -m coaxflow.cli``."""

from coaxflow.cli import app

app()
