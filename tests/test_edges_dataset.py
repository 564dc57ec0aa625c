"""The dataset's Parquet columns carry units and a description (issue 28, item 10), V_L beside V_L_mean."""

import numpy as np
import pandas as pd
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from coaxflow.dataset import COLUMN_DOCS, read_metadata, write_parquet  # noqa: E402


def test_every_documented_column_has_units_and_a_description(tmp_path):
    rows = pd.DataFrame({"r": [0.5, 0.7], "spacing": [1.0, 1.0], "sigma": [0.1, 0.1], "lock_number": [5.0, 5.0],
                         "V_L": [0.01, 0.02], "V_L_mean": [0.011, 0.021], "extra": [1, 2]})
    path = tmp_path / "d.parquet"
    write_parquet(rows, path, {"recipe": "test"})
    schema = pq.read_schema(path)
    for name in ("r", "spacing", "sigma", "lock_number", "V_L", "V_L_mean"):
        meta = schema.field(name).metadata
        assert meta[b"units"].decode() == COLUMN_DOCS[name][0] and meta[b"description"].decode() == COLUMN_DOCS[name][1]
    assert schema.field("extra").metadata is None  # not documented: no invented units
    assert "t_sample" in COLUMN_DOCS["V_L"][1] and "revolution mean" in COLUMN_DOCS["V_L_mean"][1]
    assert read_metadata(path) == {"recipe": "test"}
    back = pd.read_parquet(path)
    assert back.equals(rows) and np.array_equal(back["V_L_mean"], rows["V_L_mean"])
