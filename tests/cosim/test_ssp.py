"""SSP export, read back (and schema-checked) by FMPy."""

from __future__ import annotations

import zipfile

from fmpy.ssp.ssd import read_ssd

from cosim.ssp import export_ssp
from cosim.system import load_system

from .conftest import write_system

SYSTEM = """
name = "chain"

[components.source]
fmu = "TestSource.fmu"
parameters = { offset = 1.0, amplitude = 2.0, frequency = 0.5 }

[components.gain]
fmu = "TestGain.fmu"
parameters = { k = 3.0 }

[components.integ]
fmu = "TestIntegrator.fmu"

[connections]
"source.y" = "gain.u"

[signals.bias]
kind = "sine"
offset = 0.5
amplitude = 1.0
frequency = 2.0
targets = "integ.u"

[experiment]
stop_time = 1.0
step = 0.01
"""


def system_with_signal(tmp_path, fmu_dir):
    return load_system(write_system(tmp_path, SYSTEM), fmu_dir=fmu_dir)


def test_export_inline_parameters(chain, fmu_dir, tmp_path):
    system = system_with_signal(tmp_path, fmu_dir)
    out = tmp_path / "chain.ssp"
    warnings = export_ssp(system, out)
    assert any("signal bias" in w and "start value 0.5" in w for w in warnings)
    ssd = read_ssd(str(out))  # validates against the SSP 1.0 schema
    components = {c.name: c for c in ssd.system.elements}
    assert set(components) == {"source", "gain", "integ"}
    assert components["gain"].source == "resources/TestGain.fmu"
    conns = [(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections]
    assert conns == [("source", "y", "gain", "u")]
    kinds = {(c.name, c.kind) for c in components["gain"].connectors}
    assert kinds == {("u", "input"), ("y", "output"), ("k", "parameter")}
    params = {p.name: p.value for b in components["integ"].parameterBindings
              for s in b.parameterValues for p in s.parameters}
    assert params == {"u": "0.5"}  # the signal at t = 0 as a start value
    source_params = {p.name: p.value for b in components["source"].parameterBindings
                     for s in b.parameterValues for p in s.parameters}
    assert source_params == {"offset": "1.0", "amplitude": "2.0", "frequency": "0.5"}
    with zipfile.ZipFile(out) as archive:
        names = set(archive.namelist())
        assert {"SystemStructure.ssd", "resources/TestSource.fmu", "resources/TestGain.fmu",
                "resources/TestIntegrator.fmu"} <= names
        assert archive.read("resources/TestGain.fmu") == (fmu_dir / "TestGain.fmu").read_bytes()
        ssd_text = archive.read("SystemStructure.ssd").decode()
    assert 'startTime="0.0"' in ssd_text and 'stopTime="1.0"' in ssd_text
    assert "org.supercav.cosim" in ssd_text and 'algorithm="gauss-seidel"' in ssd_text


def test_export_ssv_parameters(chain, fmu_dir, tmp_path):
    system = load_system(chain(), fmu_dir=fmu_dir)
    out = tmp_path / "chain_ssv.ssp"
    warnings = export_ssp(system, out, parameters="ssv")
    # no signal, no step multiple: only the algorithm, which SSP 1.0 cannot hold
    assert len(warnings) == 1 and "gauss-seidel" in warnings[0] and "Jacobi" in warnings[0]
    ssd = read_ssd(str(out))  # reads and validates the .ssv files too
    gain = next(c for c in ssd.system.elements if c.name == "gain")
    (binding,) = gain.parameterBindings
    assert binding.source == "resources/gain.ssv"
    assert [(p.name, p.type, p.value) for p in binding.parameterValues[0].parameters] == [
        ("k", "Real", "3.0")]
