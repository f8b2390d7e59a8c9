"""The validator judges by FMI 2.0: no error on an FMU that follows the standard while
taking every liberty it allows, and each error check catches an FMU that breaks its rule.

The FMUs are one C source (tests/cfmu/liberal.c) compiled with `cc` against FMPy's copy
of the FMI 2.0 headers, with compile-time switches; see tests/cfmu/__init__.py.
"""

from __future__ import annotations

import json
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from cosim import validate
from cosim.validate import SPECS, CheckOptions, CheckResult, check_fmu, summarize, validate_paths
from tests.cfmu import build_c_fmu, compiler

# the leak violation: 1 MB per instance gives +30 MB over 30 cycles against a 10 MB bound
OPTIONS = CheckOptions(memory_cycles=30, memory_warmup=3, memory_limit_mb=10.0, timeout=120.0)

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc) for linux64")

# variant -> compile-time switches; each follows the standard
COMPLIANT: dict[str, tuple[str, ...]] = {
    "Liberal": (),                       # discards long steps in [0.2, 0.3): redone halved
    "LiberalFixed": ("FIXED_STEP",),      # same discard, but no variable step: runs stop
    "LiberalEnds": ("ENDS_AT=0.6",),      # ends the simulation itself (fmi2Terminated)
    "LiberalOnce": ("ONCE_PER_PROCESS",),  # canBeInstantiatedOnlyOncePerProcess
}

# violation switch -> (the checks that must report an error, a phrase of the detail)
VIOLATIONS: dict[str, tuple[set[str], str]] = {
    "VIOLATE_RESET": ({"sequence"}, "after fmi2Reset"),
    "VIOLATE_SHARED": ({"instances"}, "differs from a run alone"),
    "VIOLATE_LEAK": ({"memory"}, "MB after 30"),
    "VIOLATE_STATE": ({"state", "state-new-instance"}, "after restoring"),
    "VIOLATE_STATE_OWNER": ({"state-new-instance"}, "belongs to another instance"),
    "VIOLATE_INIT_OUTPUTS": ({"init-outputs"}, "in initialization mode"),
}


def _by_check(results: list[CheckResult]) -> dict[str, CheckResult]:
    return {r.check: r for r in results}


def _errors(results: list[CheckResult]) -> dict[str, str]:
    return {r.check: r.detail for r in results if r.counts()}


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    if compiler() is None:
        pytest.skip("no C compiler (cc) for linux64")
    out = tmp_path_factory.mktemp("cfmu")
    built = {name: build_c_fmu(out, name, defines) for name, defines in COMPLIANT.items()}
    for switch in VIOLATIONS:
        name = "".join(part.title() for part in switch.split("_"))
        built[switch] = build_c_fmu(out, name, (switch,))
    built["noisy"] = build_c_fmu(out, "Noisy", ("NOISY",))
    built["no-initial-unknowns"] = build_c_fmu(out, "NoInitialUnknowns",
                                               initial_unknowns=False)
    built["climbing-entry"] = build_c_fmu(out, "ClimbingEntry",
                                          extra_entries={"resources/../../evil.txt": b"x"})
    return built


@pytest.fixture(scope="module")
def results(c_fmus: dict[str, Path]) -> dict[str, list[CheckResult]]:
    """Every check on every compliant and violating variant, four FMUs at a time (each
    check_fmu waits mostly on its child processes)."""
    names = [*COMPLIANT, *VIOLATIONS]
    with ThreadPoolExecutor(max_workers=4) as pool:
        runs = list(pool.map(lambda name: check_fmu(c_fmus[name], OPTIONS), names))
    return dict(zip(names, runs, strict=True))


@pytest.fixture(scope="module")
def compliant_results(results) -> dict[str, dict[str, CheckResult]]:
    return {name: _by_check(results[name]) for name in COMPLIANT}


@needs_cc
@pytest.mark.parametrize("name", list(COMPLIANT))
def test_an_fmu_following_the_standard_has_no_error(compliant_results, name: str) -> None:
    got = compliant_results[name]
    assert set(got) == set(SPECS)
    assert not {c: r.detail for c, r in got.items() if r.counts(strict=True)}
    # the liberties it takes are advice, each reported as such
    assert got["parameters"].result == "fail" and got["parameters"].severity == "advice"
    assert "changed from 2.0" in got["parameters"].detail
    assert got["bad-inputs"].result == "fail" and got["bad-inputs"].severity == "advice"
    assert "u = nan accepted" in got["bad-inputs"].detail


@needs_cc
def test_a_discarded_step_is_redone_with_smaller_steps(compliant_results) -> None:
    got = compliant_results["Liberal"]
    for check in ("sequence", "instances", "state", "state-new-instance"):
        assert got[check].result == "pass", got[check]
        assert "discarded step(s) redone with smaller steps" in got[check].detail
    assert "20 steps of 0.05 s" in got["sequence"].detail  # the default experiment's


@needs_cc
def test_a_discard_that_cannot_be_redone_ends_the_runs_without_a_failure(
        compliant_results) -> None:
    got = compliant_results["LiberalFixed"]
    detail = got["sequence"].detail
    assert got["sequence"].result == "pass"
    assert "runs end after 4 step(s)" in detail and "fmi2Discard" in detail
    assert "canHandleVariableCommunicationStepSize is false" in detail
    ends = compliant_results["LiberalEnds"]["sequence"]
    assert ends.result == "pass" and "fmi2Terminated true" in ends.detail
    assert "the FMU ended the simulation at t = 0.55" in ends.detail


@needs_cc
def test_one_instance_per_process_is_respected(compliant_results) -> None:
    got = compliant_results["LiberalOnce"]
    for check in ("instances", "memory", "state-new-instance"):
        assert got[check].result == "skipped"
        assert "canBeInstantiatedOnlyOncePerProcess" in got[check].detail
    # the FMU refuses a second live instance: no other check asked for one
    for check in ("sequence", "state", "init-outputs"):
        assert got[check].result == "pass", got[check]


@needs_cc
@pytest.mark.parametrize("switch", list(VIOLATIONS))
def test_each_violation_is_an_error_of_its_own_check(results, switch: str) -> None:
    checks, phrase = VIOLATIONS[switch]
    errors = _errors(results[switch])
    assert set(errors) == checks, errors  # caught, and by nothing else
    assert all(phrase in errors[c] for c in checks), errors


@needs_cc
def test_model_description_and_archive_violations(c_fmus: dict[str, Path]) -> None:
    got = _by_check(check_fmu(c_fmus["no-initial-unknowns"], OPTIONS,
                              checks=["validate", "archive"]))
    assert got["validate"].counts() and "InitialUnknowns" in got["validate"].detail
    assert got["archive"].result == "pass"
    got = _by_check(check_fmu(c_fmus["climbing-entry"], OPTIONS,
                              checks=["validate", "archive"]))
    assert got["archive"].counts() and "climbs out" in got["archive"].detail
    bare = c_fmus["Liberal"].with_name("NoBinary.fmu")
    with zipfile.ZipFile(c_fmus["Liberal"]) as src, zipfile.ZipFile(bare, "w") as dst:
        dst.writestr("modelDescription.xml", src.read("modelDescription.xml"))
    got = _by_check(check_fmu(bare, OPTIONS, checks=["archive"]))
    assert got["archive"].counts() and "binaries/linux64/Liberal.so" in got["archive"].detail


@needs_cc
def test_errors_logged_with_status_ok_are_a_warning_that_strict_counts(
        c_fmus: dict[str, Path]) -> None:
    got = _by_check(check_fmu(c_fmus["noisy"], OPTIONS, checks=["sequence"]))["sequence"]
    assert got.result == "fail" and got.severity == "warning", got
    assert "while every call returned fmi2OK" in got.detail
    assert "identical bit for bit" in got.detail  # what the check verified still holds
    assert not got.counts() and got.counts(strict=True)


_MINIMAL = '''
"""A minimal plain-pythonfmu FMU: an input, an output, nothing else."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class MinimalServo(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.ref_deg, self.angle_deg = 0.0, 0.0
        self.register_variable(Real("ref_deg", causality=Fmi2Causality.input))
        self.register_variable(Real("angle_deg", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.angle_deg += (self.ref_deg - self.angle_deg) * min(1.0, 10.0 * step_size)
        return True
'''


def test_a_minimal_pythonfmu_fmu_has_only_its_genuine_error(tmp_path: Path) -> None:
    from pythonfmu import FmuBuilder

    script = tmp_path / "supercav_validate_minimal_servo.py"  # unique: shared sys.modules
    script.write_text(textwrap.dedent(_MINIMAL))
    fmu = Path(FmuBuilder.build_FMU(script, dest=tmp_path))
    got = check_fmu(fmu, CheckOptions(steps=20, step_size=1e-3, memory_cycles=20,
                                      timeout=120.0))
    errors = _errors(got)
    assert set(errors) == {"validate"}, errors
    assert "InitialUnknowns" in errors["validate"]
    bad = _by_check(got)["bad-inputs"]
    assert bad.result == "fail" and bad.severity == "advice"
    assert "ref_deg = nan accepted" in bad.detail


# ------------------------------------------------------------- counting and output
def _fake_results(name: str) -> list[CheckResult]:
    return [CheckResult(name, "validate", "pass", "fine", "error", "2.2"),
            CheckResult(name, "sequence", "fail", "reset differs", "error", "2.1.6"),
            CheckResult(name, "state-new-instance", "fail", "x", "warning", "2.1.8"),
            CheckResult(name, "bad-inputs", "fail", "nan accepted", "advice", "2.2.7"),
            CheckResult(name, "memory", "skipped", "once per process", "error", "2.1.5"),
            CheckResult(name, "state", "partial", "discard", "error", "2.1.8")]


def test_only_errors_count_and_strict_counts_warnings(tmp_path: Path, monkeypatch,
                                                      capsys) -> None:
    monkeypatch.setattr(validate, "check_fmu", lambda path, options=None, **_: _fake_results(
        Path(path).name))
    fmu = tmp_path / "A.fmu"
    fmu.write_bytes(b"")
    assert validate_paths([fmu]) == 1
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ["FMU", "check", "severity", "result", "clause", "detail"]
    assert table[3].split()[:5] == ["A.fmu", "sequence", "error", "fail", "2.1.6"]
    assert table[-1].endswith("1 error(s), 1 warning(s), 1 advice, 1 partial, 1 skipped; "
                              "errors counted: 1 problem(s)")
    assert validate_paths([fmu], strict=True) == 2
    capsys.readouterr()
    assert validate_paths([fmu], as_json=True) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"] == summarize(_fake_results("A.fmu")) == {
        "errors": 1, "warnings": 1, "advice": 1, "passed": 1, "partial": 1, "skipped": 1,
        "counted": 1}
    assert doc["results"][1] == {"fmu": "A.fmu", "check": "sequence", "result": "fail",
                                 "detail": "reset differs", "severity": "error",
                                 "clause": "2.1.6"}


def test_every_check_names_its_clause_and_severity() -> None:
    for name, spec in SPECS.items():
        assert spec.severity in validate.SEVERITIES, name
        assert spec.clause and spec.clause[0] in "24", (name, spec.clause)
    advice = {n for n, s in SPECS.items() if s.severity == "advice"}
    assert advice == {"parameters", "bad-inputs"}
