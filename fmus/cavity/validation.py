"""Input checks that raise ModelInputError with a message a person can act on: the
quantity's name, its value and the expected range (see fmus/common/errors.py)."""

from __future__ import annotations

import math

from ..common.errors import ModelInputError


def _show(name: str, x: float, unit: str) -> str:
    return f"{name} = {x:g} {unit}" if unit else f"{name} = {x:g}"


def finite(name: str, value: float, unit: str = "") -> float:
    """Return `value` as a float, or raise if it is not a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{name} = {value!r} is not a number (expected a finite real)") \
            from exc
    if not math.isfinite(x):
        raise ModelInputError(f"{_show(name, x, unit)} is not finite (expected a finite real)")
    return x


def positive(name: str, value: float, unit: str = "") -> float:
    """Return `value` as a float, or raise unless it is finite and > 0."""
    x = finite(name, value, unit)
    if x <= 0.0:
        raise ModelInputError(f"{_show(name, x, unit)} is out of range (expected > 0)")
    return x


def non_negative(name: str, value: float, unit: str = "") -> float:
    """Return `value` as a float, or raise unless it is finite and >= 0."""
    x = finite(name, value, unit)
    if x < 0.0:
        raise ModelInputError(f"{_show(name, x, unit)} is out of range (expected >= 0)")
    return x


def choice(name: str, value: str, options: tuple[str, ...]) -> str:
    """Return `value`, or raise unless it is one of `options`."""
    if value not in options:
        raise ModelInputError(f"{name} = {value!r} is not one of {', '.join(map(repr, options))}")
    return value
