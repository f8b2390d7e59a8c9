"""Swapping a component's FMU for another with the same interface."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from cosim.master import simulate
from cosim.system import SystemFileError, load_system

from .conftest import write_system
from .fakes import role_variables, write_description_fmu


def test_swap_for_an_fmu_with_the_same_interface(chain, fmu_dir, tmp_path):
    copy = tmp_path / "OtherGain.fmu"
    shutil.copy(fmu_dir / "TestGain.fmu", copy)
    system = load_system(chain(), fmu_dir=fmu_dir, swaps={"gain": str(copy)})
    assert system.components["gain"].fmu == copy
    assert system.components["gain"].parameters == {"k": 3.0}  # kept: the new FMU has k
    assert system.notes == []
    r = simulate(system)
    assert r.ok and r["gain.y"][0] == pytest.approx(3.0)


def test_swap_names_missing_and_extra_variables(chain, fmu_dir):
    with pytest.raises(SystemFileError) as info:
        load_system(chain(), fmu_dir=fmu_dir, swaps=["gain=TestIntegrator.fmu"])
    (e,) = info.value.errors
    assert "--swap gain=TestIntegrator.fmu" in e
    assert "TestIntegrator.fmu does not fit component 'gain' (its connections)" in e
    assert "missing output y" in e and "it has output x instead" in e


def test_swap_drops_parameters_and_records_the_new_fmu_lacks(chain, fmu_dir):
    path = chain(extra="""
        [components.integ.parameters]
        x0 = 1.0
        """)
    # the integrator only has its input connected, so a gain fits there
    system = load_system(path, fmu_dir=fmu_dir, swaps={"integ": "TestGain.fmu"})
    assert system.components["integ"].parameters == {}
    notes = " ".join(system.notes)
    assert "dropped parameter x0 (= 1.0): TestGain.fmu has none" in notes
    assert "not recording integ.x" in notes
    assert "integ.x" not in system.record
    r = simulate(system)
    np.testing.assert_allclose(r["gain.y"], r["source.y"] * 3.0)


def test_swap_within_a_role(tmp_path):
    folder = tmp_path / "fmus"
    write_description_fmu(folder / "PitchA.fmu", "PitchA", role_variables("pitch"))
    write_description_fmu(folder / "PitchB.fmu", "PitchB", role_variables("pitch", [
        ("eso.z1", "output", "Real", "rad", None)]))
    write_description_fmu(folder / "NotPitch.fmu", "NotPitch", [
        v for v in role_variables("pitch") if v[0] != "omega_z"])
    path = write_system(tmp_path, """
        [components.pitch]
        fmu = "PitchA.fmu"
        role = "pitch"

        [signals.cmd]
        kind = "sine"
        amplitude = 0.02
        frequency = 1.0
        unit = "rad"
        targets = "pitch.theta_ref"

        [experiment]
        stop_time = 1.0
        step = 0.001
        """)
    system = load_system(path, fmu_dir=folder, swaps={"pitch": "PitchB.fmu"})
    assert system.components["pitch"].fmu.name == "PitchB.fmu"
    with pytest.raises(SystemFileError) as info:
        load_system(path, fmu_dir=folder, swaps={"pitch": "NotPitch.fmu"})
    (e,) = info.value.errors
    assert "(role 'pitch')" in e and "missing input omega_z" in e


def test_swap_errors(chain, fmu_dir):
    with pytest.raises(SystemFileError, match="no component named 'gian'"):
        load_system(chain(), fmu_dir=fmu_dir, swaps={"gian": "TestGain.fmu"})
    with pytest.raises(SystemFileError, match="FMU not found"):
        load_system(chain(), fmu_dir=fmu_dir, swaps={"gain": "Nothing.fmu"})
    with pytest.raises(SystemFileError, match="expected component=FILE.fmu"):
        load_system(chain(), fmu_dir=fmu_dir, swaps=["gain"])
