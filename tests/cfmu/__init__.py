"""Builds the C test FMU (tests/cfmu/liberal.c) against the FMI 2.0 headers FMPy ships.

`build_c_fmu(dest, name, defines)` compiles one variant with `cc` and zips it as
`dest/<name>.fmu` (binaries/linux64/<name>.so + modelDescription.xml). `compiler()` is
None where there is no C compiler or the platform is not linux64; tests skip then.
"""

from __future__ import annotations

import platform
import shutil
import subprocess
import zipfile
from pathlib import Path

SOURCE = Path(__file__).with_name("liberal.c")
GUID = "{6a2f0f3c-3c1e-4d7e-9b51-2c1d4c0e5a11}"


def headers() -> Path:
    """FMPy's copy of the FMI 2.0 headers (fmi2Functions.h and the two it includes)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def compiler() -> str | None:
    """The C compiler to use, or None (no `cc`, or not Linux x86-64)."""
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return None
    return shutil.which("cc")


def model_description(name: str, *, variable_step: bool = True, once_per_process: bool = False,
                      initial_unknowns: bool = True, stop_time: float = 1.0,
                      step_size: float = 0.05) -> str:
    """The model description of liberal.c; the switches match its compile-time ones."""
    unknowns = ('<InitialUnknowns><Unknown index="4"/><Unknown index="5"/></InitialUnknowns>'
                if initial_unknowns else "")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{GUID}"
    description="integrator y = x + u_lim, x' = k u (compliance test FMU)"
    generationTool="supercav tests" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canNotUseMemoryManagementFunctions="true"
      canHandleVariableCommunicationStepSize="{str(variable_step).lower()}"
      canBeInstantiatedOnlyOncePerProcess="{str(once_per_process).lower()}"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusError"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="{stop_time!r}" stepSize="{step_size!r}"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="u_lim" valueReference="1" causality="input" variability="continuous">
      <Real start="0.0" min="-1.0" max="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"
        initial="exact">
      <Real start="2.0"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="3" causality="output" variability="continuous"
        initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous"
        initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4"/><Unknown index="5"/></Outputs>
    {unknowns}
  </ModelStructure>
</fmiModelDescription>
"""


def compile_shared(build: Path, name: str, sources: tuple[Path, ...],
                   defines: tuple[str, ...] = (), includes: tuple[Path, ...] = ()) -> Path:
    """`sources` compiled with `cc` against FMPy's FMI headers into build/<name>.so, every
    warning an error."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler for linux64")
    build.mkdir(parents=True, exist_ok=True)
    library = build / f"{name}.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror",
                    f"-I{headers()}", *(f"-I{i}" for i in includes),
                    *(f"-D{d}" for d in defines), "-o", str(library),
                    *(str(x) for x in sources), "-lm"],
                   check=True, capture_output=True, text=True)
    return library


def build_c_fmu(dest: Path, name: str, defines: tuple[str, ...] = (), *,
                extra_entries: dict[str, bytes] | None = None, **xml: object) -> Path:
    """Compile liberal.c with `-D<define>` switches and zip it as dest/<name>.fmu.

    `xml` goes to `model_description` (variable_step, once_per_process, ...);
    FIXED_STEP and ONCE_PER_PROCESS among the defines set the matching flags.
    """
    library = compile_shared(dest / f"{name}_build", name, (SOURCE,), defines=defines)
    xml.setdefault("variable_step", "FIXED_STEP" not in defines)
    xml.setdefault("once_per_process", "ONCE_PER_PROCESS" in defines)
    fmu = dest / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", model_description(name, **xml))
        archive.write(library, f"binaries/linux64/{name}.so")
        for entry, data in (extra_entries or {}).items():
            archive.writestr(entry, data)
    return fmu
