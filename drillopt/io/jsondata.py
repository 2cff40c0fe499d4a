"""Results as JSON: plain numbers and lists, no NaN or infinity (JSON has neither)."""

from __future__ import annotations

import math

__all__ = ["finite_or_none", "json_clean"]


def finite_or_none(value: object) -> object:
    """``value``, or None for a non-finite float (JSON has no NaN or infinity)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_clean(obj: object) -> object:
    """``obj`` with NumPy arrays and scalars as lists and numbers, non-finite floats as None
    (for ``json.dumps(..., allow_nan=False)``)."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "tolist"):
        return json_clean(obj.tolist())
    return obj
