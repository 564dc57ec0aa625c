"""The Chapter 7 table: its columns, reading it, and checking a frame before use."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FEATURES", "TARGET", "SurrogateError", "read_table", "check_frame"]

#: Inputs of every surrogate, in this order: r̄, rotor spacing d, solidity σ, Lock number γ (§7.2).
FEATURES = ("r", "spacing", "sigma", "lock_number")
#: What the surrogates predict: the lower-disk velocity V_L (per ΩR).
TARGET = "V_L"


class SurrogateError(ValueError):
    """Bad input to the surrogate layer (a missing column, unknown model, bad split or file)."""


def read_table(path) -> "pd.DataFrame":
    """Read a dataset (parquet, or csv by suffix); raise :class:`SurrogateError` naming the file."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise SurrogateError(f"{path}: no such file")
    try:
        if path.suffix.lower() == ".csv":
            return pd.read_csv(path)
        return pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 - any reader failure means an unreadable file
        raise SurrogateError(f"{path}: cannot read as {'csv' if path.suffix.lower() == '.csv' else 'parquet'} "
                             f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})") from None


def check_frame(frame, columns, *, what: str = "data") -> None:
    """Every column in ``columns`` present, numeric and finite, and at least one row."""
    import pandas as pd

    if not isinstance(frame, pd.DataFrame):
        raise SurrogateError(f"{what}: expected a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise SurrogateError(f"{what}: missing column{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    if len(frame) == 0:
        raise SurrogateError(f"{what}: no rows")
    for c in columns:
        col = frame[c]
        if not pd.api.types.is_numeric_dtype(col) or pd.api.types.is_bool_dtype(col):
            raise SurrogateError(f"{what}: column {c!r} is not numeric")
        if not np.all(np.isfinite(col.to_numpy(dtype=float))):
            raise SurrogateError(f"{what}: column {c!r} has missing or non-finite values")
    if "r" in columns:
        r = frame["r"].to_numpy(dtype=float)
        if np.any((r < 0) | (r > 1)):
            raise SurrogateError(f"{what}: column 'r' must lie in [0, 1]")
