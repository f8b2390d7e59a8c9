"""Flight-mechanics tools on the in-process models: trim (straight and level, or a steady
level turn) and linearisation, as the `supercav trim` and `supercav linearize` commands use
them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from fmus.cavity.params import CavityParams
from fmus.vehicle.linearize import LinearModel, linearize
from fmus.vehicle.params import VehicleParams
from fmus.vehicle.trim import TrimCondition, TrimPoint, solve_trim, trim_schedule

from .files import atomic_write


def _parse_value(text: str, current: Any) -> Any:
    if isinstance(current, bool):
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{text!r} is not a boolean")
    if isinstance(current, (int, float)) and not isinstance(current, bool):
        return type(current)(float(text)) if isinstance(current, int) else float(text)
    if isinstance(current, tuple):
        return tuple(float(v) for v in text.split(","))
    return text


def model_params(overrides: list[str] | None = None,
                 ) -> tuple[VehicleParams, CavityParams]:
    """VehicleParams and CavityParams with `model.field=value` overrides applied (model:
    vehicle or cavity; tuples as comma-separated numbers)."""
    fields: dict[str, dict[str, Any]] = {"vehicle": {}, "cavity": {}}
    defaults = {"vehicle": VehicleParams(), "cavity": CavityParams()}
    for item in overrides or []:
        key, sep, text = item.partition("=")
        model, dot, name = key.strip().partition(".")
        if not sep or not dot or model not in fields:
            raise ValueError(f"--set {item!r}: expected vehicle.FIELD=VALUE or "
                             f"cavity.FIELD=VALUE")
        base = defaults[model]
        known = {f.name for f in dataclasses.fields(base)}
        if name not in known:
            raise ValueError(f"--set {item!r}: {model} has no parameter {name!r} (known: "
                             f"{', '.join(sorted(known))})")
        try:
            fields[model][name] = _parse_value(text.strip(), getattr(base, name))
        except ValueError as exc:
            raise ValueError(f"--set {item!r}: {exc}") from exc
    vehicle = dataclasses.replace(defaults["vehicle"], **fields["vehicle"])
    cavity_fields = {"station_s": tuple(vehicle.station_s),
                     "body_length": vehicle.body_length, **fields["cavity"]}
    return vehicle, dataclasses.replace(defaults["cavity"], **cavity_fields)


def trim(speed: float, depth: float, cavity_length: float | None = None,
         sigma_c: float | None = None, overrides: list[str] | None = None,
         turn_rate: float | None = None, lateral_acceleration: float | None = None,
         ) -> TrimPoint:
    """The trim for the condition (cavity by length, default 1.8 m, or by sigma_c): straight
    and level, or a steady level turn given by its rate (rad/s) or its centripetal
    acceleration (m/s^2), positive to port."""
    if cavity_length is None and sigma_c is None:
        cavity_length = 1.8
    if turn_rate is not None and lateral_acceleration is not None:
        raise ValueError("give the turn by its rate or by its lateral acceleration, not both")
    rate = (lateral_acceleration / speed if lateral_acceleration is not None
            else turn_rate if turn_rate is not None else 0.0)
    vehicle, cavity = model_params(overrides)
    return solve_trim(TrimCondition(speed, depth, cavity_length, sigma_c, turn_rate=rate),
                      vehicle, cavity)


def write_schedule(path: Path, overrides: list[str] | None = None) -> Path:
    """The default trim schedule (fmus.vehicle.trim.trim_schedule) as JSON, with the
    command that made it."""
    vehicle, cavity = model_params(overrides)
    table = trim_schedule(vehicle=vehicle, cavity=cavity)
    table["made_by"] = " ".join(["supercav trim --schedule FILE",
                                 *(f"--set {o}" for o in overrides or [])])
    text = json.dumps(table, indent=1) + "\n"
    return atomic_write(path, lambda f: f.write(text))


def write_linear_model(model: LinearModel, path: Path) -> Path:
    """The matrices and their labels as one .npz, written atomically."""
    return atomic_write(path, lambda f: np.savez(f, **model.arrays()), binary=True)


def linear_model_json(model: LinearModel) -> str:
    return json.dumps({
        "trim": model.trim.to_dict(), "cavity": model.cavity,
        "A": model.a.tolist(), "B": model.b.tolist(), "C": model.c.tolist(),
        "D": model.d.tolist(), "modes": model.modes(),
    }, indent=2)


__all__ = ["linearize", "linear_model_json", "model_params", "trim", "write_linear_model",
           "write_schedule"]
