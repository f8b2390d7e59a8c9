"""FMI compliance of every FMU of the catalog, and the validator's own sensitivity.

Every (FMU, check) pair is one test, parametrized over `cosim.catalog.CATALOG` so that new
FMUs are included automatically. A check may be skipped only where the FMU's own model
description makes it inapplicable (capability flag false, no inputs, no fixed parameter);
the test re-derives that from the description instead of trusting the validator.
"""

from __future__ import annotations

import textwrap
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.validate import CHECKS, SPECS, CheckOptions, CheckResult, check_fmu, validate_paths

# Few, short steps: the physics FMUs sub-step internally at 1e-4 s.
OPTIONS = CheckOptions(steps=20, step_size=1e-3, timeout=120.0)

# Known defects outside this test's files, by (FMU, check); strict: a fix makes them fail.
KNOWN_DEFECTS: dict[tuple[str, str], str] = {}
"""(FMU, check) -> reason, for a known defect that is being fixed (marked strict xfail)."""


def _params() -> list:
    out = []
    for spec in CATALOG:
        for check in CHECKS:
            reason = KNOWN_DEFECTS.get((spec.name, check))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            out.append(pytest.param(spec.name, check, id=f"{spec.name}-{check}", marks=marks))
    return out


@pytest.fixture(scope="module")
def results(fmu_dir: Path):
    """check_fmu once per FMU, on first use (each runs its children concurrently)."""
    cache: dict[str, dict[str, CheckResult]] = {}

    def get(name: str) -> dict[str, CheckResult]:
        if name not in cache:
            cache[name] = {r.check: r for r in check_fmu(fmu_dir / f"{name}.fmu", OPTIONS)}
        return cache[name]

    return get


def _justified_skip(fmu: Path, check: str) -> bool:
    """Whether the model description itself makes `check` inapplicable."""
    md = read_model_description(str(fmu))
    cs = md.coSimulation
    variables = md.modelVariables
    once = bool(cs.canBeInstantiatedOnlyOncePerProcess)
    if check in ("instances", "memory"):
        return once
    if check == "state":
        return not cs.canGetAndSetFMUstate
    if check == "state-new-instance":
        return once or not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate)
    if check == "parameters":
        return not any(v.variability == "constant" or (v.causality == "parameter"
                       and v.variability == "fixed") for v in variables)
    if check == "bad-inputs":
        return not any(v.causality == "input" and (v.type == "Real" or (
            v.type == "Integer" and (v.min is not None or v.max is not None)))
            for v in variables)
    return False


@pytest.mark.parametrize(("name", "check"), _params())
def test_fmu_complies(results, fmu_dir: Path, name: str, check: str) -> None:
    result = results(name).get(check)
    assert result is not None, f"{name}: {check} was not reported: {results(name)}"
    if result.result == "skipped":
        assert _justified_skip(fmu_dir / f"{name}.fmu", check), \
            f"{name}: {check} skipped without a declared reason: {result.detail}"
        pytest.skip(f"{name}: {result.detail}")
    hint = ""
    assert result.result == "pass", f"{name}: {check}: {result.detail}{hint}"


def test_validate_paths_prints_table_and_counts(fmu_dir: Path, capsys) -> None:
    problems = validate_paths([fmu_dir / "TestGain.fmu"], options=OPTIONS)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["FMU", "check", "severity", "result", "clause", "detail"]
    rows = [line.split(maxsplit=4) for line in lines[2:] if line.startswith("TestGain.fmu")]
    # printed as each check finishes: the description's checks first, the rest as they come
    assert [r[1] for r in rows[:2]] == ["validate", "archive"]
    assert sorted(r[1] for r in rows) == sorted(CHECKS)
    assert all(r[2] == SPECS[r[1]].severity for r in rows)
    assert problems == sum(r[2] == "error" and r[3] == "fail" for r in rows)
    assert lines[-1].endswith(f"0 skipped; errors counted: {problems} problem(s)")


def test_validate_paths_counts_a_missing_fmu(tmp_path: Path, capsys) -> None:
    assert validate_paths([tmp_path / "Nothing.fmu"], options=OPTIONS) == 1
    assert validate_paths([tmp_path], options=OPTIONS) == 1  # a folder without FMUs
    capsys.readouterr()


def test_a_model_exchange_only_fmu_is_one_problem(tmp_path: Path) -> None:
    fmu = tmp_path / "OnlyME.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", (
            '<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" '
            'modelName="OnlyME" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}">'
            '<ModelExchange modelIdentifier="OnlyME"/><ModelVariables><ScalarVariable '
            'name="x" valueReference="0"><Real/></ScalarVariable></ModelVariables>'
            '<ModelStructure/></fmiModelDescription>'))
    got = {r.check: r for r in check_fmu(fmu, OPTIONS)}
    assert got["interface"].result == "fail" and "co-simulation" in got["interface"].detail
    assert set(got) == {"validate", "archive", "interface"}  # no FMI call was attempted


# ------------------------------------------- the validator catches non-compliant FMUs
_BAD_ACTOR = '''
"""Deliberately non-compliant (plain pythonfmu, no supercav base): shared state between
instances, a leak of about 1 MB per instance, a fixed parameter that can be set at any
time, and a crash of the host (SIGSEGV) on a NaN input."""
import ctypes

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_GUARD = [globals()] * 200_000  # pythonfmu 0.7.0 drops a globals reference per instance
_SHARED = {"acc": 0.0}
_LEAK = []


class BadActor(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u, self.y = 1.0, 0.0, 0.0
        _LEAK.append(bytearray(1_000_000))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if self.u != self.u:
            ctypes.string_at(0)
        _SHARED["acc"] += self.k * self.u * step_size
        self.y = _SHARED["acc"]
        return True
'''

_CRASH_ON_STATE = '''
"""Declares canGetAndSetFMUstate and crashes the host (SIGSEGV) in fmi2GetFMUstate."""
import ctypes

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

_GUARD = [globals()] * 200_000


class CrashOnState(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.y = 0.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.u
        return True

    def _get_fmu_state(self):
        ctypes.string_at(0)
'''


@pytest.fixture(scope="module")
def bad_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("bad_fmus")
    built = {}
    # unique script names: all FMUs in one process share sys.modules
    for name, source, options in (
            ("BadActor", _BAD_ACTOR, {}),
            ("CrashOnState", _CRASH_ON_STATE, {"canGetAndSetFMUstate": True,
                                               "canSerializeFMUstate": True})):
        script = out / f"supercav_compliance_{name.lower()}.py"
        script.write_text(textwrap.dedent(source))
        built[name] = Path(FmuBuilder.build_FMU(script, dest=out / f"{name}.fmu", **options))
    return built


def test_validator_reports_each_defect_of_a_bad_fmu(bad_fmus: dict[str, Path]) -> None:
    got = {r.check: r for r in check_fmu(bad_fmus["BadActor"], OPTIONS)}
    assert got["validate"].counts()  # pythonfmu alone writes no InitialUnknowns
    assert got["sequence"].result == "pass"
    assert got["instances"].counts() and "differs from a run alone" in got["instances"].detail
    assert got["memory"].counts() and "MB" in got["memory"].detail
    assert got["state"].result == "skipped"  # built without canGetAndSetFMUstate
    # allowed by FMI 2.0, so advice; a crash of the host on NaN is at least a warning
    assert got["parameters"].result == "fail" and got["parameters"].severity == "advice"
    assert "changed" in got["parameters"].detail
    assert got["bad-inputs"].result == "fail" and got["bad-inputs"].severity == "warning"
    assert "SIGSEGV" in got["bad-inputs"].detail and "u = nan" in got["bad-inputs"].detail


def test_a_crash_costs_only_the_check_that_was_running(bad_fmus: dict[str, Path]) -> None:
    got = {r.check: r for r in check_fmu(bad_fmus["CrashOnState"], OPTIONS)}
    for check in ("state", "state-new-instance"):
        assert got[check].counts() and "SIGSEGV" in got[check].detail, got[check]
    # checks before and after the crashes in the same child group still report
    assert got["sequence"].result == "pass", got["sequence"]
    assert got["instances"].result == "pass", got["instances"]
    assert got["parameters"].result == "skipped"  # no fixed parameter
    # bad-inputs saves the state before each invalid value (to test the recovery from a
    # discard), so it meets the same crash, and says where
    assert got["bad-inputs"].result == "fail" and got["bad-inputs"].severity == "warning"
    assert "SIGSEGV while testing fmi2GetFMUstate before u = nan" in got["bad-inputs"].detail
