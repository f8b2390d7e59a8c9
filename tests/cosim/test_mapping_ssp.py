"""A mapped component in the SSP export: its own names, the conversions on the
connections (ssc:LinearTransformation), the signal start values in its units."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import pytest

from cosim.ssp import NS, export_ssp
from cosim.system import SystemFileError, load_system

from .fakes import write_description_fmu

DEG = 180.0 / math.pi


@pytest.fixture
def folder(tmp_path):
    write_description_fmu(tmp_path / "Plant.fmu", "Plant", [
        ("theta", "output", "Real", "rad", None), ("omega", "output", "Real", "rad/s", None),
        ("delta", "input", "Real", "rad", 0.0)])
    write_description_fmu(tmp_path / "Foreign.fmu", "Foreign", [
        ("ref", "input", "Real", "", 0.0), ("pitch_v", "input", "Real", "", 0.0),
        ("q", "input", "Real", "", 0.0), ("rudder", "output", "Real", "", None)])
    return tmp_path


def _system(map_: dict) -> dict:
    return {"name": "mapped",
            "components": {"plant": {"fmu": "Plant.fmu"},
                           "ctrl": {"fmu": "Foreign.fmu", "role": "pitch", "map": map_}},
            "connections": {"plant.theta": "ctrl.theta", "plant.omega": "ctrl.omega_z",
                            "ctrl.delta_h": "plant.delta"},
            "signals": {"cmd": {"kind": "constant", "value": 0.1, "unit": "rad",
                                "targets": "ctrl.theta_ref"}},
            "experiment": {"stop_time": 1.0, "step": 0.01}}


MAP = {"theta_ref": {"var": "ref", "unit": "deg"}, "theta": {"var": "pitch_v", "unit": "deg"},
       "omega_z": {"var": "q", "unit": "deg/s", "offset": 0.5},
       "delta_h": {"var": "rudder", "unit": "deg", "sign": -1}}


def test_the_export_carries_the_conversions(folder, tmp_path):
    system = load_system(_system(MAP), fmu_dir=folder)
    assert system.unit_of("ctrl.theta_ref") == "rad"
    path = tmp_path / "m.ssp"
    export_ssp(system, path)
    root = ET.fromstring(zipfile.ZipFile(path).read("SystemStructure.ssd"))
    conns = {(c.get("startConnector"), c.get("endConnector")): c
             for c in root.iter(f"{{{NS['ssd']}}}Connection")}
    assert set(conns) == {("theta", "pitch_v"), ("omega", "q"), ("rudder", "delta")}

    def transform(key):
        t = conns[key].find(f"{{{NS['ssc']}}}LinearTransformation")
        return float(t.get("factor")), float(t.get("offset"))

    # FMU input = (role - offset) / gain: the plant's rad into the controller's deg
    assert transform(("theta", "pitch_v")) == (pytest.approx(DEG), 0.0)
    factor, offset = transform(("omega", "q"))
    assert factor == pytest.approx(DEG) and offset == pytest.approx(-0.5 * DEG)
    # role = gain * FMU: the controller's deg, sign reversed, into the plant's rad
    assert transform(("rudder", "delta")) == (pytest.approx(-1 / DEG), 0.0)
    connectors = {c.get("name") for c in root.iter(f"{{{NS['ssd']}}}Connector")}
    assert {"ref", "pitch_v", "q", "rudder"} & connectors == {"pitch_v", "q", "rudder"}
    assert not {"theta_ref", "delta_h", "omega_z"} & connectors
    # the signal's start value, in the FMU's degrees, under the FMU's own name
    values = {p.get("name"): float(p[0].get("value"))
              for p in root.iter(f"{{{NS['ssv']}}}Parameter")}
    assert values["ref"] == pytest.approx(0.1 * DEG)


def test_a_stated_unit_needs_a_unit_to_convert_into(folder):
    system = _system({"theta_ref": "ref"})
    system["components"]["plant"]["map"] = {"delta": {"var": "delta", "unit": "deg"}}
    with pytest.raises(SystemFileError, match="no unit of the component's own"):
        load_system(system, fmu_dir=folder)
