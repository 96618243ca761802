"""JSON of records that hold numpy values (episode and benchmark records)."""

from __future__ import annotations

import numpy as np


def json_default(x):
    """``json.dumps(..., default=json_default)``: arrays and numpy scalars as lists / numbers,
    anything else as its string."""
    if isinstance(x, np.ndarray | np.generic):
        return x.tolist()
    return str(x)
