"""Ensemble specs: which systems, which parameters vary and how, which metrics to collect.

A spec is a TOML file (docs/ensembles.md has the full format)::

    [ensemble]
    name = "robustness"
    seed = 2025
    cases = 200                      # default number of cases (--cases overrides)
    stop_time = 8.0                  # optional: stop time of every case
    metrics = ["planing_force_peak_N", "depth_settling_time_s"]

    [[system]]                       # one or more; a case runs one of them
    label = "adrc"
    source = "depth-dqn-adrc"        # a system file (relative to the spec) or a scenario
    extend = "systems/sensor.toml"   # optional: TOML merged into it (tables key by key)
    set = { "pitch.b0" = 40.0 }      # optional: fixed values for every case of it
    [system.grid]                    # optional: every case of this system at each point
    "pitch.wo" = [20.0, 40.0]
    wc = { values = [10.0, 15.0], targets = { "pitch.kp" = [1.0, 2], "pitch.kw" = [3.0, 1] } }
                                     # a column setting several variables: a * value**p

    [parameters.mass]                # a random parameter, drawn once per draw
    targets = ["vehicle.mass"]       # what `supercav run --set` accepts; default [name]
    distribution = "uniform"         # uniform | normal | truncnormal | choice | integer
    low = 0.95
    high = 1.05
    relative = true                  # the draw multiplies each target's nominal value
                                     # (targets = { "a.x" = 2.0 }: a.x = 2.0 * draw)

    [success]                        # a case succeeds when its run is ok and ...
    depth_settling_time_s = { max = 8.0 }

Cases are enumerated draw by draw: for each draw of the random parameters, every system at
every point of its grid, so the systems of one draw see the same perturbation (paired
comparisons). `--cases N` takes the first N cases of that enumeration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..system import SystemFileError, read_toml

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
    "choice": ("values",),
    "integer": ("low", "high"),
}
"""Each distribution and the fields it needs (choice also takes `weights`)."""

BUILTIN_STUDIES = Path(__file__).parent / "studies"
ENSEMBLE_KEYS = {"name", "description", "seed", "cases", "stop_time", "step", "metrics",
                 "pareto"}
SYSTEM_KEYS = {"label", "source", "extend", "set", "grid"}


class SpecError(ValueError):
    """A spec that cannot be run; the message lists every problem."""


@dataclass(frozen=True)
class Parameter:
    name: str
    targets: tuple[str, ...]
    distribution: str
    fields: dict[str, Any]
    relative: bool = False
    scales: dict[str, float] = field(default_factory=dict)
    """target -> factor: the target is set to the draw times it (targets given as a table)"""


@dataclass
class SystemEntry:
    label: str
    source: str
    raw: dict[str, Any]
    """The system file, parsed: shipped to the workers as data."""
    grid: dict[str, list[Any]] = field(default_factory=dict)
    grid_targets: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    """grid column -> {target: (a, p)}: the target is set to a * value**p (a column without
    an entry sets the variable it names)"""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Fixed `--set` values applied to every case of this system."""


@dataclass
class Spec:
    name: str
    description: str
    seed: int
    cases: int | None
    systems: list[SystemEntry]
    parameters: list[Parameter]
    metrics: list[str]
    success: dict[str, dict[str, float]]
    stop_time: float | None = None
    step: float | None = None
    pareto: list[str] | None = None
    """Two metrics (both minimised) whose Pareto front each system gets."""
    path: Path | None = None
    text: str = ""
    """The spec file's text (its hash identifies an ensemble for --resume)."""

    @property
    def per_draw(self) -> int:
        return sum(math.prod(len(v) for v in s.grid.values()) for s in self.systems)

    def default_cases(self) -> int:
        if self.cases is not None:
            return self.cases
        return self.per_draw


def study_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_STUDIES.glob("*.toml"))


def resolve_spec(source: str | Path) -> Path:
    """A spec file, or the built-in study of that name."""
    path = Path(source)
    if path.is_file():
        return path
    builtin = BUILTIN_STUDIES / f"{source}.toml"
    if builtin.is_file():
        return builtin
    raise SpecError(f"{source}: no such ensemble spec or built-in study "
                    f"(built-in: {', '.join(study_names())})")


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """`base` with `extra` merged in: tables merged key by key, any other value replaced."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def _system_raw(source: str, base: Path | None) -> dict[str, Any]:
    from ..system import resolve_source

    candidate = (base / source) if base is not None else Path(source)
    try:
        path = candidate if candidate.is_file() else resolve_source(source)
        return read_toml(path)
    except SystemFileError as err:
        raise SpecError(err.one_line()) from None


def _check_parameter(name: str, table: dict[str, Any], errors: list[str]) -> Parameter | None:
    entry = f"[parameters.{name}]"
    if not isinstance(table, dict):
        errors.append(f"{entry}: must be a table")
        return None
    dist = table.get("distribution")
    if dist not in DISTRIBUTIONS:
        errors.append(f"{entry}: distribution {dist!r} is not one of "
                      f"{', '.join(DISTRIBUTIONS)}")
        return None
    missing = [f for f in DISTRIBUTIONS[dist] if f not in table]
    if missing:
        errors.append(f"{entry}: {dist} needs {', '.join(missing)}")
        return None
    targets = table.get("targets", [name])
    if isinstance(targets, str):
        targets = [targets]
    scales: dict[str, float] = {}
    if isinstance(targets, dict):
        try:
            scales = {t: float(a) for t, a in targets.items()}
        except (TypeError, ValueError):
            errors.append(f"{entry}: targets as a table maps each variable to a number "
                          "(the draw times that number is set)")
            return None
        targets = list(targets)
    if not targets or not all(isinstance(t, str) and "." in t for t in targets):
        errors.append(f"{entry}: targets must be names like component.variable or "
                      "signal.field")
        return None
    fields = {k: v for k, v in table.items()
              if k not in ("distribution", "targets", "relative")}
    if dist in ("uniform", "truncnormal", "integer") and not fields["low"] < fields["high"]:
        errors.append(f"{entry}: low must be below high")
    if dist in ("normal", "truncnormal") and not fields["std"] > 0:
        errors.append(f"{entry}: std must be positive")
    if dist == "choice":
        values = fields["values"]
        weights = fields.get("weights")
        if not isinstance(values, list) or not values:
            errors.append(f"{entry}: values must be a non-empty list")
        elif weights is not None and (len(weights) != len(values) or min(weights) < 0
                                      or sum(weights) <= 0):
            errors.append(f"{entry}: weights must be one non-negative number per value")
    return Parameter(name, tuple(targets), dist, fields, bool(table.get("relative", False)),
                     scales)


def load_spec(source: str | Path) -> Spec:
    """Read and check a spec file (or a built-in study by name)."""
    path = resolve_spec(source)
    text = path.read_text(encoding="utf-8")
    try:
        raw = read_toml(path)
    except SystemFileError as err:
        raise SpecError(err.one_line()) from None
    errors: list[str] = []
    known = {"ensemble", "system", "parameters", "success"}
    for key in raw:
        if key not in known:
            errors.append(f"[{key}]: unknown table (known: {', '.join(sorted(known))})")
    head = raw.get("ensemble", {})
    for key in sorted(set(head) - ENSEMBLE_KEYS):
        errors.append(f"[ensemble] {key}: unknown key (known: {', '.join(sorted(ENSEMBLE_KEYS))})")
    metrics = head.get("metrics", [])
    if not isinstance(metrics, list) or not metrics:
        errors.append("[ensemble] metrics: list the metrics to collect")
    systems = []
    labels = set()
    for k, item in enumerate(raw.get("system", [])):
        label = item.get("label", f"system{k}")
        for key in sorted(set(item) - SYSTEM_KEYS):
            errors.append(f"[[system]] {label}: unknown key {key!r} (known: "
                          f"{', '.join(sorted(SYSTEM_KEYS))})")
        source_name = item.get("source")
        if not isinstance(source_name, str):
            errors.append(f"[[system]] {label}: source (system file or scenario) missing")
            continue
        if label in labels:
            errors.append(f"[[system]] {label}: label used twice")
        labels.add(label)
        grid: dict[str, list[Any]] = {}
        grid_targets: dict[str, dict[str, tuple[float, float]]] = {}
        for key, values in item.get("grid", {}).items():
            if isinstance(values, dict):
                targets = values.get("targets", {})
                try:
                    grid_targets[key] = {t: (float(a), float(p))
                                         for t, (a, p) in targets.items()}
                except (TypeError, ValueError):
                    errors.append(f"[[system]] {label}: grid {key}: targets maps each "
                                  "variable to [a, p] (set to a * value**p)")
                values = values.get("values")
            if not isinstance(values, list) or not values:
                errors.append(f"[[system]] {label}: grid {key} must be a non-empty list")
                continue
            grid[key] = values
        try:
            raw_system = _system_raw(source_name, path.parent)
        except SpecError as err:
            errors.append(f"[[system]] {label}: {err}")
            continue
        extends = item.get("extend", [])
        for fragment in [extends] if isinstance(extends, str) else extends:
            try:
                raw_system = merge(raw_system, _system_raw(fragment, path.parent))
            except SpecError as err:
                errors.append(f"[[system]] {label}: extend: {err}")
        systems.append(SystemEntry(label, source_name, raw_system, grid=grid,
                                   grid_targets=grid_targets,
                                   overrides=dict(item.get("set", {}))))
    if not raw.get("system"):
        errors.append("[[system]]: name at least one system")
    parameters = []
    for name, table in raw.get("parameters", {}).items():
        p = _check_parameter(name, table, errors)
        if p is not None:
            parameters.append(p)
    success = raw.get("success", {})
    for metric, bound in success.items():
        if not isinstance(bound, dict) or not set(bound) <= {"min", "max"} or not bound:
            errors.append(f"[success] {metric}: give {{ min = ... }} and/or {{ max = ... }}")
    cases = head.get("cases")
    if cases is not None and (not isinstance(cases, int) or cases < 1):
        errors.append("[ensemble] cases: a positive integer")
    pareto = head.get("pareto")
    if pareto is not None and (not isinstance(pareto, list) or len(pareto) != 2
                               or not set(pareto) <= set(metrics)):
        errors.append("[ensemble] pareto: two of the metrics listed in metrics")
    if errors:
        raise SpecError(f"{path}:\n  " + "\n  ".join(errors))
    return Spec(name=head.get("name", path.stem), description=head.get("description", ""),
                seed=int(head.get("seed", 0)), cases=cases, systems=systems,
                parameters=parameters, metrics=list(metrics), success=success,
                stop_time=head.get("stop_time"), step=head.get("step"), pareto=pareto,
                path=path,
                text=text)
