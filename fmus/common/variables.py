"""Declaring FMU variables once, in a table.

A `Var` names one scalar or a family of scalars (`size` for `station[{}].radius`,
`components` for `position.{}` with x, y, z). The FMU base expands the table into FMI
scalar variables and keeps their values in flat storage; the model description, the
interface docs and the input checks all come from the same table.
"""

from __future__ import annotations

from dataclasses import dataclass

CAUSALITIES = ("parameter", "input", "output", "local")

# SI base-unit exponents (kg, m, s, K, rad) of every unit the project uses, for the
# UnitDefinitions element of the model description.
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "K": {"K": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m3/s": {"m": 3, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "kg/s": {"kg": 1, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Pa/s": {"kg": 1, "m": -1, "s": -3},
    "kg/m3": {"kg": 1, "m": -3},
    "J/(kg.K)": {"m": 2, "s": -2, "K": -1},
    "rad/m": {"rad": 1, "m": -1},
    "rad/(m.s)": {"rad": 1, "m": -1, "s": -1},
    "rad.s/m": {"rad": 1, "s": 1, "m": -1},
    "kg/(s.m)": {"kg": 1, "s": -1, "m": -1},
    "kg/(s2.m)": {"kg": 1, "s": -2, "m": -1},
}
DIMENSIONLESS = "1"


@dataclass(frozen=True)
class Var:
    """One row of an FMU's variable table.

    `start` fixes the FMI type: float Real, int Integer, bool Boolean, str String.
    `min`/`max` are checked on inputs at every step and on parameters at initialisation.
    """

    name: str
    causality: str
    unit: str = DIMENSIONLESS
    description: str = ""
    start: float | int | bool | str | tuple = 0.0
    min: float | None = None
    max: float | None = None
    variability: str | None = None
    size: int = 0
    components: str | tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.unit != DIMENSIONLESS and self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in the unit table")
        if (self.size or self.components) and "{}" not in self.name:
            raise ValueError(f"{self.name}: an array variable needs a '{{}}' in its name")

    @property
    def starts(self) -> tuple:
        """One start value per scalar (`start` may be a tuple for an array row)."""
        n = len(self.names())
        if isinstance(self.start, tuple):
            if len(self.start) != n:
                raise ValueError(f"{self.name}: {len(self.start)} start values for {n} scalars")
            return self.start
        return (self.start,) * n

    @property
    def fmi_type(self) -> str:
        first = self.start[0] if isinstance(self.start, tuple) else self.start
        if isinstance(first, bool):
            return "Boolean"
        if isinstance(first, int):
            return "Integer"
        if isinstance(first, str):
            return "String"
        return "Real"

    @property
    def fmi_variability(self) -> str:
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.fmi_type == "Real" else "discrete"

    def names(self) -> list[str]:
        """The scalar names this row stands for, in value-reference order."""
        if self.size:
            return [self.name.format(k) for k in range(1, self.size + 1)]
        if self.components:
            return [self.name.format(c) for c in self.components]
        return [self.name]


def vector(name: str, causality: str, unit: str, description: str, **kw) -> Var:
    """A 3-vector `name.x`, `name.y`, `name.z`."""
    return Var(name + ".{}", causality, unit, description, components="xyz", **kw)
