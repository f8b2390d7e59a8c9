"""Variable maps: an FMU with its own names, units and signs playing a component's role.

A component's map pairs each of its role variables (the names the system file, the
connections, the recording and the metrics use, in the role's units) with one variable of
the FMU, and an affine conversion between them:

    role value = gain * factor * FMU value + offset

`factor` converts the FMU's unit into the role's (rad <-> deg, m <-> mm, kg/s <-> g/s, ...,
from UNITS or from the FMUs' unit definitions), `gain` (a sign, say) and `offset` are the
map's own, in the role's units. An input is set to (role value - offset) / (gain * factor).

The system sees a mapped FMU through `mapped_description`: a copy of its model description
in which every mapped variable carries the role's name and unit (start, min and max
converted), so everything that checks or records names works unchanged; the master applies
the conversions at the component's set and get (`ComponentMap.arrays`), and the SSP export
writes them as ssc:LinearTransformation on the connections.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from dataclasses import dataclass
from typing import Any

from fmpy.model_description import ModelDescription, ScalarVariable

MAP_KEYS = ("var", "unit", "gain", "offset", "sign")

UNITS: dict[str, tuple[str, float]] = {
    # unit: (dimension, factor to the dimension's SI unit)
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "rad/s": ("angular rate", 1.0), "deg/s": ("angular rate", math.pi / 180.0),
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "km": ("length", 1e3),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1.0 / 3.6), "mm/s": ("speed", 1e-3),
    "kg/s": ("mass flow", 1.0), "g/s": ("mass flow", 1e-3),
    "kg": ("mass", 1.0), "g": ("mass", 1e-3),
    "s": ("time", 1.0), "ms": ("time", 1e-3),
    "N": ("force", 1.0), "kN": ("force", 1e3),
    "N.m": ("moment", 1.0), "N*m": ("moment", 1.0),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3), "bar": ("pressure", 1e5),
}
"""The units a map converts between without the FMUs' unit definitions."""


class MappingError(ValueError):
    """A map entry is malformed or does not fit the FMU; the message says which and why."""


@dataclass(frozen=True)
class VariableMap:
    """One role variable played by one FMU variable: role = gain * fmu + offset."""

    role: str
    var: str
    gain: float = 1.0
    offset: float = 0.0
    unit: str = ""  # the FMU variable's unit, as stated or declared ('' none)

    def to_role(self, fmu_value: float) -> float:
        return self.gain * fmu_value + self.offset

    def to_fmu(self, role_value: float) -> float:
        return (role_value - self.offset) / self.gain

    @property
    def identity(self) -> bool:
        return self.gain == 1.0 and self.offset == 0.0 and self.role == self.var


def dimension(unit: str) -> str | None:
    """The dimension of a unit of UNITS ('angle', ...), 'dimensionless' for '' and '1'."""
    if unit in ("", "1"):
        return "dimensionless"
    entry = UNITS.get(unit)
    return entry[0] if entry else None


def _base_factor(md: ModelDescription | None, unit: str) -> tuple[tuple, float, float] | None:
    """(SI exponents, factor, offset) of a unit from an FMU's unit definitions."""
    if md is None:
        return None
    for u in md.unitDefinitions:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            return ((b.kg, b.m, b.s, b.A, b.K, b.mol, b.cd, b.rad), b.factor, b.offset)
    return None


def unit_conversion(fmu_unit: str, role_unit: str, fmu_md: ModelDescription | None = None,
                    role_md: ModelDescription | None = None) -> tuple[float, float]:
    """(factor, offset) with role value = factor * FMU value + offset; MappingError when the
    two units are of different dimensions or unknown."""
    if fmu_unit in ("", "1"):
        fmu_unit = ""
    if role_unit in ("", "1"):
        role_unit = ""
    if fmu_unit == role_unit:
        return 1.0, 0.0
    a, b = _base_factor(fmu_md, fmu_unit), _base_factor(role_md, role_unit)
    if a is not None and b is not None and a[0] == b[0]:
        # SI value = factor * value + offset on both sides
        return a[1] / b[1], (a[2] - b[2]) / b[1]
    ua, ub = UNITS.get(fmu_unit), UNITS.get(role_unit)
    if ua is None or ub is None:
        unknown = fmu_unit if ua is None else role_unit
        raise MappingError(f"unit {unknown or '1'!r} is not one the map converts "
                           f"({', '.join(UNITS)}); state gain (and offset) instead")
    if ua[0] != ub[0]:
        raise MappingError(f"cannot convert {fmu_unit!r} ({ua[0]}) to {role_unit!r} "
                           f"({ub[0]})")
    return ua[1] / ub[1], 0.0


def _number(entry: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MappingError(f"{entry}: {key} must be a finite number, got {value!r}")
    return float(value)


def parse_entry(entry: str, role: str, spec: Any) -> dict[str, Any]:
    """One entry of a [components.X.map] table: "var" or {var=, unit=, gain=, offset=,
    sign=}, checked for form only; returns the table with var always present."""
    if isinstance(spec, str):
        spec = {"var": spec}
    if not isinstance(spec, dict):
        raise MappingError(f"{entry}: must be the FMU's variable name or a table "
                           "{ var = \"...\", unit = \"deg\", gain = -1.0, offset = 0.0 }")
    for key in spec:
        if key not in MAP_KEYS:
            close = difflib.get_close_matches(key, MAP_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise MappingError(f"{entry}: unknown field {key!r}{hint}; the fields are "
                               f"{', '.join(MAP_KEYS)}")
    out = dict(spec)
    out.setdefault("var", role)
    if not isinstance(out["var"], str) or not out["var"]:
        raise MappingError(f"{entry}: var must be the FMU's variable name")
    if "unit" in out and not isinstance(out["unit"], str):
        raise MappingError(f"{entry}: unit must be a string such as \"deg\"")
    for key in ("gain", "offset"):
        if key in out:
            out[key] = _number(entry, key, out[key])
    if "gain" in out and out["gain"] == 0.0:
        raise MappingError(f"{entry}: gain must not be 0")
    if "sign" in out and out["sign"] not in (1, -1):
        raise MappingError(f"{entry}: sign must be 1 or -1, got {out['sign']!r}")
    return out


_OPTION = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)\.([^=]+)=(.+)$")


def parse_option(text: str) -> tuple[str, str, dict[str, Any]]:
    """--map comp.role_var=fmu_var[:unit][:gain=G][:offset=O][:sign=-1] ->
    (comp, role_var, entry table)."""
    m = _OPTION.match(text.strip())
    if not m:
        raise MappingError(f"--map {text}: expected component.role_variable=fmu_variable"
                           "[:unit][:gain=G][:offset=O][:sign=-1]")
    comp, role, rest = m.group(1), m.group(2).strip(), m.group(3).strip()
    var, *fields = rest.split(":")
    spec: dict[str, Any] = {"var": var.strip()}
    for field_ in fields:
        key, sep, value = field_.partition("=")
        key = key.strip()
        if not sep:
            spec["unit"] = key
            continue
        try:
            spec[key] = float(value) if key != "unit" else value.strip()
        except ValueError:
            raise MappingError(f"--map {text}: {key}={value!r} is not a number") from None
        if key == "sign":
            spec[key] = int(spec[key])
    return comp, role, parse_entry(f"--map {text}", role, spec)


def variable_unit(v: ScalarVariable) -> str:
    unit = v.unit
    if unit is None and v.declaredType is not None:
        unit = getattr(v.declaredType, "unit", None)
    return "" if unit in (None, "1") else unit


@dataclass
class ComponentMap:
    """The maps of one component, by role name."""

    maps: dict[str, VariableMap]

    def by_var(self) -> dict[str, VariableMap]:
        return {m.var: m for m in self.maps.values()}

    def to_fmu(self, role_name: str, value: Any) -> tuple[str, Any]:
        """(FMU variable name, value in the FMU's units) for a role name."""
        m = self.maps.get(role_name)
        if m is None:
            return role_name, value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return m.var, m.to_fmu(float(value))
        return m.var, value

    def fmu_name(self, role_name: str) -> str:
        m = self.maps.get(role_name)
        return m.var if m is not None else role_name

    def arrays(self, role_names: list[str]) -> tuple[list[float], list[float]] | None:
        """Gains and offsets (role = gain * fmu + offset) for these names in order, None
        when none of them is converted (a pure renaming costs the loop nothing)."""
        gains, offsets = [], []
        for name in role_names:
            m = self.maps.get(name)
            gains.append(m.gain if m else 1.0)
            offsets.append(m.offset if m else 0.0)
        if all(g == 1.0 for g in gains) and all(o == 0.0 for o in offsets):
            return None
        return gains, offsets


def build_map(entries: dict[str, dict[str, Any]], md: ModelDescription,
              role_units: dict[str, str], role_md: ModelDescription | None = None,
              label: str = "map") -> tuple[ComponentMap, list[str]]:
    """Check the entries against the FMU `md` and the role's units; (map, problems)."""
    problems: list[str] = []
    variables = {v.name: v for v in md.modelVariables}
    maps: dict[str, VariableMap] = {}
    used: dict[str, str] = {}
    for role, spec in entries.items():
        entry = f"{label}.{role}"
        var = spec["var"]
        v = variables.get(var)
        if v is None:
            io = [n for n, x in variables.items() if x.causality in ("input", "output")]
            close = difflib.get_close_matches(var, io, n=1)
            problems.append(f"{entry}: the FMU has no variable {var!r}"
                            + (f" (did you mean {close[0]!r}?)" if close else ""))
            continue
        if v.causality not in ("input", "output"):
            problems.append(f"{entry}: {var} is a {v.causality}; a map pairs inputs and "
                            "outputs (parameters keep the FMU's names)")
            continue
        if var in used:
            problems.append(f"{entry}: {var} already plays {used[var]}")
            continue
        other = variables.get(role)
        if (other is not None and role != var and other.causality in ("input", "output")
                and role not in {e["var"] for e in entries.values()}):
            problems.append(f"{entry}: the FMU has its own {other.causality} {role!r}; "
                            "map that one too, or leave this role to it")
            continue
        used[var] = role
        declared = variable_unit(v)
        stated = spec.get("unit")
        fmu_unit = stated if stated is not None else declared
        role_unit = role_units.get(role, "")
        if stated and role not in role_units:
            problems.append(f"{entry}: {role} has no unit of the component's own to "
                            f"convert {stated!r} into (no role gives it one): state gain and "
                            "offset instead")
            continue
        if role not in role_units or not fmu_unit:
            # a variable outside the role (the map only renames), or an FMU that declares
            # no unit and none is stated: taken to be in the role's unit
            role_unit = fmu_unit = fmu_unit or role_unit
        try:
            factor, offset = unit_conversion(fmu_unit, role_unit, md, role_md)
        except MappingError as err:
            problems.append(f"{entry}: {err}")
            continue
        if v.type != "Real" and v.type != "Float64" and (factor != 1.0 or offset != 0.0
                                                         or "gain" in spec or "offset" in spec):
            problems.append(f"{entry}: {var} is {v.type}; only Real variables are converted")
            continue
        gain = float(spec.get("gain", 1.0)) * float(spec.get("sign", 1))
        maps[role] = VariableMap(role=role, var=var, gain=gain * factor,
                                 offset=gain * offset + float(spec.get("offset", 0.0)),
                                 unit=fmu_unit)
    return ComponentMap(maps), problems


def _convert_bound(value: Any, m: VariableMap) -> Any:
    if value is None:
        return None
    try:
        return repr(m.to_role(float(value)))
    except (TypeError, ValueError):
        return value


def mapped_description(md: ModelDescription, cmap: ComponentMap,
                       role_units: dict[str, str]) -> ModelDescription:
    """A copy of `md` in which each mapped variable has its role's name and unit."""
    out = copy.deepcopy(md)
    by_var = cmap.by_var()
    for v in out.modelVariables:
        m = by_var.get(v.name)
        if m is None:
            continue
        v.name = m.role
        v.unit = role_units.get(m.role, m.unit) or None
        v.declaredType = None
        if v.start is not None and v.type in ("Real", "Float64"):
            v.start = repr(m.to_role(float(v.start)))
        lo, hi = _convert_bound(v.min, m), _convert_bound(v.max, m)
        v.min, v.max = (hi, lo) if m.gain < 0 else (lo, hi)
    return out


# ------------------------------------------------------------------------ the role check
def _score(role: tuple[str, str, str], v: ScalarVariable) -> float:
    """How likely FMU variable `v` plays role variable (name, causality, unit)."""
    name, causality, unit = role
    if v.causality != causality:
        return 0.0
    if v.type not in ("Real", "Float64", "Float32"):
        return 0.0  # the role variables are Real
    score = 1.0
    have = variable_unit(v)
    declared = v.unit if v.unit is not None else getattr(v.declaredType, "unit", None)
    ours = dimension(unit) if unit else None
    theirs = dimension(have) if have else ("dimensionless" if declared == "1" else None)
    if have == unit:
        score += 1.0
    elif ours is not None and ours == theirs:
        score += 0.8
    elif ours is not None and theirs is not None:
        return 0.0  # both declared, of different dimensions: no conversion pairs them
    elif have and unit:
        score -= 0.5
    tail = name.rsplit(".", 1)[-1].lower()
    other = v.name.rsplit(".", 1)[-1].lower()
    score += difflib.SequenceMatcher(None, tail, other).ratio()
    if tail in other or other in tail:
        score += 0.5
    if "ref" in tail and ("ref" in other or "cmd" in other or "set" in other):
        score += 0.7
    return score


def likely_pairing(role_vars: list[tuple[str, str, str]],
                   md: ModelDescription) -> dict[str, ScalarVariable | None]:
    """The likeliest FMU variable for each role variable (name, causality, unit): the best
    scores first, each FMU variable used once; None where nothing of that causality is left."""
    candidates = [v for v in md.modelVariables if v.causality in ("input", "output")]
    scored = sorted(((_score(r, v), i, r[0], v) for i, r in enumerate(role_vars)
                     for v in candidates if _score(r, v) > 0.0), key=lambda x: (-x[0], x[1]))
    pairing: dict[str, ScalarVariable | None] = {r[0]: None for r in role_vars}
    taken: set[str] = set()
    for _, _i, role, v in scored:
        if pairing[role] is None and v.name not in taken:
            pairing[role] = v
            taken.add(v.name)
    return pairing


def fit_report(comp: str, role: str, role_vars: list[tuple[str, str, str]],
               md: ModelDescription, fmu_name: str, shown: int = 12) -> str:
    """What the role needs beside what the FMU offers, the likeliest pairing and a map
    block to paste; at most `shown` rows of each."""
    pairing = likely_pairing(role_vars, md)
    needs = (f"role {role!r} needs" if not role.startswith("its ")
             else f"{comp} needs ({role})")
    lines = [f"{needs:35}likeliest in {fmu_name}"]
    for name, causality, unit in role_vars[:shown]:
        v = pairing[name]
        guess = (f"{v.name} [{variable_unit(v) or '1'}]" if v is not None
                 else f"(no {causality} of a convertible unit)")
        lines.append(f"  {causality:6} {name + ' [' + (unit or '1') + ']':26} {guess}")
    if len(role_vars) > shown:
        lines.append(f"  ... and {len(role_vars) - shown} more")
    ios = [v for v in md.modelVariables if v.causality in ("input", "output")]
    paired = {v.name for v in pairing.values() if v is not None}
    rest = [f"{v.causality} {v.name} [{variable_unit(v) or '1'}]" for v in ios
            if v.name not in paired]
    if rest:
        few = 4
        more = f" and {len(rest) - few} more" if len(rest) > few else ""
        lines.append(f"  unpaired in the FMU: {', '.join(rest[:few])}{more}")
    lines.append("a map to start from (check each pairing; declared units convert by "
                 "themselves, state unit = \"deg\" where the FMU declares none, gain = -1.0 "
                 "where its sign is the opposite):")
    lines.append(f"[components.{comp}.map]")
    for name, _causality, _unit in role_vars:
        v = pairing[name]
        if v is None:
            lines.append(f"# {name} = {{ var = \"?\" }}")
            continue
        fields = [f'var = "{v.name}"']
        key = f'"{name}"' if "." in name or "[" in name else name
        lines.append(f"{key} = {{ {', '.join(fields)} }}")
    return "\n".join(lines)
