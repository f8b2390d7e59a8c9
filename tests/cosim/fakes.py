"""FMUs for the master's tests that the catalog does not build.

- `write_description_fmu`: an archive holding only a modelDescription.xml. The system loader
  reads nothing else, so it checks wiring, units and types against the interface contract
  (docs of the Vehicle and Cavity) before those FMUs exist. It cannot run.
- `build_logic_fmu`: a real pythonfmu FMU with Integer and Boolean inputs and outputs (the
  test FMUs are Real only), to exercise the master's non-Real path.
"""

from __future__ import annotations

import textwrap
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "rad": {"rad": 1},
         "rad/s": {"rad": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
         "N.m": {"kg": 1, "m": 2, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2},
         "kg/s": {"kg": 1, "s": -1}, "kg": {"kg": 1}, "m3": {"m": 3},
         "m3/s": {"m": 3, "s": -1}, "s": {"s": 1}, "rad/s2": {"rad": 1, "s": -2}}

# (name, causality, type, unit, start)
Variable = tuple[str, str, str, str, object]


def write_description_fmu(path: Path, model_name: str, variables: list[Variable]) -> Path:
    units = sorted({u for _, _, t, u, _ in variables if t == "Real" and u})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{model_name}" '
             f'guid="{{{uuid.uuid4()}}}" variableNamingConvention="structured">',
             f'  <CoSimulation modelIdentifier="{model_name}"/>']
    if units:
        lines.append("  <UnitDefinitions>")
        for u in units:
            base = " ".join(f'{k}="{v}"' for k, v in UNITS[u].items())
            lines.append(f'    <Unit name="{u}"><BaseUnit {base}/></Unit>')
        lines.append("  </UnitDefinitions>")
    lines.append("  <ModelVariables>")
    outputs = []
    for i, (name, causality, kind, unit, start) in enumerate(variables):
        variability = "continuous" if kind == "Real" and causality != "parameter" else (
            "fixed" if causality == "parameter" else "discrete")
        attrs = []
        if kind == "Real" and unit:
            attrs.append(f'unit="{unit}"')
        if causality in ("input", "parameter") and start is not None:
            value = str(start).lower() if isinstance(start, bool) else str(start)
            attrs.append(f"start={quoteattr(value)}")
        if causality == "output":
            outputs.append(i + 1)
        lines.append(f'    <ScalarVariable name={quoteattr(name)} valueReference="{i}" '
                     f'causality="{causality}" variability="{variability}">'
                     f'<{kind} {" ".join(attrs)}/></ScalarVariable>')
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    if outputs:
        lines.append("    <Outputs>" + "".join(f'<Unknown index="{i}" dependencies=""/>'
                                               for i in outputs) + "</Outputs>")
        lines.append("    <InitialUnknowns>" + "".join(f'<Unknown index="{i}"/>'
                                                       for i in outputs)
                     + "</InitialUnknowns>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", "\n".join(lines) + "\n")
    return path


def _xyz(prefix: str, causality: str, unit: str) -> list[Variable]:
    return [(f"{prefix}.{c}", causality, "Real", unit, 0.0) for c in "xyz"]


STATION_INPUTS = (("radius", "m"), ("radius_rate", "m/s"), ("offset.y", "m"),
                  ("offset.z", "m"), ("axis_velocity.y", "m/s"), ("axis_velocity.z", "m/s"))


def vehicle_variables(stations: int = 20) -> list[Variable]:
    v: list[Variable] = [("delta_h", "input", "Real", "rad", 0.0),
                         ("delta_v", "input", "Real", "rad", 0.0),
                         ("sigma", "input", "Real", "", 0.05)]
    for k in range(1, stations + 1):
        v += [(f"station[{k}].{n}", "input", "Real", u, 0.0) for n, u in STATION_INPUTS]
    v += _xyz("position", "output", "m")
    v += [("depth", "output", "Real", "m", None), ("depth_rate", "output", "Real", "m/s", None)]
    v += [(f"attitude.{a}", "output", "Real", "rad", None) for a in ("phi", "theta", "psi")]
    v += _xyz("velocity", "output", "m/s") + _xyz("velocity_launch", "output", "m/s")
    v += _xyz("omega", "output", "rad/s")
    v += [("alpha", "output", "Real", "rad", None), ("beta", "output", "Real", "rad", None),
          ("speed", "output", "Real", "m/s", None)]
    v += (_xyz("cavitator.position", "output", "m") + _xyz("cavitator.velocity", "output", "m/s")
          + _xyz("cavitator.force", "output", "N") + _xyz("planing.force", "output", "N")
          + _xyz("planing.moment", "output", "N.m"))
    v += [("planing.wetted_sections", "output", "Integer", "", None)]
    v += [(f"section[{k}].immersion", "output", "Real", "m", None)
          for k in range(1, stations + 1)]
    v += _xyz("force", "output", "N") + _xyz("moment", "output", "N.m")
    v += [("planing_law", "parameter", "String", "", "logvinovich")]
    return v


def cavity_variables(stations: int = 20) -> list[Variable]:
    v: list[Variable] = (_xyz("cavitator.position", "input", "m")
                         + _xyz("cavitator.velocity", "input", "m/s"))
    v += [(f"attitude.{a}", "input", "Real", "rad", 0.0) for a in ("phi", "theta", "psi")]
    v += _xyz("cavitator.force", "input", "N")
    v += [("ventilation.mass_flow", "input", "Real", "kg/s", 0.0),
          ("ambient_pressure.override", "input", "Real", "Pa", 101000.0),
          ("ambient_pressure.use_override", "input", "Boolean", "", False)]
    v += [(n, "output", "Real", u, None) for n, u in (
        ("cavity.length", "m"), ("cavity.max_diameter", "m"), ("cavity.volume", "m3"),
        ("cavity.pressure", "Pa"), ("cavity.gas_mass", "kg"), ("sigma.cavity", ""),
        ("sigma.vapour", ""), ("leakage.volume_flow", "m3/s"), ("leakage.mass_flow", "kg/s"))]
    v += [("cavity.regime", "output", "Integer", "", None),
          ("cavity.collapsed", "output", "Boolean", "", None)]
    for k in range(1, stations + 1):
        v += [(f"station[{k}].{n}", "output", "Real", u, None) for n, u in STATION_INPUTS]
    return v


def role_variables(role: str, extra: list[Variable] | None = None) -> list[Variable]:
    from fmus.controllers.roles import ROLES

    inputs, outputs = ROLES[role]
    v: list[Variable] = []
    for var in (*inputs, *outputs):
        for name in var.names():
            unit = "" if var.unit == "1" else var.unit
            v.append((name, var.causality, "Real", unit,
                      var.start if var.causality == "input" else None))
    return v + (extra or [])


CONTRACT = {
    "Vehicle.fmu": lambda: vehicle_variables(),
    "Cavity.fmu": lambda: cavity_variables(),
    "DepthLoop.fmu": lambda: role_variables("depth"),
    "PitchADRC.fmu": lambda: role_variables("pitch", [
        (n, "output", "Real", u, None) for n, u in (("eso.z1", "rad"), ("eso.z2", "rad/s"),
                                                    ("eso.z3", "rad/s2"), ("td.v1", "rad"),
                                                    ("td.v2", "rad/s"))]),
    "PitchPID.fmu": lambda: role_variables("pitch"),
    "VentilationDQN.fmu": lambda: role_variables("ventilation", [
        ("dqn.action", "output", "Integer", "", None)]),
    "VentilationPI.fmu": lambda: role_variables("ventilation", [
        ("pi.integral", "output", "Real", "", None)]),
    "VentilationConstant.fmu": lambda: role_variables("ventilation", [
        ("mass_flow", "parameter", "Real", "kg/s", 0.0005)]),
    "SpeedHold.fmu": lambda: role_variables("speed", [
        ("thrust_command", "output", "Real", "N", None)]),
    "HeadingADRC.fmu": lambda: role_variables("heading"),
    "HeadingPID.fmu": lambda: role_variables("heading"),
    "HeadingGuidance.fmu": lambda: role_variables("guidance"),
}


LOGIC_SCRIPT = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

D = Fmi2Variability.discrete


class {name}(Fmi2Slave):
    """Integer and Boolean I/O: doubled = 2 count, negated = not flag, y = +-x."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.count = 0
        self.flag = False
        self.x = 0.0
        self.doubled = 0
        self.negated = True
        self.y = 0.0
        self.register_variable(Integer("count", causality=Fmi2Causality.input,
                                               variability=D))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.input,
                                               variability=D))
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        self.register_variable(Integer("doubled", causality=Fmi2Causality.output,
                                               variability=D))
        self.register_variable(Boolean("negated", causality=Fmi2Causality.output,
                                               variability=D))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.doubled = 2 * self.count
        self.negated = not self.flag
        self.y = self.x if self.flag else -self.x
        return True
'''


def build_logic_fmu(out_dir: Path, name: str = "CosimTestLogic") -> Path:
    from pythonfmu import FmuBuilder

    script = out_dir / f"{name.lower()}_{uuid.uuid4().hex[:8]}.py"
    script.write_text(textwrap.dedent(LOGIC_SCRIPT.format(name=name)))
    return Path(FmuBuilder.build_FMU(script, dest=out_dir / f"{name}.fmu"))
