"""Equality of floating-point results bit for bit: the sign of zero and NaN where NaN."""

from __future__ import annotations

import numpy as np


def assert_bits_equal(ref: object, fast: object, where: str) -> None:
    """Like np.array_equal(..., equal_nan=True), but a zero of the other sign counts as a
    difference too (np.array_equal takes -0.0 == 0.0)."""
    a, b = np.asarray(ref), np.asarray(fast)
    assert a.shape == b.shape and a.dtype == b.dtype, f"shape or type differs {where}"
    if a.dtype.kind != "f":
        assert np.array_equal(a, b), f"differs {where}"
        return
    nan = np.isnan(a)
    assert np.array_equal(nan, np.isnan(b)), f"NaN pattern differs {where}"
    a64, b64 = a[~nan].astype(np.float64), b[~nan].astype(np.float64)
    assert np.array_equal(a64.view(np.uint64), b64.view(np.uint64)), (
        f"values differ {where}: max |diff| {np.max(np.abs(a64 - b64), initial=0.0)}")
