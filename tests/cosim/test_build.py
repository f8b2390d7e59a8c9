"""Building FMUs: idempotent, stamped, one private bundle per FMU, docs current."""

from __future__ import annotations

import zipfile

from fmpy import read_model_description

from cosim import interfaces
from cosim.build import build_fmu, source_hash
from cosim.catalog import CATALOG, spec


def test_rebuild_is_a_no_op_and_guid_is_stable(tmp_path):
    item = spec("TestGain")
    first = build_fmu(item, tmp_path)
    guid = read_model_description(str(first.path)).guid
    second = build_fmu(item, tmp_path)
    assert first.rebuilt and not second.rebuilt
    forced = build_fmu(item, tmp_path, force=True)
    assert forced.rebuilt
    assert read_model_description(str(forced.path)).guid == guid


def test_fmu_bundles_the_package_under_its_own_entry_script(tmp_path):
    item = spec("TestIntegrator")
    path = build_fmu(item, tmp_path).path
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        module = archive.read("resources/slavemodule.txt").decode().strip()
    assert module == f"supercav_testintegrator_{source_hash(item)}"
    assert f"resources/{module}.py" in names
    assert "resources/supercav_fmus/common/fmu_base.py" in names
    assert not any("__pycache__" in n for n in names)


def test_interfaces_doc_is_current():
    assert interfaces.DOC_PATH.read_text() == interfaces.render(), (
        "docs/interfaces.md is stale: run `python -m cosim.interfaces`")


def test_catalog_names_are_unique():
    names = [s.name for s in CATALOG]
    assert len(names) == len(set(names))
