"""Export a system as an SSP 1.0 archive (SystemStructure.ssd plus the FMUs in resources/).

What SSP 1.0 holds and what it cannot:
- components (source="resources/X.fmu"), their connectors (kind and type, with units:
  every output, the connected inputs, the parameters the system sets),
  the connections, parameter values (inline ParameterSets or, with `parameters="ssv"`, one
  .ssv file per component) and the DefaultExperiment (start and stop time) map directly.
  Every component's parameter set has the one name PARAMETER_SET, because a tool that
  selects parameter sets by name (ecos: `--parameterSet initial`) applies only the sets
  of that name. The same values, named "component.variable", are also in
  SYSTEM_PARAMETERS (resources/system.parameters.ssv), for tools that take one parameter
  set for the whole system instead of reading the bindings (FMPy's `simulate_ssp`:
  `parameter_set=read_ssv(ssp, resource=SYSTEM_PARAMETERS)`);
- command signals are computed by the master, not by an FMU, and SSP 1.0 has no way to
  describe them: an input driven by a signal is left unconnected and gets the signal's
  value at the start time as its start value (a parameter binding), with a warning. A
  tool running the SSP therefore sees constant commands;
- a mapped component (cosim.mapping) is exported with its FMU's own names and units: each
  connection to or from a mapped variable carries the conversion as an
  ssc:LinearTransformation (end = factor * start + offset), and the start values that
  stand in for signals are converted, so another tool moves the same values;
- the communication step, the algorithm, the order and the step multiples have no SSP 1.0
  element either: they are kept in an annotation (type "org.supercav.cosim") that other
  tools ignore (libcosim and ecos step every FMU at once from the previous step's values,
  i.e. Jacobi, every FMU at the tool's step), with a warning for each that is lost. What
  is recorded and the metrics are not exported.
"""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
import zipfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from .files import atomic_write
from .system import System, split_name, variable_unit

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ANNOTATION_TYPE = "org.supercav.cosim"
PARAMETER_SET = "initial"
"""The name of every component's parameter set (what `ecos --parameterSet` selects)."""
SYSTEM_PARAMETERS = "resources/system.parameters.ssv"
"""Every parameter value of the system, named "component.variable", in one set."""
_SUPERCAV_NS = "urn:supercav:cosim"
for _prefix, _uri in {**NS, "sc": _SUPERCAV_NS}.items():
    ET.register_namespace(_prefix, _uri)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix] if prefix != 'sc' else _SUPERCAV_NS}}}{tag}"


def _literal(kind: str, value: Any) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Real":
        return repr(float(value))
    if kind in ("Integer", "Enumeration"):
        return str(int(value))
    return str(value)


def _type_element(parent: ET.Element, prefix: str, kind: str, unit: str = "",
                  value: Any = None) -> ET.Element:
    tag = "Integer" if kind == "Enumeration" else kind
    attrs: dict[str, str] = {}
    if value is not None:
        attrs["value"] = _literal(kind, value)
    if kind == "Real" and unit:
        attrs["unit"] = unit
    return ET.SubElement(parent, _q(prefix, tag), attrs)


def _parameter_set(name: str, values: list[tuple[str, str, Any, str]]) -> ET.Element:
    pset = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(pset, _q("ssv", "Parameters"))
    for var, kind, value, unit in values:
        p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": var})
        _type_element(p, "ssv", kind, unit, value)
    return pset


def _xml_bytes(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def export_ssp(system: System, out_path: str | Path, parameters: str = "inline") -> list[str]:
    """Write `system` as an SSP archive at `out_path`; returns the warnings (also lossy
    parts such as signals replaced by start values)."""
    if parameters not in ("inline", "ssv"):
        raise ValueError(f"parameters must be 'inline' or 'ssv', got {parameters!r}")
    out_path = Path(out_path)
    warnings: list[str] = []
    signal_of: dict[str, Any] = {t: s for s in system.signals.values() for t in s.targets}
    for s in system.signals.values():
        warnings.append(f"signal {s.name} ({s.kind}) is not an FMU: "
                        f"{', '.join(s.targets)} left unconnected, start value "
                        f"{s.value_at(system.start_time):g} (its value at t = "
                        f"{system.start_time:g} s)")
    multirate = {n: c.step_multiple for n, c in system.components.items() if c.step_multiple > 1}
    if multirate:
        warnings.append("step multiples (" + ", ".join(f"{n}: {m}" for n, m in multirate.items())
                        + ") have no SSP 1.0 element: kept only in the supercav annotation; "
                        "other tools step these components at every communication step")
    if system.algorithm != "jacobi":
        warnings.append(f"the algorithm ({system.algorithm}, order "
                        f"{' -> '.join(system.order)}) has no SSP 1.0 element: kept only in "
                        "the supercav annotation; libcosim and ecos step every component "
                        "from the previous step's values (Jacobi)")
    everything: list[tuple[str, str, Any, str]] = []

    # one copy of each FMU file; two different files with one name get the component's
    sources: dict[Path, str] = {}
    used: set[str] = set()
    for name in system.order:
        fmu = system.components[name].fmu.resolve()
        if fmu in sources:
            continue
        target = fmu.name if fmu.name not in used else f"{name}_{fmu.name}"
        used.add(target)
        sources[fmu] = f"resources/{target}"

    root = ET.Element(_q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": system.name, "generationTool": "supercav",
        "generationDateAndTime": datetime.now(timezone.utc).replace(microsecond=0)
        .isoformat().replace("+00:00", "Z")})
    if system.description:
        root.set("description", system.description)
    sys_el = ET.SubElement(root, _q("ssd", "System"), {"name": system.name})
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    ssv_files: dict[str, bytes] = {}
    connected = {c.target for c in system.connections} | {c.source for c in system.connections}
    units_used: dict[str, Any] = {}

    for name in system.order:
        comp = system.components[name]
        el = ET.SubElement(elements, _q("ssd", "Component"), {
            "name": name, "type": "application/x-fmu-sharedlibrary",
            "source": sources[comp.fmu.resolve()]})
        connectors = ET.SubElement(el, _q("ssd", "Connectors"))
        values: list[tuple[str, str, Any, str]] = []
        own = {v.valueReference: v for v in comp.fmu_description.modelVariables}
        for v in comp.description.modelVariables:
            full = f"{name}.{v.name}"
            unit = variable_unit(v)
            if comp.map is not None and v.name in comp.map.maps:
                # the FMU's own name and unit; the value converted into them
                fmu_var = comp.map.maps[v.name].var
                unit = variable_unit(own.get(v.valueReference, v))
                if v.causality == "input" and full in signal_of:
                    values.append((fmu_var, v.type, _coerce(v.type, comp.map.to_fmu(
                        v.name, signal_of[full].value_at(system.start_time))[1]), unit))
                elif v.name in comp.parameters:
                    values.append((fmu_var, v.type, comp.map.to_fmu(
                        v.name, comp.parameters[v.name])[1], unit))
                if v.causality == "output" or full in connected:
                    c = ET.SubElement(connectors, _q("ssd", "Connector"),
                                      {"name": fmu_var, "kind": v.causality})
                    _type_element(c, "ssc", v.type, unit)
                    for u in comp.fmu_description.unitDefinitions:
                        if u.name == unit:
                            units_used.setdefault(unit, u.baseUnit)
                continue
            kind: str | None = None
            # every output, but only connected inputs: a tool may set an unconnected
            # input connector (FMPy's simulate_ssp sets them to 0), which would override
            # the start value that stands in for a signal
            if v.causality == "output" or full in connected:
                kind = v.causality
            elif v.causality == "parameter" and v.name in comp.parameters:
                kind = "parameter"
            if v.causality == "input" and full in signal_of:
                values.append((v.name, v.type, _coerce(v.type, signal_of[full].value_at(
                    system.start_time)), unit))
            elif v.name in comp.parameters:
                values.append((v.name, v.type, comp.parameters[v.name], unit))
            if kind is None:
                continue
            c = ET.SubElement(connectors, _q("ssd", "Connector"), {"name": v.name,
                                                                  "kind": kind})
            _type_element(c, "ssc", v.type, unit)
            if unit:
                for u in comp.description.unitDefinitions:
                    if u.name == unit:
                        units_used.setdefault(unit, u.baseUnit)
        if not len(connectors):
            el.remove(connectors)
        if values:
            bindings = ET.SubElement(el, _q("ssd", "ParameterBindings"))
            everything.extend((f"{name}.{var}", kind, value, unit)
                              for var, kind, value, unit in values)
            if parameters == "inline":
                binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
                pv = ET.SubElement(binding, _q("ssd", "ParameterValues"))
                pv.append(_parameter_set(PARAMETER_SET, values))
            else:
                source = f"resources/{name}.ssv"
                ET.SubElement(bindings, _q("ssd", "ParameterBinding"), {"source": source})
                ssv_files[source] = _xml_bytes(_parameter_set(PARAMETER_SET, values))

    if system.connections:
        conns = ET.SubElement(sys_el, _q("ssd", "Connections"))
        for c in system.connections:
            (sc, sv), (tc, tv) = split_name(c.source), split_name(c.target)
            (sv, sg, so), (tv, tg, to) = (_fmu_side(system, sc, sv),
                                          _fmu_side(system, tc, tv))
            conn = ET.SubElement(conns, _q("ssd", "Connection"), {
                "startElement": sc, "startConnector": sv, "endElement": tc,
                "endConnector": tv})
            # role value = g * FMU value + o on each side: end = factor * start + offset
            factor, offset = sg / tg, (so - to) / tg
            if factor != 1.0 or offset != 0.0:
                ET.SubElement(conn, _q("ssc", "LinearTransformation"), {
                    "factor": repr(factor), "offset": repr(offset)})

    if units_used:
        units = ET.SubElement(root, _q("ssd", "Units"))
        for unit, base in sorted(units_used.items()):
            u = ET.SubElement(units, _q("ssc", "Unit"), {"name": unit})
            attrs = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd",
                                                        "rad") if getattr(base, k, 0)}
            if base is not None and base.factor != 1.0:
                attrs["factor"] = repr(base.factor)
            if base is not None and base.offset != 0.0:
                attrs["offset"] = repr(base.offset)
            ET.SubElement(u, _q("ssc", "BaseUnit"), attrs)
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), {
        "startTime": repr(system.start_time), "stopTime": repr(system.stop_time)})
    annotations = ET.SubElement(root, _q("ssd", "Annotations"))
    ann = ET.SubElement(annotations, _q("ssc", "Annotation"), {"type": ANNOTATION_TYPE})
    master = ET.SubElement(ann, _q("sc", "Master"), {
        "algorithm": system.algorithm, "stepSize": repr(system.step),
        "order": " ".join(system.order)})
    for n, m in multirate.items():
        ET.SubElement(master, _q("sc", "StepMultiple"), {"component": n, "multiple": str(m)})

    ssd = _xml_bytes(root)
    ssv_files[SYSTEM_PARAMETERS] = _xml_bytes(_parameter_set(PARAMETER_SET, everything))

    def write(handle: Any) -> None:
        with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("SystemStructure.ssd", ssd)
            for fmu, arcname in sources.items():
                with open(fmu, "rb") as src, archive.open(arcname, "w") as dst:
                    shutil.copyfileobj(src, dst, 1 << 20)
            for arcname, data in ssv_files.items():
                archive.writestr(arcname, data)

    atomic_write(out_path, write, binary=True)
    return warnings


def _fmu_side(system: System, comp: str, var: str) -> tuple[str, float, float]:
    """(the FMU's own name, gain, offset) of a connection end: role = gain * FMU + offset."""
    cmap = system.components[comp].map
    m = cmap.maps.get(var) if cmap is not None else None
    return (var, 1.0, 0.0) if m is None else (m.var, m.gain, m.offset)


def _coerce(kind: str, value: float) -> Any:
    if kind == "Boolean":
        return value != 0.0
    if kind in ("Integer", "Enumeration"):
        return int(round(value))
    return value
