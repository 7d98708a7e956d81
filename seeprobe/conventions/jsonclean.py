"""Strict JSON from result objects (NaN and infinities become ``null``), and reading a
value at a path of keys."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any


def at_path(doc: Any, path: Iterable[str]) -> Any:
    """The value at ``path`` in nested mappings, or None where a key or a mapping is missing.

    Examples
    --------
    >>> at_path({"a": {"b": 1}}, ["a", "b"]), at_path({"a": 1}, ["a", "b"]), at_path(None, ["a"])
    (1, None, None)
    """
    for key in path:
        if not isinstance(doc, dict) or key not in doc:
            return None
        doc = doc[key]
    return doc


def jsonable(obj: Any) -> Any:
    """``obj`` made JSON-safe: ``to_dict()`` results, numpy scalars and arrays to Python,
    tuples to lists, paths to text, NaN/inf to ``None`` (a missing value, not a number).

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"x_mm": np.float64(1.5), "u": float("nan"), "q": (1, np.array([2]))})
    {'x_mm': 1.5, 'u': None, 'q': [1, [2]]}
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "to_dict") and not isinstance(obj, type):
        return jsonable(obj.to_dict())
    if hasattr(obj, "tolist"):  # numpy array or scalar
        return jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
