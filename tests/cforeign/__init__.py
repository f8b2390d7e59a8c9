"""Controller FMUs this project did not generate: hand-written C against the FMI headers
FMPy ships, with their own names, units and sign conventions (for variable maps).

`build_pitch2(dest, units=True)` compiles pitch2.c with `cc` and zips it as
dest/ForeignPitch.fmu (FMI 2.0); `build_pitch3(dest)` compiles pitch3.c as
dest/ForeignPitch3.fmu (FMI 3.0). The compiler and headers come from tests/cfmu; tests skip
where `compiler()` is None.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

from tests.cfmu import compile_shared

HERE = Path(__file__).resolve().parent
DEG = 180.0 / math.pi
PARAMETERS = (("Kp", 4, "1", 0.35), ("Ki", 5, "1/s", 0.275), ("Kd", 6, "s", 0.0),
              ("rudder_max", 7, "deg", 0.35 * DEG), ("rudder_rate", 8, "deg/s", 20.0 * DEG))
"""(name, value reference, unit, start): the law of PitchPID, in degrees"""


def _compile(dest: Path, name: str, sources: tuple[str, ...], xml: str,
             fmi3: bool = False) -> Path:
    library = compile_shared(dest / f"{name}_build", name,
                             tuple(HERE / x for x in sources), includes=(HERE,))
    fmu = dest / f"{name}.fmu"
    platform_dir = "x86_64-linux" if fmi3 else "linux64"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", xml)
        archive.write(library, f"binaries/{platform_dir}/{name}.so")
    return fmu


def pitch2_description(name: str = "ForeignPitch", units: bool = True) -> str:
    def unit(u: str) -> str:
        return f' unit="{u}"' if units and u != "1" else ""

    definitions = ("""
  <UnitDefinitions>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg/s"><BaseUnit rad="1" s="-1" factor="0.017453292519943295"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>""" if units else "")
    params = "\n".join(
        f'    <ScalarVariable name="{n}" valueReference="{vr}" causality="parameter" '
        f'variability="fixed" initial="exact"><Real start="{start!r}"{unit(u)}/>'
        f"</ScalarVariable>" for n, vr, u, start in PARAMETERS)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}"
    guid="{{3d0c57a8-2f4b-4f8e-9a61-7b6f1c2e9d40}}"
    description="hand-written PI pitch controller in degrees, rudder positive nose down"
    generationTool="hand-written C" variableNamingConvention="flat"
    numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"
      canNotUseMemoryManagementFunctions="true"/>{definitions}
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="ref_deg" valueReference="0" causality="input"
        variability="continuous"><Real start="0.0"{unit("deg")}/></ScalarVariable>
    <ScalarVariable name="pitch_deg" valueReference="1" causality="input"
        variability="continuous"><Real start="0.0"{unit("deg")}/></ScalarVariable>
    <ScalarVariable name="q_dps" valueReference="2" causality="input"
        variability="continuous"><Real start="0.0"{unit("deg/s")}/></ScalarVariable>
    <ScalarVariable name="rudder" valueReference="3" causality="output"
        variability="continuous" initial="exact"><Real start="0.0"{unit("deg")}/>
    </ScalarVariable>
{params}
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies="1 2 3"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def build_pitch2(dest: Path, units: bool = True, name: str = "ForeignPitch") -> Path:
    """The FMI 2.0 C controller; `units` False leaves every unit undeclared."""
    return _compile(dest, name, ("pitch2.c",), pitch2_description(name, units))


def pitch3_description(name: str = "ForeignPitch3") -> str:
    params = "\n".join(
        f'    <Float64 name="{n}" valueReference="{vr}" causality="parameter" '
        f'variability="fixed" start="{start!r}"' + (f' unit="{u}"' if u != "1" else "")
        + "/>" for n, vr, u, start in PARAMETERS)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}"
    instantiationToken="{{8b1e2c44-5d0f-4a37-9e62-1f3a7c9d2b51}}"
    description="hand-written PI pitch controller in degrees, rudder positive nose down"
    generationTool="hand-written C" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg/s"><BaseUnit rad="1" s="-1" factor="0.017453292519943295"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="100" causality="independent"
        variability="continuous" unit="s"/>
    <Float64 name="ref_deg" valueReference="0" causality="input" variability="continuous"
        start="0.0" unit="deg"/>
    <Float64 name="pitch_deg" valueReference="1" causality="input" variability="continuous"
        start="0.0" unit="deg"/>
    <Float64 name="q_dps" valueReference="2" causality="input" variability="continuous"
        start="0.0" unit="deg/s"/>
    <Float64 name="rudder" valueReference="3" causality="output" variability="continuous"
        unit="deg"/>
{params}
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3" dependencies="0 1 2"/>
    <InitialUnknown valueReference="3"/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_pitch3(dest: Path, name: str = "ForeignPitch3") -> Path:
    """The FMI 3.0 C controller (the same law, names and units as build_pitch2's)."""
    return _compile(dest, name, ("pitch3.c", "pitch3_stubs.c"), pitch3_description(name),
                    fmi3=True)
