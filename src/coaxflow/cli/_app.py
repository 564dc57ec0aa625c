"""The ``coaxflow`` command line: the Typer app and the guard shared by every command.

Exit status (every failure is one line on stderr, ``coaxflow: error: …``, and no traceback):

* 0 — success;
* 1 — internal error (a bug: please report the line), or a sweep with failed cases;
* 2 — invalid input: the configuration (naming the field, e.g. ``model.spacing``), a command-line
  option (``--out``, ``--var``, …), a file that is not what it should be, or an output that
  cannot be written (directory missing or read-only, name too long, disk full); nothing is
  written then;
* 3 — the run diverged: the model is unstable (or the method at that step) and the values left
  ±1e12 or became non-finite; the line says when, why and what to change; nothing is written;
* 128 + N — interrupted by signal N: 130 for Ctrl-C (SIGINT), 143 for SIGTERM, 129 for SIGHUP;
  temporaries are removed and an existing output file is kept.

Usage errors (a missing argument, an unknown option) are exit 2 with one line too.
"""

from __future__ import annotations

import functools
import signal
import sys
import warnings
from pathlib import Path

import typer

from coaxflow._io import Interrupted, OutputError, check_writable, restore_startup_interrupts, signals_as_interrupts
from coaxflow._errors import ConfigError

#: Exit status of a diverged run (see the module docstring).
EXIT_DIVERGED = 3

#: The click exceptions Typer uses (Typer may vendor its own copy of click).
_cx = sys.modules[typer.BadParameter.__module__]


class _App(typer.Typer):
    """The Typer app, with usage errors reported as one line (exit 2) instead of a framed box."""

    def __call__(self, *args, **kwargs):
        kwargs.setdefault("prog_name", "coaxflow")
        kwargs["standalone_mode"] = False
        try:
            code = super().__call__(*args, **kwargs)
        except _cx.NoArgsIsHelpError as err:
            err.show()
            sys.exit(err.exit_code)
        except _cx.UsageError as err:
            cmd = err.ctx.command_path if err.ctx is not None else "coaxflow"
            typer.echo(f"coaxflow: error: {_one_line(err.format_message())} (see '{cmd} --help')", err=True)
            sys.exit(2)
        except _cx.ClickException as err:
            typer.echo(f"coaxflow: error: {_one_line(err.format_message())}", err=True)
            sys.exit(err.exit_code)
        except (typer.Abort, KeyboardInterrupt):
            typer.echo("coaxflow: interrupted", err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)


app = _App(
    name="coaxflow",
    help="Coupled inflow and blade-flapping dynamics of coaxial rotors and tandem wind turbines.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help text: rendering it with rich cost 0.55 s of imports per `-h`
    context_settings={"help_option_names": ["-h", "--help"]},
)


def load_config(*args, **kwargs):
    """:func:`coaxflow.config.load_config`, imported on first use (the models load with it)."""
    from coaxflow.config import load_config as load

    return load(*args, **kwargs)


def parse_config(*args, **kwargs):
    """:func:`coaxflow.config.parse_config`, imported on first use."""
    from coaxflow.config import parse_config as parse

    return parse(*args, **kwargs)


def read_toml(*args, **kwargs):
    """:func:`coaxflow.config.read_toml`, imported on first use."""
    from coaxflow.config import read_toml as read

    return read(*args, **kwargs)


class InputError(Exception):
    """Bad command-line input (an option, a file): the command exits 2 with the message."""


def _signal_name(signum: int) -> str:
    name = signal.Signals(signum).name
    return f"{name} (Ctrl-C)" if signum == signal.SIGINT else name


def guard(fn):
    """Map bad input to exit 2, divergence to exit 3, interrupts to 128 + signal and anything
    unexpected to exit 1 — each with one line on stderr."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        restore_startup_interrupts()
        _one_line_warnings()
        try:
            with signals_as_interrupts():
                return fn(*args, **kwargs)
        except (ConfigError, InputError, OutputError) as err:
            typer.echo(f"coaxflow: error: {_one_line(err)}", err=True)
            raise typer.Exit(2) from None
        except FloatingPointError as err:
            typer.echo(f"coaxflow: error: diverged: {_one_line(err)}", err=True)
            raise typer.Exit(EXIT_DIVERGED) from None
        except Interrupted as err:
            typer.echo(f"coaxflow: interrupted by {_signal_name(err.signum)}; no partial output was left", err=True)
            raise typer.Exit(err.exit_code) from None
        except KeyboardInterrupt:
            typer.echo(f"coaxflow: interrupted by {_signal_name(signal.SIGINT)}; no partial output was left", err=True)
            raise typer.Exit(130) from None
        except typer.Exit:
            raise
        except Exception as err:  # noqa: BLE001 - the contract is exit 1 with a message
            typer.echo(f"coaxflow: internal error: {type(err).__name__}: {_one_line(err)}", err=True)
            raise typer.Exit(1) from None

    return wrapper


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def output_path(path: Path, option: str = "--out", suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` checked as a place to write (its directory exists and is writable, the suffix is one of
    ``suffixes``), or :class:`InputError` naming ``option``."""
    try:
        return check_writable(path, option, suffixes=suffixes)
    except ValueError as err:
        raise InputError(str(err)) from None


def _one_line_warnings() -> None:
    """Show warnings as one line each on stderr (no source line, no file path)."""

    def show(message, category, filename, lineno, file=None, line=None):
        typer.echo(f"coaxflow: warning: {category.__name__}: {_one_line(message) if isinstance(message, Exception) else ' '.join(str(message).split())}", err=True)

    warnings.showwarning = show
