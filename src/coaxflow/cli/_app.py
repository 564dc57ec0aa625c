"""The ``coaxflow`` command line: the Typer app and the guard shared by every command.

Exit status: 0 on success; 2 with one line naming the offending field for invalid input (no
traceback, no output file written); 1 for an internal error.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import typer

from coaxflow._io import check_writable
from coaxflow.config import ConfigError

app = typer.Typer(
    name="coaxflow",
    help="Coupled inflow and blade-flapping dynamics of coaxial rotors and tandem wind turbines.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


class _InputError(Exception):
    pass


def _guard(fn):
    """Map bad input to exit 2 (one line) and anything unexpected to exit 1 (one line)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _one_line_warnings()
        try:
            return fn(*args, **kwargs)
        except (ConfigError, _InputError) as err:
            typer.echo(f"coaxflow: error: {err}", err=True)
            raise typer.Exit(2) from None
        except typer.Exit:
            raise
        except Exception as err:  # noqa: BLE001 - the contract is exit 1 with a message
            typer.echo(f"coaxflow: internal error: {type(err).__name__}: {err}", err=True)
            raise typer.Exit(1) from None

    return wrapper


def _out(path: Path, option: str = "--out", suffixes: tuple[str, ...] | None = None) -> Path:
    try:
        return check_writable(path, option, suffixes=suffixes)
    except ValueError as err:
        raise _InputError(str(err)) from None


def _one_line_warnings() -> None:
    """Show warnings as one line each on stderr (no source line, no file path)."""

    def show(message, category, filename, lineno, file=None, line=None):
        typer.echo(f"coaxflow: warning: {category.__name__}: {message}", err=True)

    warnings.showwarning = show
