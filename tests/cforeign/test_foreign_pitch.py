"""A pitch controller from another tool (hand-written C, FMI 2.0: its own names, degrees,
the rudder's sign reversed) swapped into depth-dqn-pid through a variable map.

It implements PitchPID's law (pid_law.h), so with the map the closed loop must be the
PitchPID run to round-off: degrees in and out cost a few ulps, which the stable loop does
not grow past 1e-9 in 1 s. Without the map the swap is refused with the role check's table
and a map to paste.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.master import simulate
from cosim.ssp import export_ssp
from cosim.system import SystemFileError, load_system
from tests.cfmu import compiler
from tests.cforeign import build_pitch2

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="needs a C compiler (cc) on Linux x86-64")

STOP = 1.0
MAP = ["pitch.theta_ref=ref_deg", "pitch.theta=pitch_deg", "pitch.omega_z=q_dps",
       "pitch.delta_h=rudder:sign=-1"]
"""the declared units (deg, deg/s) convert by themselves; the sign is the map's"""
TOL = 1e-9


@pytest.fixture(scope="module")
def foreign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_pitch2(tmp_path_factory.mktemp("foreign"))


@pytest.fixture(scope="module")
def reference(fmu_dir: Path):
    result = simulate(load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=STOP),
                      progress=False)
    assert result.ok, result.message
    return result


def test_the_mapped_c_controller_reproduces_pitch_pid(fmu_dir, foreign, reference):
    system = load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=STOP,
                         swaps={"pitch": str(foreign)}, maps=MAP)
    pitch = system.components["pitch"]
    assert pitch.fmu == foreign and pitch.map is not None
    assert pitch.map.maps["delta_h"].gain == pytest.approx(-math.pi / 180)
    result = simulate(system, progress=False)
    assert result.ok, result.message
    # the recorded names stay the role's, in the role's units
    assert result.units["pitch.theta_ref"] == "rad"
    for name in reference.names:
        np.testing.assert_allclose(result[name], reference[name], rtol=TOL, atol=TOL * 1e-3,
                                   err_msg=name)
    ours, theirs = result.metrics(), reference.metrics()
    assert ours.keys() == theirs.keys()
    for key, value in theirs.items():
        if isinstance(value, float):
            assert ours[key] == pytest.approx(value, rel=TOL, abs=1e-12), key
        else:
            assert ours[key] == value, key
    # not void: the rudder moved, and the C controller's sign is the opposite
    assert np.abs(result["vehicle.delta_h"]).max() > 1e-3


def test_without_the_map_the_swap_shows_the_pairing(fmu_dir, foreign, capsys):
    with pytest.raises(SystemFileError) as info:
        load_system("depth-dqn-pid", fmu_dir=fmu_dir, swaps={"pitch": str(foreign)})
    (error,) = info.value.errors
    assert "does not fit component 'pitch' (role 'pitch')" in error
    table, block = error.split("[components.pitch.map]")
    # the role's variables beside the FMU's, with units, paired by causality and name
    assert "input  theta_ref [rad]" in table and "ref_deg [deg]" in table
    assert "output delta_h [rad]" in table and "rudder [deg]" in table
    for line in ('theta_ref = { var = "ref_deg" }', 'theta = { var = "pitch_deg" }',
                 'omega_z = { var = "q_dps" }', 'delta_h = { var = "rudder" }'):
        assert line in block
    # the CLI prints the table as a table
    assert main(["run", "depth-dqn-pid", "--fmu-dir", str(fmu_dir), "--stop-time", "0.01",
                 "--swap", f"pitch={foreign}"]) == 1
    err = capsys.readouterr().err
    assert "\n[components.pitch.map]\n" in err


def test_the_file_map_and_undeclared_units(fmu_dir, tmp_path, reference):
    """The same controller declaring no units: the map states them (and the sign)."""
    bare = build_pitch2(tmp_path, units=False)
    maps = {"pitch": {"theta_ref": {"var": "ref_deg", "unit": "deg"},
                      "theta": {"var": "pitch_deg", "unit": "deg"},
                      "omega_z": {"var": "q_dps", "unit": "deg/s"},
                      "delta_h": {"var": "rudder", "unit": "deg", "gain": -1.0}}}
    system = load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=0.1,
                         swaps={"pitch": str(bare)}, maps=maps)
    result = simulate(system, progress=False)
    n = len(result.time)
    np.testing.assert_allclose(result["vehicle.depth"], reference["vehicle.depth"][:n],
                               rtol=TOL, atol=1e-12)
    # the wrong sign is a different run: the map is what makes it right
    maps["pitch"]["delta_h"].pop("gain")
    wrong = simulate(load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=0.1,
                                 swaps={"pitch": str(bare)}, maps=maps), progress=False)
    assert np.abs(wrong["vehicle.delta_h"][-1] - result["vehicle.delta_h"][-1]) > 1e-4


def _libcosim_reason() -> str | None:
    if importlib.util.find_spec("libcosimpy") is None:
        if sys.version_info < (3, 11):
            return "libcosimpy 0.0.6 has no wheel for Python 3.10 (the test extra skips it there)"
        return "libcosimpy is not installed (pip install -e \".[test]\")"
    return None


_CHILD = """
import sys, numpy as np
from cosim.crosstool import run_ssp_libcosim
got = run_ssp_libcosim(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[5:])
np.savez(sys.argv[4], **got)
"""


@pytest.mark.skipif(_libcosim_reason() is not None, reason=str(_libcosim_reason()))
def test_the_exported_ssp_carries_the_maps_to_libcosim(fmu_dir, foreign, tmp_path):
    # SSP 1.0 has no step multiple: every component at every 1 ms step, whatever the
    # scenario file's own step
    system = load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=STOP, step=1e-3,
                         output_interval=1e-3, algorithm="jacobi",
                         swaps={"pitch": str(foreign)}, maps=MAP)
    for comp in system.components.values():
        comp.step_multiple = 1
    path = tmp_path / "mapped.ssp"
    export_ssp(system, path)
    import zipfile

    ssd = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    assert 'endConnector="ref_deg"' in ssd and 'startConnector="rudder"' in ssd
    assert ssd.count("<ssc:LinearTransformation") == 4
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "libcosim.npz"
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), repr(STOP),
                           repr(system.step), str(out), "vehicle.depth"], cwd=root,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with np.load(out) as data:
        depth = data["vehicle.depth"]
    result = simulate(system, progress=False)
    assert result.ok, result.message
    assert depth[-1] == pytest.approx(result["vehicle.depth"][-1], rel=0.01)
    assert depth[-1] > 0.5  # the vehicle went down


def _declared(fmu: Path, mapped: bool) -> dict:
    component = {"fmu": str(fmu), "role": "pitch"}
    if mapped:
        component["map"] = {"theta_ref": {"var": "ref_deg"}, "theta": "pitch_deg",
                            "omega_z": "q_dps", "delta_h": {"var": "rudder", "sign": -1}}
    return {"name": "pitch-alone", "components": {"pitch": component},
            "signals": {"cmd": {"kind": "constant", "value": 0.01, "unit": "rad",
                                "targets": "pitch.theta_ref"}},
            "experiment": {"stop_time": 0.01, "step": 1e-3},
            "record": {"variables": ["pitch.delta_h", "pitch.theta_ref"]}}


def test_a_declared_component_with_a_file_map(foreign):
    result = simulate(load_system(_declared(foreign, mapped=True)), progress=False)
    assert result.ok, result.message
    assert result.units == {"pitch.delta_h": "rad", "pitch.theta_ref": "rad"}
    # PitchPID's law on a constant error of 0.01 rad: kp e + ki e t, positive nose up
    expected = 0.35 * 0.01 + 0.275 * 0.01 * result.time
    np.testing.assert_allclose(result["pitch.delta_h"][1:], expected[1:], rtol=1e-12)
    with pytest.raises(SystemFileError) as info:
        load_system(_declared(foreign, mapped=False))
    (error,) = [e for e in info.value.errors if "lacks the pitch interface" in e]
    assert "[components.pitch.map]" in error and 'omega_z = { var = "q_dps" }' in error
