"""An FMI 3.0 controller (hand-written C against FMPy's FMI 3.0 headers: the law, names,
degrees and reversed sign of pitch2.c) in depth-dqn-pid with FMI 2.0 FMUs around it, and
through `supercav validate`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.system import load_system
from cosim.validate import check_fmu
from tests.cfmu import compiler
from tests.cforeign import build_pitch3

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="needs a C compiler (cc) on Linux x86-64")

STOP = 0.5
MAP = ["pitch.theta_ref=ref_deg", "pitch.theta=pitch_deg", "pitch.omega_z=q_dps",
       "pitch.delta_h=rudder:sign=-1"]


@pytest.fixture(scope="module")
def fmi3_pitch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_pitch3(tmp_path_factory.mktemp("fmi3"))


def test_an_fmi3_controller_runs_among_fmi2_fmus(fmu_dir, fmi3_pitch):
    reference = simulate(load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=STOP),
                         progress=False)
    system = load_system("depth-dqn-pid", fmu_dir=fmu_dir, stop_time=STOP,
                         swaps={"pitch": str(fmi3_pitch)}, maps=MAP)
    versions = {c.description.fmiVersion for c in system.components.values()}
    assert versions == {"2.0", "3.0"}
    result = simulate(system, progress=False)
    assert result.ok, result.message
    for name in reference.names:
        np.testing.assert_allclose(result[name], reference[name], rtol=1e-9, atol=1e-12,
                                   err_msg=name)
    assert np.abs(result["vehicle.delta_h"]).max() > 1e-3


def test_an_fmi3_controller_passes_validate(fmi3_pitch):
    results = {r.check: r for r in check_fmu(fmi3_pitch)}
    errors = [r for r in results.values() if r.result == "fail" and r.severity == "error"]
    assert errors == []
    for check in ("validate", "archive", "sequence", "instances", "init-outputs"):
        assert results[check].result == "pass", (check, results[check].detail)
    # what is not checked for FMI 3.0 says so
    assert "FMI 3.0" in results["state"].detail
