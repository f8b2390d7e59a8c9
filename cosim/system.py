"""System files: which FMUs, how they are wired, what drives them, what to record.

`load_system` reads a TOML system file (or a built-in scenario by name), applies command-line
overrides and FMU swaps, and checks everything against the FMUs' model descriptions before
anything runs. Every problem is collected and reported at once in one `SystemFileError`,
each naming the file, the entry and what is wrong. The format is described in
docs/master.md.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.model_description import ModelDescription, ScalarVariable

from .mapping import (
    MAP_KEYS,
    ComponentMap,
    MappingError,
    build_map,
    fit_report,
    mapped_description,
)
from .mapping import parse_entry as parse_map_entry
from .mapping import parse_option as parse_map_option
from .signals import Signal, parse_signal

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

DEFAULT_FMU_DIR = Path("build") / "fmus"
FMU_DIR_ENV = "SUPERCAV_FMU_DIR"

TOP_LEVEL_KEYS = ("name", "description", "components", "connections", "signals", "record",
                  "experiment", "algorithm", "metrics", "expected")
OUTCOMES = ("ok", "discard", "error")
"""How a run may end, for a system file's [expected] outcome."""
COMPONENT_KEYS = ("fmu", "parameters", "role", "step_multiple", "description", "map")
ALGORITHMS = {"gauss-seidel": "gauss-seidel", "gauss_seidel": "gauss-seidel",
              "gaussseidel": "gauss-seidel", "gs": "gauss-seidel", "jacobi": "jacobi"}
_COMPONENT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_RELATIVE_TOL = 1e-9


class SystemFileError(ValueError):
    """A system file (or its overrides) has problems; `errors` lists every one of them."""

    def __init__(self, errors: list[str], path: str | Path | None = None,
                 missing_fmus: list[Path] | None = None) -> None:
        self.errors = list(errors)
        self.path = path
        self.missing_fmus = list(missing_fmus or [])  # FMU files that do not exist
        super().__init__(self._text())

    def _text(self) -> str:
        if len(self.errors) == 1:
            return self.errors[0]
        return f"{len(self.errors)} problems:\n" + "\n".join(f"  - {e}" for e in self.errors)

    def one_line(self) -> str:
        if len(self.errors) == 1:
            return self.errors[0]
        return f"{len(self.errors)} problems: " + "; ".join(self.errors)


@dataclass
class Component:
    """One FMU instance of the system."""

    name: str
    fmu: Path
    description: ModelDescription
    parameters: dict[str, Any] = field(default_factory=dict)
    role: str | None = None
    step_multiple: int = 1
    label: str = ""
    map: ComponentMap | None = None
    """the role variables played by FMU variables of other names or units (cosim.mapping);
    `description` then shows the role's names and units, `fmu_description` the FMU's own"""
    fmu_description: ModelDescription | None = None

    def __post_init__(self) -> None:
        if self.fmu_description is None:
            self.fmu_description = self.description
        self.variables: dict[str, ScalarVariable] = {
            v.name: v for v in self.description.modelVariables}

    def names(self, *causalities: str) -> list[str]:
        return [v.name for v in self.description.modelVariables if v.causality in causalities]


@dataclass(frozen=True)
class Connection:
    source: str  # "component.output"
    target: str  # "component.input"
    entry: str = ""


@dataclass
class System:
    """A checked system: everything `simulate` needs, in plain data."""

    name: str
    description: str
    path: Path | None
    components: dict[str, Component]
    connections: list[Connection]
    signals: dict[str, Signal]
    record: list[str]
    start_time: float
    stop_time: float
    step: float
    output_interval: float
    algorithm: str
    order: list[str]
    roles: dict[str, Any] = field(default_factory=dict)
    metric_options: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    fmu_dir: Path = DEFAULT_FMU_DIR
    expected: tuple[str, str] = ("ok", "")
    """(outcome, reason): how the system file says the run ends (OUTCOMES), and why"""

    def ends_as_expected(self, status: str) -> bool:
        """True when a run's status is the outcome the system file announces."""
        return status.split(" ", 1)[0] == self.expected[0]

    @property
    def n_steps(self) -> int:
        return round((self.stop_time - self.start_time) / self.step)

    @property
    def output_every(self) -> int:
        return round(self.output_interval / self.step)

    def driver_of(self, target: str) -> tuple[str, str] | None:
        """("connection", source) or ("signal", name) for an input, None when undriven."""
        for c in self.connections:
            if c.target == target:
                return ("connection", c.source)
        for s in self.signals.values():
            if target in s.targets:
                return ("signal", s.name)
        return None

    def variable(self, name: str) -> ScalarVariable:
        comp, var = split_name(name)
        return self.components[comp].variables[var]

    def unit_of(self, name: str) -> str:
        """Unit of a recordable name (component variable or signal), '' if none."""
        if name in self.signals:
            sig = self.signals[name]
            if sig.unit:
                return sig.unit
            units = {self.unit_of(t) for t in sig.targets}
            return units.pop() if len(units) == 1 else ""
        comp, var = split_name(name)
        return variable_unit(self.components[comp].variables[var], "")

    def start_value(self, name: str) -> Any:
        """The value an undriven input or a parameter holds: the file's or the FMU's."""
        comp, var = split_name(name)
        component = self.components[comp]
        if var in component.parameters:
            return component.parameters[var]
        return start_value(component.variables[var])


# ------------------------------------------------------------------------------ helpers
def _first_few(items: list[str], shown: int = 4) -> str:
    """'a, b, c, d and 143 more': a long list summarised for a one-line message."""
    if len(items) <= shown + 1:
        return ", ".join(items)
    return f"{', '.join(items[:shown])} and {len(items) - shown} more"


def split_name(name: str) -> tuple[str, str]:
    """"vehicle.attitude.theta" -> ("vehicle", "attitude.theta")."""
    comp, _, var = name.partition(".")
    return comp, var


def variable_unit(v: ScalarVariable, dimensionless: str = "") -> str:
    unit = v.unit
    if unit is None and v.declaredType is not None:
        unit = getattr(v.declaredType, "unit", None)
    if unit in (None, "", "1"):
        return dimensionless
    return unit


def start_value(v: ScalarVariable) -> Any:
    """The start value of a variable as a Python value (None when it has none)."""
    s = v.start
    if s is None:
        return None
    if v.type == "Real":
        return float(s)
    if v.type in ("Integer", "Enumeration"):
        return int(s)
    if v.type == "Boolean":
        return str(s).lower() in ("true", "1")
    return str(s)


def default_fmu_dir() -> Path:
    return Path(os.environ.get(FMU_DIR_ENV) or DEFAULT_FMU_DIR)


def parse_value(text: str) -> Any:
    """A command-line value: TOML literal (3, 2.5, true, "x") or else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """"comp.var=value" -> ("comp.var", value)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or "." not in key or not key.split(".", 1)[1]:
        raise SystemFileError([f"--set {text}: expected component.variable=value"])
    return key, parse_value(value.strip())


def parse_swap(text: str) -> tuple[str, str]:
    """"comp=FILE.fmu" -> ("comp", "FILE.fmu")."""
    comp, sep, path = text.partition("=")
    if not sep or not comp.strip() or not path.strip():
        raise SystemFileError([f"--swap {text}: expected component=FILE.fmu"])
    return comp.strip(), path.strip()


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Unquoted dotted TOML keys (a.b = 1) become nested tables: undo that."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _pattern(text: str) -> re.Pattern[str]:
    parts = [re.escape(p) for p in text.split("*")]
    return re.compile("(.*?)".join(parts) + r"\Z")


def _substitute(text: str, groups: tuple[str, ...]) -> str:
    parts = text.split("*")
    out = parts[0]
    for group, part in zip(groups, parts[1:], strict=True):
        out += group + part
    return out


def _suggest(name: str, candidates: list[str]) -> str:
    close = difflib.get_close_matches(name, candidates, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _is_multiple(a: float, b: float) -> bool:
    n = round(a / b)
    return n >= 1 and abs(n * b - a) <= _RELATIVE_TOL * max(abs(a), abs(b))


def rescaled_multiple(multiple: int, file_step: float, step: float) -> tuple[int, str | None]:
    """A step multiple stated against the file's step, for a run at another step.

    A multiple above 1 is a sampling period (multiple * file_step: a digital controller's
    rate), which the run keeps: the new multiple is period / step, rounded to a whole number
    of at least 1; the second value says how the period changed where it could not be kept
    (None where it was). A multiple of 1 steps at every macro step whatever the step.
    """
    if multiple == 1 or step == file_step:
        return multiple, None
    period = multiple * file_step
    scaled = max(1, round(period / step))
    if abs(scaled * step - period) <= _RELATIVE_TOL * period:
        return scaled, None
    every = f"every {scaled} steps" if scaled > 1 else "at every step"
    return scaled, (f"its sampling period {period:g} s ({multiple} steps of {file_step:g} s) "
                    f"is not a whole number of steps of {step:g} s: it samples {every} "
                    f"({scaled * step:g} s)")


def _base_unit(md: ModelDescription, unit: str) -> tuple | None:
    for u in md.unitDefinitions:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            return (b.kg, b.m, b.s, b.A, b.K, b.mol, b.cd, b.rad, b.factor, b.offset)
    return None


# ------------------------------------------------------------------------------ scenarios
def resolve_source(source: str | Path) -> Path:
    """A path to a system file, or the file of the built-in scenario of that name."""
    path = Path(source)
    if path.is_file():
        return path
    from .scenarios import scenario_path

    found = scenario_path(str(source))
    if found is not None:
        return found
    from .scenarios import scenario_names

    hint = _suggest(str(source), scenario_names())
    raise SystemFileError([f"{source}: no such system file or built-in scenario{hint} "
                           "(`supercav list` shows the scenarios)"])


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as err:
        raise SystemFileError([f"{path}: not valid TOML: {err}"], path) from None
    except OSError as err:
        raise SystemFileError([f"{path}: cannot read: {err.strerror}"], path) from None


# ------------------------------------------------------------------------------ loading
def load_system(source: str | Path | dict[str, Any], *, fmu_dir: str | Path | None = None,
                overrides: dict[str, Any] | list[str] | None = None,
                swaps: dict[str, str | Path] | list[str] | None = None,
                stop_time: float | None = None, step: float | None = None,
                output_interval: float | None = None,
                algorithm: str | None = None,
                maps: dict[str, dict[str, Any]] | list[str] | None = None) -> System:
    """Read and check a system file, a scenario name, or an already parsed dict.

    `overrides` ({"comp.var": value} or ["comp.var=value"]) set parameters, input start
    values or signal fields; `swaps` ({"comp": "FILE.fmu"} or ["comp=FILE.fmu"]) replace a
    component's FMU by one with the same interface, or with another one paired to it by
    `maps` ({"comp": {"role_var": "fmu_var" or {var=, unit=, gain=, offset=, sign=}}} or
    ["comp.role_var=fmu_var:deg"], docs/master.md). Raises `SystemFileError` listing every
    problem.
    """
    if isinstance(source, dict):
        path, label, raw = None, "<system>", dict(source)
    else:
        path = resolve_source(source)
        label, raw = str(path), read_toml(path)
    if isinstance(overrides, list):
        overrides = dict(parse_assignment(x) for x in overrides)
    if isinstance(swaps, list):
        pairs = [parse_swap(x) for x in swaps]
        swaps = dict(pairs)
        repeated = sorted({comp for comp, _ in pairs if sum(c == comp for c, _ in pairs) > 1})
        if repeated:
            raise SystemFileError([f"--swap {comp}: given {sum(c == comp for c, _ in pairs)} "
                                   "times; a component takes one FMU" for comp in repeated],
                                  "<command line>")
    if isinstance(maps, list):
        parsed: dict[str, dict[str, Any]] = {}
        problems = []
        for text in maps:
            try:
                comp, role, spec = parse_map_option(text)
            except MappingError as err:
                problems.append(str(err))
                continue
            parsed.setdefault(comp, {})[role] = spec
        if problems:
            raise SystemFileError(problems, "<command line>")
        maps = parsed
    elif maps:
        problems = []
        checked: dict[str, dict[str, Any]] = {}
        for comp, table in maps.items():
            for role, spec in table.items():
                try:
                    checked.setdefault(comp, {})[role] = parse_map_entry(
                        f"map {comp}.{role}", role, spec)
                except MappingError as err:
                    problems.append(str(err))
        if problems:
            raise SystemFileError(problems, "<maps>")
        maps = checked
    loader = _Loader(label, raw, Path(fmu_dir) if fmu_dir else default_fmu_dir())
    loader.cli_maps = dict(maps or {})
    system = loader.load(overrides or {}, swaps or {}, stop_time, step, output_interval,
                         algorithm)
    system.path = path
    return system


class _Loader:
    def __init__(self, label: str, raw: dict[str, Any], fmu_dir: Path) -> None:
        self.label = label
        self.raw = raw
        self.fmu_dir = fmu_dir
        self.errors: list[str] = []
        self.notes: list[str] = []
        self.components: dict[str, Component] = {}
        self.broken: set[str] = set()  # components whose FMU could not be read
        self.origin: dict[str, str] = {}  # "comp.var" -> the --set entry that gave it
        self.missing: list[Path] = []
        self.cli_maps: dict[str, dict[str, Any]] = {}  # comp -> role var -> map entry
        self.file_maps: dict[str, dict[str, Any]] = {}  # the same from [components.X.map]

    def err(self, entry: str, message: str) -> None:
        self.errors.append(f"{self.label}: {entry}: {message}")

    # -------------------------------------------------------------------------- driver
    def load(self, overrides: dict[str, Any], swaps: dict[str, str | Path],
             stop_time: float | None, step: float | None, output_interval: float | None,
             algorithm: str | None) -> System:
        raw = self.raw
        for key in raw:
            if key not in TOP_LEVEL_KEYS:
                self.err(key, f"unknown entry{_suggest(key, list(TOP_LEVEL_KEYS))}; the "
                              f"entries are {', '.join(TOP_LEVEL_KEYS)}")
        experiment = self._table("experiment")
        file_step = experiment.get("step")
        if stop_time is not None:
            experiment["stop_time"] = stop_time
        if step is not None:
            experiment["step"] = step
        record_raw = self._table("record")
        if output_interval is not None:
            record_raw["interval"] = output_interval
        algo_raw = self._table("algorithm")
        if algorithm is not None:
            algo_raw["method"] = algorithm

        signals_raw = {k: (dict(v) if isinstance(v, dict) else v)
                       for k, v in self._table("signals").items()}
        self._components(experiment)
        self._maps(swaps)
        self._overrides(overrides, signals_raw)
        if swaps:
            self._swaps(swaps, signals_raw, record_raw)
        self._parameters()
        signals = self._signals(signals_raw)
        connections = self._connections()
        self._drivers(connections, signals)
        self._roles()
        start, stop, h = self._experiment(experiment)
        if step is not None and _is_number(file_step) and file_step > 0 and h > 0:
            self._rescale_multiples(float(file_step), h)
        method, order = self._algorithm(algo_raw)
        record, interval = self._record(record_raw, signals, h)
        roles, options = self._metrics(signals)
        expected = self._expected()
        self._fmi3_types(connections, signals, record)
        if self.errors:
            raise SystemFileError(self.errors, self.label, self.missing)
        name = raw.get("name", Path(self.label).stem)
        return System(
            name=str(name), description=str(raw.get("description", "")), path=None,
            components=self.components, connections=connections, signals=signals,
            record=record, start_time=start, stop_time=stop, step=h,
            output_interval=interval, algorithm=method, order=order, roles=roles,
            metric_options=options, notes=self.notes, fmu_dir=self.fmu_dir,
            expected=expected)

    def _fmi3_types(self, connections: list[Connection], signals: dict[str, Signal],
                    record: list[str]) -> None:
        """The master moves only the Float64 variables of an FMI 3.0 FMU."""
        used = {c.source for c in connections} | {c.target for c in connections}
        used |= {t for s in signals.values() for t in s.targets} | set(record)
        for comp in self.components.values():
            if not comp.description.fmiVersion.startswith("3"):
                continue
            other = sorted(n for n in used if split_name(n)[0] == comp.name
                           and comp.variables[split_name(n)[1]].type != "Real")
            if other:
                self.err(comp.label, f"{comp.fmu.name} is an FMI 3.0 FMU: only its Float64 "
                                     f"variables can be connected, driven or recorded, not "
                                     f"{_first_few(other)}")

    def _expected(self) -> tuple[str, str]:
        table = self._table("expected")
        for key in table:
            if key not in ("outcome", "reason"):
                self.err(f"expected.{key}", "unknown field; the fields are outcome, reason")
        outcome = table.get("outcome", "ok")
        if outcome not in OUTCOMES:
            self.err("expected.outcome", f"{outcome!r}: expected one of {', '.join(OUTCOMES)}")
            outcome = "ok"
        return str(outcome), " ".join(str(table.get("reason", "")).split())

    def _table(self, key: str) -> dict[str, Any]:
        value = self.raw.get(key, {})
        if not isinstance(value, dict):
            self.err(key, "must be a table")
            return {}
        return dict(value)

    # ---------------------------------------------------------------------- components
    def _find_fmu(self, text: str) -> Path:
        path = Path(text)
        return path if path.is_absolute() else self.fmu_dir / path

    def _open_description(self, entry: str, path: Path) -> ModelDescription | None:
        if not path.is_file():
            self.missing.append(path)
            self.err(entry, f"FMU not found: {path} (build them with `supercav build`, or "
                            "point --fmu-dir at the folder that holds them)")
            return None
        try:
            md = read_model_description(str(path))
        except Exception as err:  # FMPy raises plain exceptions for broken archives
            self.err(entry, f"cannot read the model description of {path}: {err}")
            return None
        if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
            self.err(entry, f"{path.name} is not an FMI 2.0 or 3.0 co-simulation FMU "
                            f"(fmiVersion {md.fmiVersion}"
                            + (", no CoSimulation)" if md.coSimulation is None else ")"))
            return None
        if md.fmiVersion == "3.0":
            from .slave import as_fmi2_types

            md = as_fmi2_types(md)
            arrays = [v.name for v in md.modelVariables if v.dimensions]
            if arrays:
                self.err(entry, f"{path.name}: FMI 3.0 array variables are not supported "
                                f"({_first_few(arrays)})")
                return None
        return md

    def _components(self, experiment: dict[str, Any]) -> None:
        table = self._table("components")
        if not table:
            self.err("components", "the system has no components")
        multiples = experiment.get("step_multiples", {})
        if not isinstance(multiples, dict):
            self.err("experiment.step_multiples", "must be a table component = multiple")
            multiples = {}
        for name, spec in table.items():
            entry = f"components.{name}"
            if not _COMPONENT_NAME.match(name):
                self.err(entry, "a component name is letters, digits, _ and - (no dots)")
                continue
            if not isinstance(spec, dict):
                self.err(entry, "must be a table with at least fmu = \"X.fmu\"")
                continue
            for key in spec:
                if key not in COMPONENT_KEYS:
                    self.err(entry, f"unknown field {key!r}{_suggest(key, list(COMPONENT_KEYS))}"
                                    f"; the fields are {', '.join(COMPONENT_KEYS)}")
            fmu = spec.get("fmu")
            if not isinstance(fmu, str) or not fmu:
                self.err(entry, "needs fmu = \"FILE.fmu\" (relative to the FMU folder, or "
                                "absolute)")
                self.broken.add(name)
                continue
            path = self._find_fmu(fmu)
            md = self._open_description(entry, path)
            params = spec.get("parameters", {})
            if not isinstance(params, dict):
                self.err(f"{entry}.parameters", "must be a table name = value")
                params = {}
            role = spec.get("role")
            if role is not None and not isinstance(role, str):
                self.err(f"{entry}.role", "must be a string")
                role = None
            multiple = spec.get("step_multiple", 1)
            if name in multiples:
                if "step_multiple" in spec and spec["step_multiple"] != multiples[name]:
                    self.err(entry, f"step_multiple {spec['step_multiple']} here and "
                                    f"{multiples[name]} in experiment.step_multiples")
                multiple = multiples[name]
            if isinstance(multiple, bool) or not isinstance(multiple, int) or multiple < 1:
                self.err(f"{entry}.step_multiple", f"must be a positive integer, got "
                                                   f"{multiple!r}")
                multiple = 1
            if "map" in spec:
                self.file_maps[name] = self._map_entries(f"{entry}.map", spec["map"])
            if md is None:
                self.broken.add(name)
                continue
            self.components[name] = Component(
                name=name, fmu=path, description=md, parameters=_flatten(params), role=role,
                step_multiple=multiple, label=entry)
        for name in multiples:
            if name not in table:
                self.err(f"experiment.step_multiples.{name}",
                         f"no component named {name!r}{_suggest(name, list(table))}")

    def _rescale_multiples(self, file_step: float, step: float) -> None:
        """A --step override keeps the components' sampling periods (rescaled_multiple)."""
        for comp in self.components.values():
            comp.step_multiple, change = rescaled_multiple(comp.step_multiple, file_step, step)
            if change:
                self.notes.append(f"{comp.label}: {change}")

    def _known(self, comp: str) -> bool:
        return comp in self.components or comp in self.broken

    def _overrides(self, overrides: dict[str, Any], signals_raw: dict[str, Any]) -> None:
        for key, value in overrides.items():
            entry = f"--set {key}={value!r}"
            comp, var = split_name(key)
            if comp in self.components:
                self.components[comp].parameters[var] = value
                self.origin[key] = entry
            elif comp in signals_raw and isinstance(signals_raw[comp], dict):
                signals_raw[comp][var] = value
            elif comp not in self.broken:
                names = list(self.components) + list(signals_raw)
                self.err(entry, f"no component or signal named {comp!r}{_suggest(comp, names)}")

    # ---------------------------------------------------------------------------- maps
    def _map_entries(self, entry: str, table: Any) -> dict[str, Any]:
        if not isinstance(table, dict):
            self.err(entry, "must be a table role_variable = { var = \"...\", unit = ..., "
                            "gain = ..., offset = ... }")
            return {}
        out: dict[str, Any] = {}
        pending = list(table.items())
        while pending:
            role, spec = pending.pop(0)
            if isinstance(spec, dict) and spec and not (set(spec) & set(MAP_KEYS)):
                # an unquoted dotted role name (cavity.length = ...) nests: undo that
                pending += [(f"{role}.{k}", v) for k, v in spec.items()]
                continue
            try:
                out[role] = parse_map_entry(f"{entry}.{role}", role, spec)
            except MappingError as err:
                self.err(entry, str(err))
        return out

    def _entries_for(self, comp: str, swapped: bool) -> dict[str, Any]:
        """The map a component's FMU gets: the file's (not for a swapped FMU, which the
        file's map was not written for) overlaid with the command line's."""
        file_map = {} if swapped else self.file_maps.get(comp, {})
        return {**file_map, **self.cli_maps.get(comp, {})}

    def _maps(self, swaps: dict[str, Any]) -> None:
        for comp in self.cli_maps:
            if not self._known(comp):
                self.err(f"--map {comp}.*", f"no component named {comp!r}"
                                            f"{_suggest(comp, list(self.components))}")
        for comp in list(self.components):
            if comp in swaps:
                if self.file_maps.get(comp):
                    self.notes.append(f"components.{comp}.map: not applied to the FMU "
                                      f"swapped in by --swap {comp} (give its map with --map)")
                continue
            entries = self._entries_for(comp, swapped=False)
            if not entries:
                continue
            old = self.components[comp]
            mapped = self._mapped(old.label, old.description, entries, old.role, None)
            if mapped is not None:
                self.components[comp] = replace(old, description=mapped[0], map=mapped[1],
                                                fmu_description=old.description)

    def _role_units(self, role: str | None, like: ModelDescription | None) -> dict[str, str]:
        """The unit of every role variable: the role's table, else the FMU the component
        had before a swap (its names are what the system uses)."""
        if role is not None:
            from fmus.controllers.roles import ROLES

            if role in ROLES:
                inputs, outputs = ROLES[role]
                units = {}
                for v in (*inputs, *outputs):
                    for n in v.names():
                        units[n] = "" if v.unit in ("1", "") else v.unit
                return units
        if like is not None:
            return {v.name: variable_unit(v) for v in like.modelVariables
                    if v.causality in ("input", "output")}
        return {}

    def _role_variables(self, role: str | None, like: ModelDescription | None,
                        need: tuple[set[str], set[str]]) -> list[tuple[str, str, str]]:
        units = self._role_units(role, like)
        need_in, need_out = need
        return ([(n, "input", units.get(n, "")) for n in sorted(need_in)]
                + [(n, "output", units.get(n, "")) for n in sorted(need_out)])

    def _mapped(self, entry: str, md: ModelDescription, entries: dict[str, Any],
                role: str | None, like: ModelDescription | None
                ) -> tuple[ModelDescription, ComponentMap] | None:
        """The FMU's description with the map applied, and the map; None (reported) when
        the map does not fit the FMU."""
        units = self._role_units(role, like)
        cmap, problems = build_map(entries, md, units, like, label=f"{entry}.map")
        for p in problems:
            self.errors.append(f"{self.label}: {p}")
        if problems:
            return None
        return mapped_description(md, cmap, units), cmap

    # --------------------------------------------------------------------------- swaps
    def _swaps(self, swaps: dict[str, str | Path], signals_raw: dict[str, Any],
               record_raw: dict[str, Any]) -> None:
        # what each swapped component must offer: its role's interface, else what the
        # system connects to it (expanded against its current FMU)
        quiet = _Loader(self.label, self.raw, self.fmu_dir)
        quiet.components = self.components
        signals = quiet._signals(signals_raw)
        connections = quiet._connections()
        for comp, new in swaps.items():
            entry = f"--swap {comp}={new}"
            if comp not in self.components:
                if comp not in self.broken:
                    self.err(entry, f"no component named {comp!r}"
                                    f"{_suggest(comp, list(self.components))}")
                continue
            old = self.components[comp]
            path = Path(new)
            if not path.is_file():
                path = self._find_fmu(str(new))
            md = self._open_description(entry, path)
            if md is None:
                continue
            fmu_md = md
            entries = self._entries_for(comp, swapped=True)
            cmap = None
            if entries:
                mapped = self._mapped(entry, md, entries, old.role, old.fmu_description)
                if mapped is None:
                    continue
                md, cmap = mapped
            new_in = {v.name for v in md.modelVariables if v.causality == "input"}
            new_out = {v.name for v in md.modelVariables if v.causality == "output"}
            if old.role:
                from fmus.controllers.roles import ROLES, role_interface

                if old.role not in ROLES:
                    continue  # reported by _roles
                need_in, need_out = role_interface(old.role)
                why = f"role {old.role!r}"
            else:
                need_in = {split_name(c.target)[1] for c in connections
                           if split_name(c.target)[0] == comp}
                need_in |= {split_name(t)[1] for s in signals.values() for t in s.targets
                            if split_name(t)[0] == comp}
                need_out = {split_name(c.source)[1] for c in connections
                            if split_name(c.source)[0] == comp}
                why = "its connections"
            missing = [f"input {n}" for n in sorted(need_in - new_in)]
            missing += [f"output {n}" for n in sorted(need_out - new_out)]
            if missing:
                old_io = set(old.names("input", "output"))
                extra = [f"{v.causality} {v.name}" for v in md.modelVariables
                         if v.causality in ("input", "output") and v.name not in old_io]
                report = fit_report(comp, old.role or "its connections",
                                    self._role_variables(old.role, old.fmu_description,
                                                         (need_in, need_out)),
                                    md, path.name)
                self.err(entry, f"{path.name} does not fit component {comp!r} ({why}): "
                                f"missing {_first_few(missing)}"
                                + (f"; it has {_first_few(extra)} instead" if extra else "")
                                + f" (`supercav info {path}` lists all its variables); pair "
                                f"them with a map (--map {comp}.ROLE_VAR=FMU_VAR[:unit], or "
                                "in the system file):\n" + report)
                continue
            replacement = Component(name=comp, fmu=path, description=md,
                                    parameters=dict(old.parameters), role=old.role,
                                    step_multiple=old.step_multiple, label=entry, map=cmap,
                                    fmu_description=fmu_md)
            for name in list(replacement.parameters):
                if name not in replacement.variables:
                    del replacement.parameters[name]
                    self.notes.append(f"{entry}: dropped parameter {name} "
                                      f"(= {old.parameters[name]!r}): {path.name} has none")
            self.components[comp] = replacement
            self._drop_missing(comp, replacement, record_raw, entry)

    def _drop_missing(self, comp: str, new: Component, record_raw: dict[str, Any],
                      entry: str) -> None:
        """Recorded variables and metric roles that the new FMU lacks are dropped."""
        def lacks(name: Any) -> bool:
            if not isinstance(name, str) or "*" in name:
                return False
            c, v = split_name(name)
            return c == comp and v not in new.variables

        variables = record_raw.get("variables")
        if isinstance(variables, list):
            kept = [n for n in variables if not lacks(n)]
            for n in variables:
                if lacks(n):
                    self.notes.append(f"{entry}: not recording {n}: {new.fmu.name} has no "
                                      f"variable {split_name(n)[1]}")
            record_raw["variables"] = kept
        metrics = self.raw.get("metrics")
        if isinstance(metrics, dict):
            metrics = dict(metrics)
            for role, value in list(metrics.items()):
                names = value if isinstance(value, list) else [value]
                if any(lacks(n) for n in names):
                    del metrics[role]
                    self.notes.append(f"{entry}: metric role {role} dropped: {new.fmu.name} "
                                      f"lacks {', '.join(n for n in names if lacks(n))}")
            self.raw = {**self.raw, "metrics": metrics}

    # ---------------------------------------------------------------------- parameters
    def _parameters(self) -> None:
        for comp in self.components.values():
            for name, value in comp.parameters.items():
                key = f"{comp.name}.{name}"
                entry = self.origin.get(key, f"{comp.label}.parameters.{name!r}")
                v = comp.variables.get(name)
                if v is None:
                    self.err(entry, f"{comp.fmu.name} has no variable {name!r}"
                                    f"{_suggest(name, list(comp.variables))}")
                    continue
                if v.causality not in ("parameter", "input"):
                    self.err(entry, f"{name} is {'an' if v.causality[0] in 'aeio' else 'a'} "
                                    f"{v.causality}; only parameters and input start values "
                                    "can be set")
                    continue
                if v.variability == "constant" or v.initial == "calculated":
                    self.err(entry, f"{name} is {v.variability} / {v.initial} and cannot be set")
                    continue
                problem = _type_problem(v, value)
                if problem:
                    self.err(entry, problem)
                    continue
                if v.type == "Real":
                    comp.parameters[name] = float(value)
                elif v.type in ("Integer", "Enumeration"):
                    comp.parameters[name] = int(value)

    # ------------------------------------------------------------------------- signals
    def _signals(self, table: dict[str, Any]) -> dict[str, Signal]:
        signals: dict[str, Signal] = {}
        for name, spec in table.items():
            entry = f"signals.{name}"
            if not _COMPONENT_NAME.match(name) or name in self.components:
                self.err(entry, "a signal name is letters, digits, _ and -, and not the name "
                                "of a component")
                continue
            signal, problems = parse_signal(name, spec)
            for p in problems:
                self.err(entry, p)
            if signal is None:
                continue
            targets: list[str] = []
            for target in signal.targets:
                for name_ in self._match_inputs(entry, target):
                    if name_ in targets:
                        self.err(entry, f"drives {name_} twice")
                    else:
                        targets.append(name_)
            for target in targets:
                v = self.components[split_name(target)[0]].variables[split_name(target)[1]]
                if v.type == "String":
                    self.err(entry, f"{target} is a String input; signals drive Real, Integer "
                                    "and Boolean inputs")
                elif v.type != "Real" and signal.kind not in ("constant", "step", "table"):
                    self.err(entry, f"{target} is {v.type}: a {signal.kind} signal can only "
                                    "drive Real inputs")
                elif signal.unit is not None:
                    unit = variable_unit(v)
                    if not self._units_agree(signal.unit, None, unit, split_name(target)[0]):
                        self.err(entry, f"unit mismatch: the signal is in "
                                        f"{signal.unit or '1'!r}, {target} in {unit or '1'!r}")
            signals[name] = replace(signal, targets=tuple(targets))
        return signals

    def _match_inputs(self, entry: str, pattern: str) -> list[str]:
        comp, var = split_name(pattern)
        if not var:
            self.err(entry, f"{pattern!r} is not a \"component.variable\" name")
            return []
        if comp not in self.components:
            if comp not in self.broken:
                self.err(entry, f"no component named {comp!r}"
                                f"{_suggest(comp, list(self.components))}")
            return []
        component = self.components[comp]
        if "*" in var:
            rx = _pattern(var)
            found = [f"{comp}.{n}" for n in component.names("input") if rx.match(n)]
            if not found:
                self.err(entry, f"{pattern!r} matches no input of {comp} "
                                f"({component.fmu.name})")
            return found
        v = component.variables.get(var)
        if v is None:
            self.err(entry, f"component {comp!r} ({component.fmu.name}) has no variable "
                            f"{var!r}{_suggest(var, component.names('input'))}")
            return []
        if v.causality != "input":
            self.err(entry, f"{pattern} is {'an' if v.causality[0] in 'aeio' else 'a'} "
                            f"{v.causality}, not an input: only inputs can be driven")
            return []
        return [pattern]

    # --------------------------------------------------------------------- connections
    def _connection_entries(self) -> list[tuple[str, str, str]]:
        raw = self.raw.get("connections", {})
        pairs: list[tuple[str, str, str]] = []
        if isinstance(raw, dict):
            for source, targets in _flatten(raw).items():
                items = targets if isinstance(targets, list) else [targets]
                for t in items:
                    entry = f"connections {source!r} -> {t!r}"
                    if not isinstance(t, str):
                        self.err(f"connections {source!r}", "targets must be input names "
                                                            "(strings) or a list of them")
                        continue
                    pairs.append((source, t, entry))
        elif isinstance(raw, list):
            for i, item in enumerate(raw):
                if (isinstance(item, list) and len(item) == 2
                        and all(isinstance(x, str) for x in item)):
                    pairs.append((item[0], item[1], f"connections[{i}] {item[0]!r} -> "
                                                    f"{item[1]!r}"))
                else:
                    self.err(f"connections[{i}]", "must be [\"comp.output\", \"comp.input\"]")
        else:
            self.err("connections", "must be a table \"comp.output\" = \"comp.input\" (or a "
                                    "list of inputs)")
        return pairs

    def _connections(self) -> list[Connection]:
        out: list[Connection] = []
        for source, target, entry in self._connection_entries():
            for src, dst in self._expand(entry, source, target):
                if self._check_connection(entry, src, dst):
                    out.append(Connection(src, dst, entry))
        return out

    def _expand(self, entry: str, source: str, target: str) -> list[tuple[str, str]]:
        comp, var = split_name(source)
        tcomp, tvar = split_name(target)
        ok = True
        for name, c, v in ((source, comp, var), (target, tcomp, tvar)):
            if not v:
                self.err(entry, f"{name!r} is not a \"component.variable\" name")
                ok = False
            elif c not in self.components:
                if c not in self.broken:
                    self.err(entry, f"no component named {c!r}"
                                    f"{_suggest(c, list(self.components))}")
                ok = False
        if not ok:
            return []
        if "*" not in var:
            if "*" in tvar:
                self.err(entry, "the target has a '*' but the source has none")
                return []
            return [(source, target)]
        stars = var.count("*")
        if tvar.count("*") != stars:
            self.err(entry, f"the source has {stars} '*' and the target "
                            f"{tvar.count('*')}: each '*' of the source must have one in "
                            "the target")
            return []
        rx = _pattern(var)
        component = self.components[comp]
        pairs = []
        for name in component.names("output"):
            m = rx.match(name)
            if m:
                pairs.append((f"{comp}.{name}", f"{tcomp}.{_substitute(tvar, m.groups())}"))
        if not pairs:
            self.err(entry, f"{source!r} matches no output of {comp} ({component.fmu.name})")
        return pairs

    def _check_connection(self, entry: str, source: str, target: str) -> bool:
        comp, var = split_name(source)
        tcomp, tvar = split_name(target)
        a, b = self.components[comp], self.components[tcomp]
        # a wildcard entry gets the concrete pair that failed
        concrete = f"{source!r} -> {target!r}" in entry
        label = entry if concrete else f"{entry} ({source} -> {target})"
        va, vb = a.variables.get(var), b.variables.get(tvar)
        ok = True
        if va is None:
            self.err(label, f"component {comp!r} ({a.fmu.name}) has no variable {var!r}"
                            f"{_suggest(var, a.names('output'))}")
            ok = False
        elif va.causality != "output":
            self.err(label, f"{source} is {'an' if va.causality[0] in 'aeio' else 'a'} "
                            f"{va.causality}: only outputs feed inputs")
            ok = False
        if vb is None:
            self.err(label, f"component {tcomp!r} ({b.fmu.name}) has no variable {tvar!r}"
                            f"{_suggest(tvar, b.names('input'))}")
            ok = False
        elif vb.causality != "input":
            self.err(label, f"{target} is {'an' if vb.causality[0] in 'aeio' else 'a'} "
                            f"{vb.causality}, not an input: only inputs can be driven")
            ok = False
        if not ok:
            return False
        if va.type != vb.type:
            self.err(label, f"type mismatch: {source} is {va.type}, {target} is {vb.type}")
            return False
        if va.type == "String":
            self.err(label, "String variables cannot be connected (set them as parameters)")
            return False
        ua, ub = variable_unit(va), variable_unit(vb)
        if not self._units_agree(ua, comp, ub, tcomp):
            self.err(label, f"unit mismatch: {source} is in {ua or '1'!r}, {target} in "
                            f"{ub or '1'!r}")
            return False
        return True

    def _units_agree(self, ua: str, comp_a: str | None, ub: str, comp_b: str) -> bool:
        if ua == ub:
            return True
        if comp_a is None or not ua or not ub:
            return False
        ba = _base_unit(self.components[comp_a].description, ua)
        bb = _base_unit(self.components[comp_b].description, ub)
        return ba is not None and ba == bb

    # ------------------------------------------------------------------------- drivers
    def _drivers(self, connections: list[Connection], signals: dict[str, Signal]) -> None:
        driver: dict[str, str] = {}
        for c in connections:
            self._drive(driver, c.target, f"{c.source} ({c.entry})")
        for s in signals.values():
            for t in s.targets:
                self._drive(driver, t, f"signal {s.name}")
        for comp in self.components.values():
            for v in comp.description.modelVariables:
                if v.causality != "input":
                    continue
                key = f"{comp.name}.{v.name}"
                if key not in driver and v.start is None and v.name not in comp.parameters:
                    self.err(comp.label, f"input {v.name} is not driven and has no start "
                                         "value: connect it, drive it with a signal, or set "
                                         "it under parameters")
                if key in driver and key in self.origin:
                    # the master overwrites a driven input before the first step: a --set
                    # on it would be ignored without a word
                    self.err(self.origin[key], f"input {key} is driven by {driver[key]}, "
                                               "which overwrites any value set on it; set "
                                               "what drives it, or remove that connection")

    def _drive(self, driver: dict[str, str], target: str, by: str) -> None:
        if target in driver:
            self.errors.append(f"{self.label}: {target}: input driven twice: by "
                               f"{driver[target]} and by {by}")
        else:
            driver[target] = by

    def _roles(self) -> None:
        roles_mod = None
        for comp in self.components.values():
            if comp.role is None:
                continue
            if roles_mod is None:
                from fmus.controllers import roles as roles_mod
            entry = f"{comp.label}.role"
            if comp.role not in roles_mod.ROLES:
                self.err(entry, f"unknown role {comp.role!r}; the roles are "
                                f"{', '.join(roles_mod.ROLES)}")
                continue
            need_in, need_out = roles_mod.role_interface(comp.role)
            have_in, have_out = set(comp.names("input")), set(comp.names("output"))
            missing = [f"input {n}" for n in sorted(need_in - have_in)]
            missing += [f"output {n}" for n in sorted(need_out - have_out)]
            if missing:
                report = fit_report(comp.name, comp.role, self._role_variables(
                    comp.role, None, (need_in, need_out)), comp.description, comp.fmu.name)
                self.err(entry, f"{comp.fmu.name} lacks the {comp.role} interface: "
                                f"missing {', '.join(missing)}; pair its variables with a "
                                f"map ([components.{comp.name}.map]):\n" + report)

    # ---------------------------------------------------------------------- experiment
    def _experiment(self, table: dict[str, Any]) -> tuple[float, float, float]:
        known = ("start_time", "stop_time", "step", "step_multiples")
        for key in table:
            if key not in known:
                self.err(f"experiment.{key}", f"unknown field{_suggest(key, list(known))}; "
                                              f"the fields are {', '.join(known)}")
        values = {}
        for key, default in (("start_time", 0.0), ("stop_time", None), ("step", None)):
            value = table.get(key, default)
            if value is None:
                self.err("experiment", f"needs {key}")
                value = math.nan
            elif not _is_number(value):
                self.err(f"experiment.{key}", f"must be a finite number, got {value!r}")
                value = math.nan
            values[key] = float(value)
        start, stop, h = values["start_time"], values["stop_time"], values["step"]
        if not math.isnan(h) and h <= 0:
            self.err("experiment.step", f"must be positive, got {h!r}")
        elif not (math.isnan(start) or math.isnan(stop) or math.isnan(h)):
            if stop <= start:
                self.err("experiment.stop_time", f"must be after start_time = {start}, got "
                                                 f"{stop}")
            elif not _is_multiple(stop - start, h):
                self.err("experiment", f"stop_time - start_time = {stop - start!r} s is not a "
                                       f"whole number of steps of {h!r} s")
        return start, stop, h

    def _algorithm(self, table: dict[str, Any]) -> tuple[str, list[str]]:
        for key in table:
            if key not in ("method", "order"):
                self.err(f"algorithm.{key}", "unknown field; the fields are method, order")
        method_raw = table.get("method", "gauss-seidel")
        method = ALGORITHMS.get(str(method_raw).lower())
        if method is None:
            self.err("algorithm.method", f"unknown method {method_raw!r}; use "
                                         "\"gauss-seidel\" or \"jacobi\"")
            method = "gauss-seidel"
        order_raw = table.get("order")
        names = list(self.components) + sorted(self.broken)
        if order_raw is None:
            return method, [n for n in self.components]
        if not (isinstance(order_raw, list) and all(isinstance(x, str) for x in order_raw)):
            self.err("algorithm.order", "must be a list of component names")
            return method, list(self.components)
        for n in order_raw:
            if n not in names:
                self.err("algorithm.order", f"no component named {n!r}{_suggest(n, names)}")
        dupes = sorted({n for n in order_raw if order_raw.count(n) > 1})
        if dupes:
            self.err("algorithm.order", f"lists {', '.join(dupes)} more than once")
        missing = [n for n in names if n not in order_raw]
        if missing:
            self.err("algorithm.order", f"does not list {', '.join(missing)}: the order must "
                                        "name every component once")
        return method, [n for n in order_raw if n in self.components]

    # ------------------------------------------------------------------------- record
    def recordable(self, name: str, signals: dict[str, Signal]) -> str | None:
        """Why `name` cannot be recorded, or None."""
        if name in signals:
            return None
        comp, var = split_name(name)
        if comp not in self.components:
            return f"no component or signal named {comp!r}" + _suggest(
                comp, list(self.components) + list(signals))
        component = self.components[comp]
        v = component.variables.get(var)
        if v is None:
            return (f"component {comp!r} ({component.fmu.name}) has no variable {var!r}"
                    f"{_suggest(var, list(component.variables))}")
        if v.causality not in ("output", "input"):
            return f"{name} is a {v.causality}; outputs, inputs and signals can be recorded"
        if v.type == "String":
            return f"{name} is a String; only numbers and booleans can be recorded"
        return None

    def _record(self, table: dict[str, Any], signals: dict[str, Signal],
                h: float) -> tuple[list[str], float]:
        for key in table:
            if key not in ("variables", "interval"):
                self.err(f"record.{key}", "unknown field; the fields are variables, interval")
        interval = table.get("interval")
        if interval is None:
            interval = h  # every step; a bad step is reported by _experiment
        elif not _is_number(interval) or interval <= 0:
            self.err("record.interval", f"must be a positive number, got {interval!r}")
            interval = h
        elif not math.isnan(h) and h > 0 and not _is_multiple(float(interval), h):
            self.err("record.interval", f"{interval!r} s is not a whole number of steps of "
                                        f"{h!r} s")
        variables = table.get("variables")
        names: list[str] = []
        if variables is None:
            for comp in self.components.values():
                names += [f"{comp.name}.{v.name}" for v in comp.description.modelVariables
                          if v.causality == "output" and v.type != "String"]
            return names, float(interval)
        if not (isinstance(variables, list) and all(isinstance(x, str) for x in variables)):
            self.err("record.variables", "must be a list of names (\"component.variable\" "
                                         "or a signal)")
            return names, float(interval)
        for item in variables:
            entry = f"record.variables {item!r}"
            if "*" in item:
                comp, var = split_name(item)
                if comp not in self.components:
                    if comp not in self.broken:
                        self.err(entry, f"no component named {comp!r}")
                    continue
                rx = _pattern(var)
                found = [f"{comp}.{v.name}" for v in self.components[comp].description
                         .modelVariables if v.causality in ("output", "input")
                         and v.type != "String" and rx.match(v.name)]
                if not found:
                    self.err(entry, "matches no output or input")
                names += [n for n in found if n not in names]
                continue
            if split_name(item)[0] in self.broken:
                continue
            problem = self.recordable(item, signals)
            if problem:
                self.err(entry, problem)
            elif item not in names:
                names.append(item)
        return names, float(interval)

    # ------------------------------------------------------------------------ metrics
    def _metrics(self, signals: dict[str, Signal]) -> tuple[dict[str, Any], dict[str, float]]:
        from .metrics import METRIC_OPTIONS, ROLES

        table = self.raw.get("metrics", {})
        if not isinstance(table, dict):
            self.err("metrics", "must be a table role = variable")
            return {}, {}
        roles: dict[str, Any] = {}
        options: dict[str, float] = {}
        for key, value in table.items():
            entry = f"metrics.{key}"
            if key in METRIC_OPTIONS:
                if not _is_number(value) or value < 0:
                    self.err(entry, f"must be a non-negative number, got {value!r}")
                else:
                    options[key] = float(value)
                continue
            if key not in ROLES:
                self.err(entry, f"unknown role{_suggest(key, list(ROLES))}; the roles are "
                                f"{', '.join(ROLES)} and the options "
                                f"{', '.join(METRIC_OPTIONS)}")
                continue
            if _is_number(value) and key.endswith("_ref"):
                roles[key] = float(value)
                continue
            names = value if isinstance(value, list) else [value]
            if not names or not all(isinstance(n, str) for n in names):
                self.err(entry, "must be a variable name, a list of them"
                                + (", or a number" if key.endswith("_ref") else ""))
                continue
            good = True
            for n in names:
                if split_name(n)[0] in self.broken:
                    good = False
                    continue
                problem = self.recordable(n, signals)
                if problem:
                    self.err(entry, problem)
                    good = False
            if good:
                roles[key] = value
        return roles, options


def _type_problem(v: ScalarVariable, value: Any) -> str | None:
    kind = v.type
    if kind == "Real":
        if not _is_number(value):
            return f"{v.name} is Real: expected a finite number, got {value!r}"
    elif kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not (
                isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            return f"{v.name} is {kind}: expected an integer, got {value!r}"
    elif kind == "Boolean":
        if not isinstance(value, bool):
            return f"{v.name} is Boolean: expected true or false, got {value!r}"
    elif kind == "String":
        if not isinstance(value, str):
            return f"{v.name} is a String: expected a quoted string, got {value!r}"
    return None
