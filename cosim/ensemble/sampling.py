"""Every case of an ensemble, drawn up front and reproducibly from the spec's seed.

Each random parameter has its own stream: a numpy Generator seeded from
SeedSequence([seed, crc32(name)]), read one uniform number per draw and mapped through
the distribution's inverse CDF. So the values of draw j do not depend on how many cases
are run, on the other parameters, or on which worker runs the case: the same spec and seed
give the same cases wherever they run.
"""

from __future__ import annotations

import itertools
import math
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from .spec import Parameter, Spec


@dataclass
class Case:
    case_id: int
    draw: int
    system: str
    """label of the spec's system entry"""
    values: dict[str, Any]
    """column -> value: each random parameter (the factor, when relative) and grid key"""
    overrides: dict[str, Any] = field(default_factory=dict)
    """what is set on the system: target -> value"""


def _uniforms(seed: int, name: str, n: int) -> np.ndarray:
    stream = np.random.SeedSequence([seed, zlib.crc32(name.encode("utf-8"))])
    return np.random.default_rng(stream).random(n)


def draw_values(p: Parameter, u: np.ndarray) -> list[Any]:
    """Map uniform numbers in [0, 1) to values of parameter `p`'s distribution."""
    f = p.fields
    if p.distribution == "uniform":
        return [float(x) for x in f["low"] + (f["high"] - f["low"]) * u]
    if p.distribution == "normal":
        return [float(x) for x in f["mean"] + f["std"] * ndtri(u)]
    if p.distribution == "truncnormal":
        a = ndtr((f["low"] - f["mean"]) / f["std"])
        b = ndtr((f["high"] - f["mean"]) / f["std"])
        x = f["mean"] + f["std"] * ndtri(a + (b - a) * u)
        return [float(v) for v in np.clip(x, f["low"], f["high"])]
    if p.distribution == "integer":
        lo, hi = int(f["low"]), int(f["high"])
        return [int(v) for v in np.minimum(lo + np.floor(u * (hi - lo + 1)), hi)]
    values = f["values"]
    weights = np.asarray(f.get("weights", [1.0] * len(values)), float)
    edges = np.cumsum(weights / weights.sum())
    return [values[min(int(np.searchsorted(edges, x, side="right")), len(values) - 1)]
            for x in u]


def _grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(grid[k] for k in keys))]


def make_cases(spec: Spec, n_cases: int, seed: int | None = None,
               nominal: dict[str, dict[str, float]] | None = None) -> list[Case]:
    """The first `n_cases` cases, draw by draw (every system at every grid point).

    `nominal[label][target]` is each target's nominal value, needed by relative
    parameters (`nominal_values` reads them from the loaded systems).
    """
    seed = spec.seed if seed is None else seed
    per_draw = spec.per_draw
    draws = max(1, math.ceil(n_cases / per_draw))
    drawn = {p.name: draw_values(p, _uniforms(seed, p.name, draws)) for p in spec.parameters}
    cases: list[Case] = []
    points = {s.label: _grid_points(s.grid) for s in spec.systems}
    for j in range(draws):
        for entry in spec.systems:
            for point in points[entry.label]:
                if len(cases) == n_cases:
                    return cases
                values: dict[str, Any] = {}
                overrides: dict[str, Any] = dict(entry.overrides)
                for p in spec.parameters:
                    value = drawn[p.name][j]
                    values[p.name] = value
                    for target in p.targets:
                        if p.relative:
                            base = (nominal or {}).get(entry.label, {}).get(target)
                            if base is None:
                                raise ValueError(f"{p.name}: no nominal value of {target} "
                                                 f"in system {entry.label}")
                            overrides[target] = float(base) * float(value)
                        elif target in p.scales:
                            overrides[target] = p.scales[target] * float(value)
                        else:
                            overrides[target] = value
                for key, value in point.items():
                    values[key] = value
                    derived = entry.grid_targets.get(key)
                    if derived is None:
                        overrides[key] = value
                    for target, (a, p) in (derived or {}).items():
                        overrides[target] = a * float(value) ** p
                cases.append(Case(len(cases), j, entry.label, values, overrides))
    return cases


def nominal_values(spec: Spec, fmu_dir: str) -> dict[str, dict[str, float]]:
    """Nominal value of every relative parameter's targets, per system entry."""
    from ..system import load_system, split_name

    out: dict[str, dict[str, float]] = {}
    relative = [t for p in spec.parameters if p.relative for t in p.targets]
    for entry in spec.systems:
        out[entry.label] = {}
        if not relative:
            continue
        system = load_system(entry.raw, fmu_dir=fmu_dir, overrides=dict(entry.overrides))
        for target in relative:
            comp, var = split_name(target)
            if comp in system.components:
                value = system.start_value(target)
            else:
                value = entry.raw.get("signals", {}).get(comp, {}).get(var)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ValueError(f"{target}: relative parameter without a numeric nominal "
                                 f"value in system {entry.label}")
            out[entry.label][target] = float(value)
    return out
