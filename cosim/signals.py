"""Command signals: step, ramp, sine, table and constant inputs computed by the master.

A signal is a function of time only, evaluated at the communication points (vectorised over
numpy arrays, so the master computes a whole block of steps at once). Each kind has a fixed
set of fields; `parse_signal` checks a TOML table and returns the problems it finds instead
of raising, so that the system loader can report every problem of a file at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# kind -> (required fields, optional fields with defaults)
KINDS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "constant": (("value",), {}),
    "step": (("final",), {"initial": 0.0, "time": 0.0}),
    "ramp": (("final", "duration"), {"initial": 0.0, "start": 0.0}),
    "sine": (("amplitude",), {"offset": 0.0, "frequency": None, "omega": None, "phase": 0.0}),
    "table": (("time", "value"), {"interpolation": "linear"}),
}
COMMON_FIELDS = ("kind", "targets", "unit", "description")

# a step or table breakpoint at t = T must switch at the communication point k*h that is T
# up to rounding (0.1 * 3 != 0.3)
_TIME_EPS = 1e-12


def _at_or_after(t: np.ndarray, instant: float) -> np.ndarray:
    return t >= instant - _TIME_EPS * max(1.0, abs(instant))


@dataclass(frozen=True)
class Signal:
    """A command signal and the inputs ("component.variable") it drives."""

    name: str
    kind: str
    params: dict[str, Any]
    targets: tuple[str, ...]
    unit: str | None = None
    description: str = ""
    _table: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False,
                                                          compare=False)

    @property
    def is_constant(self) -> bool:
        return self.kind == "constant"

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        """Values at the times `t` (any shape), as float64."""
        t = np.asarray(t, dtype=float)
        p = self.params
        if self.kind == "constant":
            return np.full(t.shape, float(p["value"]))
        if self.kind == "step":
            return np.where(_at_or_after(t, p["time"]), float(p["final"]), float(p["initial"]))
        if self.kind == "ramp":
            if p["duration"] == 0.0:
                return np.where(_at_or_after(t, p["start"]), float(p["final"]),
                                float(p["initial"]))
            frac = np.clip((t - p["start"]) / p["duration"], 0.0, 1.0)
            return p["initial"] + frac * (p["final"] - p["initial"])
        if self.kind == "sine":
            omega = p["omega"] if p["omega"] is not None else 2.0 * math.pi * p["frequency"]
            return p["offset"] + p["amplitude"] * np.sin(omega * t + p["phase"])
        if self.kind == "table":
            return self._evaluate_table(t)
        raise AssertionError(self.kind)

    def _evaluate_table(self, t: np.ndarray) -> np.ndarray:
        times, values = self._table
        # side="right" puts a time equal to a repeated breakpoint after the jump
        i = np.searchsorted(times, t + _TIME_EPS * np.maximum(1.0, np.abs(t)), side="right")
        out = np.empty(t.shape)
        before, after = i == 0, i == len(times)
        out[before] = values[0]
        out[after] = values[-1]
        mid = ~(before | after)
        j = i[mid]
        if self.params["interpolation"] == "hold":
            out[mid] = values[j - 1]
        else:
            t0, t1 = times[j - 1], times[j]
            frac = np.clip((t[mid] - t0) / (t1 - t0), 0.0, 1.0)
            out[mid] = values[j - 1] + frac * (values[j] - values[j - 1])
        return out

    def value_at(self, t: float) -> float:
        return float(self.evaluate(np.array([t]))[0])


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def parse_signal(name: str, table: Any) -> tuple[Signal | None, list[str]]:
    """Check one `[signals.NAME]` table; returns (signal or None, problems)."""
    if not isinstance(table, dict):
        return None, ["must be a table with a kind and targets"]
    problems: list[str] = []
    kind = table.get("kind")
    if kind not in KINDS:
        hint = f"unknown kind {kind!r}" if kind is not None else "no kind"
        return None, [f"{hint}; the kinds are {', '.join(KINDS)}"]
    required, optional = KINDS[kind]
    for key in table:
        if key not in required and key not in optional and key not in COMMON_FIELDS:
            problems.append(f"unknown field {key!r} for a {kind} signal (fields: "
                            f"{', '.join((*required, *optional, 'targets', 'unit'))})")
    for key in required:
        if key not in table:
            problems.append(f"a {kind} signal needs the field {key!r}")
    params = {**optional, **{k: v for k, v in table.items() if k in required or k in optional}}

    targets_raw = table.get("targets")
    if isinstance(targets_raw, str):
        targets: tuple[str, ...] = (targets_raw,)
    elif (isinstance(targets_raw, list) and targets_raw
          and all(isinstance(x, str) for x in targets_raw)):
        targets = tuple(targets_raw)
    else:
        problems.append("targets must be an input name (\"component.variable\") or a "
                        "non-empty list of them")
        targets = ()
    unit = table.get("unit")
    if unit is not None and not isinstance(unit, str):
        problems.append("unit must be a string")
        unit = None
    description = table.get("description", "")
    if not isinstance(description, str):
        problems.append("description must be a string")
        description = ""

    extra: tuple[np.ndarray, np.ndarray] | None = None
    if kind == "constant":
        value = params.get("value")
        if "value" in table and not (_is_number(value) or isinstance(value, bool)):
            problems.append(f"value must be a finite number or a boolean, got {value!r}")
        elif isinstance(value, bool):
            params["value"] = float(value)
    elif kind == "table":
        problems += _check_table(params)
        if not problems:
            extra = (np.asarray(params["time"], dtype=float),
                     np.asarray(params["value"], dtype=float))
    else:
        numeric = [k for k in (*required, *optional) if k in params and params[k] is not None]
        for key in numeric:
            if key in table and not _is_number(params[key]):
                problems.append(f"{key} must be a finite number, got {params[key]!r}")
        if kind == "ramp" and _is_number(params.get("duration")) and params["duration"] < 0:
            problems.append(f"duration must be >= 0, got {params['duration']!r}")
        if kind == "sine":
            given = [k for k in ("frequency", "omega") if params.get(k) is not None]
            if len(given) != 1:
                problems.append("a sine signal needs exactly one of frequency (Hz) and omega "
                                f"(rad/s), got {' and '.join(given) or 'neither'}")
    if problems:
        return None, problems
    for key in params:
        if _is_number(params[key]):
            params[key] = float(params[key])
    return Signal(name=name, kind=kind, params=params, targets=targets, unit=unit,
                  description=description, _table=extra), []


def _check_table(params: dict[str, Any]) -> list[str]:
    problems = []
    times, values = params.get("time"), params.get("value")
    if not (isinstance(times, list) and times and all(_is_number(x) for x in times)):
        problems.append("time must be a non-empty list of finite numbers")
    if not (isinstance(values, list) and values and all(_is_number(x) for x in values)):
        problems.append("value must be a non-empty list of finite numbers")
    if problems:
        return problems
    if len(times) != len(values):
        problems.append(f"time and value must have the same length, got {len(times)} and "
                        f"{len(values)}")
    if any(b < a for a, b in zip(times, times[1:], strict=False)):
        problems.append("time must be non-decreasing")
    if params["interpolation"] not in ("linear", "hold"):
        problems.append(f"interpolation must be \"linear\" or \"hold\", got "
                        f"{params['interpolation']!r}")
    return problems
