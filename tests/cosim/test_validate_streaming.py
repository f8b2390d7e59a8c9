"""`supercav validate` reports each check as it finishes, not an FMU's lines at the end."""

from __future__ import annotations

from cosim.validate import check_fmu


def test_each_result_is_handed_on_as_soon_as_it_is_known(fmu_dir) -> None:
    seen = []
    results = check_fmu(fmu_dir / "TestGain.fmu", on_result=seen.append)
    assert len(seen) == len(results) > 3
    assert {(r.check, r.result) for r in seen} == {(r.check, r.result) for r in results}
    # the description's checks come first, before any check that needs a child process
    assert [r.check for r in seen[:2]] == ["validate", "archive"]
