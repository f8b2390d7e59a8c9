"""Compliance checks for FMI 2.0 co-simulation FMUs, ours or third-party.

`check_fmu(path)` runs every check of `SPECS` on one FMU and returns `CheckResult`s;
`validate_paths(paths)` prints them as a table (or JSON) and returns the number of
counted problems. Everything is derived from the model description (inputs, parameters,
outputs, declared min/max, default experiment, capability flags), so the checks work on
any FMI 2.0 co-simulation FMU.

Every check names the clause of the FMI 2.0.x specification it rests on and has a
severity: "error" (the standard requires it), "warning" (allowed, but risky for
importers) or "advice" (robustness beyond the standard, which the project's own FMUs
promise: refusing NaN, guarding fixed parameters). Only errors are counted, and warnings
too with `strict`.

The checks drive an FMU only in ways the standard allows: the default experiment's start,
step and stop time; a constant communication step unless
canHandleVariableCommunicationStepSize; FMU states only when canGetAndSetFMUstate; one
instance at a time when canBeInstantiatedOnlyOncePerProcess; inputs and parameters inside
their declared ranges (except in the bad-inputs check). fmi2Discard from fmi2DoStep is
treated as section 4.2.2 defines it: the step is redone from the state saved before it
with half the step size, where the FMU allows that; where it does not, or where the FMU
ends the simulation (fmi2Terminated), the runs stop before that step and the detail says
so, without calling it a failure.

The checks that call into the FMU's binary run in child processes (`python -c`): an FMU
that crashes or hangs the host is then reported as a failed check with the signal
instead of taking the validator down, and a crash costs only the check that was running
(the remaining ones are rerun in a fresh child).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

SEVERITIES = ("error", "warning", "advice")
"""error: FMI 2.0 requires it; warning: allowed but risky for importers; advice:
robustness beyond the standard."""


@dataclass(frozen=True)
class CheckSpec:
    """What a check verifies, the FMI 2.0.x sections it rests on, and its severity."""

    description: str
    clause: str
    severity: str


SPECS: dict[str, CheckSpec] = {
    "validate": CheckSpec(
        "the model description is valid (fmpy.validation.validate_fmu: schema, variables, "
        "ModelStructure incl. InitialUnknowns)", "2.2, 4.3", "error"),
    "archive": CheckSpec(
        "archive entries are relative, forward-slash paths inside the FMU; the binary "
        "binaries/<platform>/<modelIdentifier> is present", "2.3", "error"),
    "sequence": CheckSpec(
        "instantiate, setupExperiment, initialise, doStep loop, reset, identical rerun, "
        "terminate, freeInstance: every call of this allowed sequence succeeds, and after "
        "fmi2Reset the FMU behaves as a new instance (a warning: messages at error level "
        "while every call returned fmi2OK)", "2.1.5, 2.1.6, 4.2.2, 4.2.4", "error"),
    "instances": CheckSpec(
        "instances in one process are independent (unless "
        "canBeInstantiatedOnlyOncePerProcess)", "2.1.3, 4.3.1", "error"),
    "memory": CheckSpec(
        "fmi2FreeInstance frees what the instance allocated: bounded resident-memory growth "
        "over repeated instantiate/free cycles", "2.1.5", "error"),
    "state": CheckSpec(
        "get/set and serialize/deserialize FMU state restore the run (same instance; when "
        "canGetAndSetFMUstate / canSerializeFMUstate)", "2.1.8, 4.3.1", "error"),
    "state-new-instance": CheckSpec(
        "a serialized FMU state restores the run in a new instance (fmi2DeSerializeFMUstate "
        "and fmi2SetFMUstate are allowed in the instantiated state)", "2.1.8, 4.2.4", "error"),
    "parameters": CheckSpec(
        "setting a fixed parameter or a constant after initialisation is refused (the "
        "standard forbids the importer to do it; refusing it is robustness)",
        "2.2.7, 4.2.4", "advice"),
    "bad-inputs": CheckSpec(
        "NaN and out-of-range inputs give discard/error with a message, and the FMU "
        "recovers from the state saved before the step (the standard leaves both to the "
        "FMU)", "2.2.7, 2.1.3, 4.2.2", "advice"),
    "init-outputs": CheckSpec(
        "outputs read in Initialization Mode (as libcosim and ecos do to propagate initial "
        "values) equal those after fmi2ExitInitializationMode", "4.2.4, 2.2.8", "error"),
}
"""Check name -> its specification, in the order the checks are reported."""

CHECKS: dict[str, str] = {name: spec.description for name, spec in SPECS.items()}
"""Check name -> what it verifies, in the order they are reported."""

# Child-process groups: the risky checks (memory, bad inputs) get a process each; the
# groups run concurrently, one process per group.
_GROUPS: tuple[tuple[str, ...], ...] = (
    ("sequence", "instances", "state", "state-new-instance", "parameters", "init-outputs"),
    ("memory",),
    ("bad-inputs",),
)
_PARENT_CHECKS = ("validate", "archive")
_PROJECT_ROOT = Path(__file__).resolve().parents[1]
_CHILD_CODE = ("import sys; from cosim.validate import _child_main; "
               "sys.exit(_child_main(sys.argv[1]))")
_MAX_HALVINGS = 6
"""A discarded step is redone with half the step, down to 1/64 of it."""


@dataclass(frozen=True)
class CheckResult:
    """One check on one FMU.

    `result`: "pass"; "fail" (a finding, at `severity`); "skipped" (the model description
    makes the check inapplicable); "partial" (the FMU discarded a step that could not be
    redone, so the check covered less than it should; not a finding).
    """

    fmu: str
    check: str
    result: str
    detail: str
    severity: str = "error"
    clause: str = ""

    @property
    def ok(self) -> bool:
        return self.result != "fail"

    def counts(self, strict: bool = False) -> bool:
        """Whether this result is a counted problem (errors; warnings too when strict)."""
        return self.result == "fail" and (
            self.severity == "error" or (strict and self.severity == "warning"))


def _result(fmu: str, check: str, result: str, detail: str,
            severity: str | None = None) -> CheckResult:
    spec = SPECS.get(check)
    return CheckResult(fmu, check, result, detail,
                       severity or (spec.severity if spec else "error"),
                       spec.clause if spec else "")


def _crash_severity(check: str) -> str:
    """A crash or hang of the host is at least a warning, whatever the check."""
    severity = SPECS[check].severity if check in SPECS else "error"
    return "warning" if severity == "advice" else severity


@dataclass(frozen=True)
class CheckOptions:
    """Run lengths and bounds; the defaults are those of `supercav validate`."""

    steps: int = 50
    """Communication steps per run, fewer where the default experiment stops earlier."""
    step_size: float | None = None
    """Communication step, s; None: the default experiment's step, else 1e-3 s."""
    memory_cycles: int = 50
    memory_warmup: int = 5
    memory_limit_mb: float = 20.0
    timeout: float = 300.0
    """Per child process, s; a hung FMU fails the check that was running."""


# ---------------------------------------------------------------------------- interface
@dataclass(frozen=True)
class Port:
    """One scalar variable of the model description, with parsed start/min/max."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    start: Any
    min: float | None
    max: float | None


def _parse(kind: str, text: Any) -> Any:
    if text is None:
        return None
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return str(text).lower() in ("true", "1")
    return str(text)


def ports_of(md: Any) -> list[Port]:
    """The variables of an FMPy `ModelDescription` as `Port`s."""
    ports = []
    for v in md.modelVariables:
        bound_kind = v.type if v.type in ("Real", "Integer", "Enumeration") else None
        ports.append(Port(
            name=v.name, vr=v.valueReference, type=v.type, causality=v.causality,
            variability=v.variability, start=_parse(v.type, v.start),
            min=_parse(bound_kind, v.min) if bound_kind else None,
            max=_parse(bound_kind, v.max) if bound_kind else None))
    return ports


def _default(port: Port) -> Any:
    """Start value, or the type's zero when the description gives none."""
    if port.start is not None:
        return port.start
    return {"Real": 0.0, "Integer": 0, "Enumeration": 0, "Boolean": False}.get(port.type, "")


def perturbed(port: Port, scale: float = 1.0) -> Any:
    """A valid value different from the start value (within min/max), or None.

    The step is `scale` times 10 % of |start| (at least 0.1) but at most 10 % of a declared
    range, so that it stays a plausible operating point for a physical model.
    """
    start = _default(port)
    lo = -math.inf if port.min is None else port.min
    hi = math.inf if port.max is None else port.max
    if port.type == "Real":
        delta = max(0.1 * abs(start), 0.1)
        if math.isfinite(hi - lo):
            delta = min(delta, 0.1 * (hi - lo))
        delta *= scale
        candidates = (start + delta, start - delta)
    elif port.type == "Integer":
        candidates = (start + 1, start - 1)
    elif port.type == "Boolean":
        return not start
    elif port.type == "String":
        return start + "_changed"
    else:  # enumerations: the valid items are not in the Port
        return None
    for value in candidates:
        if lo <= value <= hi and value != start:
            return value
    return None


def frozen_ports(ports: Iterable[Port]) -> list[Port]:
    """Variables that must not be set after initialisation: fixed parameters, constants."""
    return [p for p in ports if p.variability == "constant"
            or (p.causality == "parameter" and p.variability == "fixed")]


def bad_input_cases(ports: Iterable[Port]) -> list[tuple[Port, Any]]:
    """(input, invalid value): NaN for every Real input, just outside declared bounds."""
    cases: list[tuple[Port, Any]] = []
    for p in ports:
        if p.causality != "input" or p.type not in ("Real", "Integer"):
            continue
        if p.type == "Real":
            cases.append((p, math.nan))
        margin = 1 if p.type == "Integer" else None
        if p.min is not None:
            cases.append((p, p.min - (margin or max(1.0, 0.1 * abs(p.min)))))
        if p.max is not None:
            cases.append((p, p.max + (margin or max(1.0, 0.1 * abs(p.max)))))
    return cases


def not_applicable(md: Any, check: str) -> str | None:
    """Why the FMU's own description makes `check` inapplicable, or None."""
    cs = md.coSimulation
    ports = ports_of(md)
    once = bool(cs.canBeInstantiatedOnlyOncePerProcess)
    if check in ("state", "state-new-instance") and md.fmiVersion.startswith("3"):
        return "FMU states of FMI 3.0 FMUs are not checked (fmi3GetFMUState and its kin)"
    if check == "instances" and once:
        return "canBeInstantiatedOnlyOncePerProcess is true"
    if check == "memory" and once:
        return ("canBeInstantiatedOnlyOncePerProcess is true: repeated instantiation in one "
                "process is not asked of it")
    if check in ("state", "state-new-instance") and not cs.canGetAndSetFMUstate:
        return "canGetAndSetFMUstate is false"
    if check == "state-new-instance" and not cs.canSerializeFMUstate:
        return "canSerializeFMUstate is false"
    if check == "state-new-instance" and once:
        return "canBeInstantiatedOnlyOncePerProcess is true: no second instance"
    if check == "parameters" and not frozen_ports(ports):
        return "no fixed or constant parameter"
    if check == "bad-inputs" and not bad_input_cases(ports):
        return "no Real input and no Integer input with min/max"
    return None


# ---------------------------------------------------------------------- parent side
def archive_problems(path: Path) -> list[str]:
    """Entries of the FMU archive that an importer refuses to extract (FMPy's `extract`
    among them) or that would land outside the folder it extracts into: backslashes, a
    drive letter or a leading slash, a `..` component."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (OSError, zipfile.BadZipFile) as err:
        return [f"not a readable ZIP archive: {err}"]
    problems = []
    for name in names:
        if "\\" in name:
            problems.append(f"archive entry {name!r} has a backslash (FMI: forward slashes)")
        elif ":" in name or name.startswith("/"):
            problems.append(f"archive entry {name!r} is an absolute path (a drive, device or "
                            "leading slash)")
        elif ".." in name.split("/"):
            problems.append(f"archive entry {name!r} climbs out of the FMU folder (..)")
    return problems


def binary_problems(path: Path, md: Any) -> list[str]:
    """The co-simulation binary for this platform missing from the archive (section 2.3:
    binaries/<platform>/<modelIdentifier>.<extension>)."""
    import zipfile

    from fmpy import platform, platform_tuple, sharedLibraryExtension

    if md is None or md.coSimulation is None:
        return []
    folder = platform_tuple if md.fmiVersion.startswith("3") else platform  # FMI 3.0 2.5.1
    entry = f"binaries/{folder}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (OSError, zipfile.BadZipFile):
        return []  # archive_problems reports it
    return [] if entry in names else [f"no binary for this platform: {entry} is missing"]


def check_fmu(path: str | Path, options: CheckOptions | None = None,
              checks: Iterable[str] | None = None,
              on_result: Callable[[CheckResult], None] | None = None) -> list[CheckResult]:
    """Run every check (or those named in `checks`) on one FMU; the FMU's binary is only
    ever loaded in child processes. `on_result` is called with each result as soon as it is
    known (the run-time checks finish in any order); the list returned is in SPECS order."""
    results = _check_fmu(path, options, checks, on_result or (lambda _r: None))
    return results


def _check_fmu(path: str | Path, options: CheckOptions | None, checks: Iterable[str] | None,
               on_result: Callable[[CheckResult], None]) -> list[CheckResult]:
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    path = Path(path)
    options = options or CheckOptions()
    wanted = set(SPECS if checks is None else checks)
    if unknown := wanted - set(SPECS):
        raise ValueError(f"no such check: {', '.join(sorted(unknown))}")
    name = path.name
    if not path.is_file():
        return [_result(name, "validate", "fail", f"no FMU file at {path}")]
    results: list[CheckResult] = []
    if "validate" in wanted:
        try:
            problems = list(validate_fmu(str(path)))
        except Exception as err:  # a broken archive or XML is a finding, not a crash
            problems = [f"validate_fmu raised {err!r}"]
        results.append(_result(name, "validate", "fail" if problems else "pass",
                               "; ".join(" ".join(str(p).split()) for p in problems)
                               if problems else "no problem reported"))
        on_result(results[-1])
    try:
        md = read_model_description(str(path))
        unreadable = None
    except Exception as err:  # nothing can be called without a readable description
        md, unreadable = None, " ".join(str(err).split())
    if "archive" in wanted:
        problems = archive_problems(path) + binary_problems(path, md)
        results.append(_result(name, "archive", "fail" if problems else "pass",
                               "; ".join(problems) if problems else
                               "entries relative with forward slashes; binary present"))
        on_result(results[-1])
    if unreadable is not None:
        results.append(_result(name, "interface", "fail",
                               f"model description unreadable: {unreadable}"))
        on_result(results[-1])
        return results
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        results.append(_result(name, "interface", "fail",
                               f"FMI {md.fmiVersion} without co-simulation: the run-time "
                               "checks need an FMI 2.0 or 3.0 co-simulation FMU"))
        on_result(results[-1])
        return results
    from cosim.slave import as_fmi2_types

    md = as_fmi2_types(md)  # FMI 3.0: Float64 read as Real, Int32 as Integer, ...
    once = bool(md.coSimulation.canBeInstantiatedOnlyOncePerProcess)
    # one instance per process: every check in a child of its own
    groups = [(c,) for g in _GROUPS for c in g] if once else list(_GROUPS)
    by_check: dict[str, CheckResult] = {}
    to_run: list[list[str]] = []
    for group in groups:
        runnable = []
        for check in group:
            if check not in wanted:
                continue
            reason = not_applicable(md, check)
            if reason:
                by_check[check] = _result(name, check, "skipped", reason)
                on_result(by_check[check])
            else:
                runnable.append(check)
        if runnable:
            to_run.append(runnable)
    if to_run:
        with tempfile.TemporaryDirectory(prefix="supercav_validate_") as tmp:
            unzip = Path(tmp) / "fmu"
            shutil.unpack_archive(str(path), str(unzip), format="zip")
            with ThreadPoolExecutor(max_workers=len(to_run)) as pool:
                jobs = [pool.submit(_run_isolated, path, unzip, group, options,
                                    Path(tmp) / str(i)) for i, group in enumerate(to_run)]
                for job in as_completed(jobs):
                    for result in job.result():
                        by_check[result.check] = result
                        on_result(result)
    return results + [by_check[c] for c in SPECS if c in by_check]


def _run_isolated(path: Path, unzip: Path, checks: list[str], options: CheckOptions,
                  workdir: Path) -> list[CheckResult]:
    """Run `checks` in child processes; after a crash, rerun the rest in a fresh child."""
    workdir.mkdir(parents=True, exist_ok=True)
    done: dict[str, CheckResult] = {}
    attempt = 0
    while len(done) < len(checks):
        remaining = [c for c in checks if c not in done]
        attempt += 1
        out = workdir / f"results{attempt}.jsonl"
        job = {"fmu": str(path), "unzip": str(unzip), "checks": remaining,
               "options": asdict(options), "out": str(out)}
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (str(_PROJECT_ROOT), env.get("PYTHONPATH", "")) if p)
        started = time.monotonic()
        try:
            proc = subprocess.run([sys.executable, "-X", "faulthandler", "-c", _CHILD_CODE,
                                   json.dumps(job)], capture_output=True, text=True, env=env,
                                  timeout=options.timeout, errors="replace")
            returncode: int | None = proc.returncode
            stderr = proc.stderr
        except subprocess.TimeoutExpired as err:  # subprocess.run has killed the child
            returncode = None
            stderr = err.stderr.decode(errors="replace") if isinstance(err.stderr, bytes) \
                else (err.stderr or "")
        records = _read_records(out)
        current, progress = None, ""
        for rec in records:
            if "start" in rec:
                current, progress = rec["start"], ""
            elif "progress" in rec:
                progress = rec["progress"]
            elif "check" in rec:
                done[rec["check"]] = _result(path.name, rec["check"], rec["result"],
                                             rec["detail"], rec.get("severity"))
                current = None
        if len(done) == len(checks):
            break
        how = (f"timed out after {time.monotonic() - started:.0f} s" if returncode is None
               else _describe_exit(returncode))
        where = f" while testing {progress}" if progress else ""
        if current is None:  # the child died before starting a check: do not loop
            for check in remaining:
                if check not in done:
                    done[check] = _result(path.name, check, "fail",
                                          f"validator child {how}: {_tail(stderr)}",
                                          _crash_severity(check))
            break
        done[current] = _result(path.name, current, "fail",
                                f"host process {how}{where}; {_crash_site(stderr)}",
                                _crash_severity(current))
    return [done[c] for c in checks]


def _read_records(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    records = []
    for line in path.read_text(errors="replace").splitlines():
        try:
            records.append(json.loads(line))
        except ValueError:  # a line cut short by the crash
            pass
    return records


def _describe_exit(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"was killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"was killed by signal {-returncode}"
    return f"exited with status {returncode}"


def _tail(text: str, lines: int = 3) -> str:
    kept = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return " | ".join(kept[-lines:]) or "no output"


def _crash_site(stderr: str) -> str:
    """The innermost Python frame of faulthandler's dump, which names the FMI call."""
    lines = stderr.splitlines()
    for i, line in enumerate(lines):
        if "most recent call first" in line:
            frames = [f.strip() for f in lines[i + 1:i + 3] if f.strip()]
            head = next((x for x in lines[:i] if x.startswith("Fatal Python error")), "")
            return "; ".join(([head] if head else []) + frames)
    return _tail(stderr)


def summarize(results: Iterable[CheckResult], strict: bool = False) -> dict[str, int]:
    """Counts by outcome: failures per severity, partial, skipped, passed, and `counted`
    (errors, plus warnings when strict)."""
    results = list(results)
    counts = {f"{s}s" if s != "advice" else s: sum(r.result == "fail" and r.severity == s
                                                   for r in results) for s in SEVERITIES}
    counts.update(passed=sum(r.result == "pass" for r in results),
                  partial=sum(r.result == "partial" for r in results),
                  skipped=sum(r.result == "skipped" for r in results),
                  counted=sum(r.counts(strict) for r in results))
    return counts


def validate_paths(paths: list[Path], out: TextIO | None = None,
                   options: CheckOptions | None = None, strict: bool = False,
                   as_json: bool = False) -> int:
    """Check each FMU (a folder stands for its *.fmu files), print a table or JSON, and
    return the number of counted problems: errors, plus warnings when `strict`.

    `out` defaults to the sys.stdout of the call (not of the import, which pytest replaces).
    The JSON document has "results" (one object per check: fmu, check, result, severity,
    clause, detail), "summary" (see `summarize`) and "strict".
    """
    out = out or sys.stdout
    fmus: list[Path] = []
    for p in map(Path, paths):
        fmus.extend(sorted(p.glob("*.fmu")) if p.is_dir() else [p])
    if not fmus:
        if as_json:
            print(json.dumps({"results": [], "summary": {"counted": 1}, "strict": strict,
                              "error": "no FMU to check"}), file=out)
        else:
            print("supercav validate: no FMU to check (build them first: supercav build)",
                  file=out)
        return 1
    results: list[CheckResult] = []
    width = max(len("FMU"), *(len(f.name) for f in fmus))
    clauses = max(len("clause"), *(len(spec.clause) for spec in SPECS.values()))
    header = (f"{'FMU':{width}s}  {'check':18s}  {'severity':8s}  {'result':7s}  "
              f"{'clause':{clauses}s}  detail")
    if not as_json:
        print(header, file=out)
        print("-" * len(header), file=out)
    shown: set[int] = set()

    def show(r: CheckResult) -> None:  # each line as soon as its check is done
        shown.add(id(r))
        if not as_json:
            print(f"{r.fmu:{width}s}  {r.check:18s}  {r.severity:8s}  {r.result:7s}  "
                  f"{r.clause or '-':{clauses}s}  {r.detail}", file=out, flush=True)

    for fmu in fmus:
        found = check_fmu(fmu, options, on_result=show)
        for r in found:
            if id(r) not in shown:  # a result its check did not hand on as it came
                show(r)
        results += found
    summary = summarize(results, strict)
    if as_json:
        print(json.dumps({"results": [asdict(r) for r in results], "summary": summary,
                          "strict": strict}, indent=1), file=out)
    else:
        counted = "errors and warnings counted (--strict)" if strict else "errors counted"
        print(f"\n{len(fmus)} FMU(s), {len(results)} check(s): {summary['errors']} error(s), "
              f"{summary['warnings']} warning(s), {summary['advice']} advice, "
              f"{summary['partial']} partial, {summary['skipped']} skipped; {counted}: "
              f"{summary['counted']} problem(s)", file=out)
    return summary["counted"]


def main(argv: list[str] | None = None) -> int:
    """`python -m cosim.validate [--strict] [--json] [FMU or folder ...]` (default:
    build/fmus); exit status 0 without counted problems, 1 with."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m cosim.validate")
    parser.add_argument("paths", nargs="*", type=Path)
    parser.add_argument("--strict", action="store_true", help="count warnings too")
    parser.add_argument("--json", action="store_true", help="JSON instead of the table")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    problems = validate_paths(args.paths or [Path("build") / "fmus"], strict=args.strict,
                              as_json=args.json)
    return 1 if problems else 0


# ----------------------------------------------------------------------- child side
class CheckFailed(Exception):
    """A check found a problem; the message is the detail. `severity` overrides the
    check's own one where a finding is weaker than the rule the check stands for."""

    def __init__(self, detail: str, severity: str | None = None) -> None:
        super().__init__(detail)
        self.severity = severity


class CheckPartial(Exception):
    """The check could not cover what it should, for a reason the standard allows."""


class StepDiscarded(Exception):
    """fmi2DoStep returned fmi2Discard and the step could not be redone (or the FMU ended
    the simulation). `step`: the index of the step within the run that raised it."""

    def __init__(self, detail: str, terminated: bool = False, redoable: bool = False) -> None:
        super().__init__(detail)
        self.terminated = terminated
        self.redoable = redoable
        self.step = 0


class _InputsRefused(Exception):
    """The FMU refused the perturbed inputs before any state was saved."""


Snap = tuple[bytes, tuple[Any, ...]]
"""Outputs at one communication point: Reals packed bit for bit, then the other types."""
Inputs = dict[Port, Any] | Callable[[int], dict[Port, Any]]
"""Input values held over a run, or as a function of the step index."""

_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


@dataclass
class _Harness:
    """Opens instances of one FMU and drives them; shared by every check in a child."""

    fmu: Path
    unzip: Path
    options: CheckOptions
    progress: Callable[[str], None]
    md: Any = None
    ports: list[Port] = field(default_factory=list)
    live: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        from fmpy import read_model_description

        from cosim.slave import as_fmi2_types

        raw = read_model_description(str(self.fmu))
        self.fmi3 = raw.fmiVersion.startswith("3")
        # FMI 3.0: the ports read as FMI 2.0 types, each keeping its own for the calls
        self.type3 = {v.valueReference: v.type for v in raw.modelVariables}
        self.md = as_fmi2_types(raw)
        self.ports = ports_of(self.md)
        self.inputs = [p for p in self.ports if p.causality == "input"]
        self.outputs = [p for p in self.ports if p.causality == "output"]
        cs = self.md.coSimulation
        self.variable_step = bool(cs.canHandleVariableCommunicationStepSize)
        # FMI 3.0 FMU states are not driven here (not_applicable says so for the checks)
        self.can_state = bool(cs.canGetAndSetFMUstate) and not self.fmi3
        self.once = bool(cs.canBeInstantiatedOnlyOncePerProcess)
        de = self.md.defaultExperiment
        self.t0 = float(de.startTime) if de is not None and de.startTime else 0.0
        stop = float(de.stopTime) if de is not None and de.stopTime else None
        if self.options.step_size is not None:
            self.h = float(self.options.step_size)
        elif de is not None and de.stepSize:
            self.h = float(de.stepSize)
        elif stop is not None and stop > self.t0:
            self.h = min(1e-3, (stop - self.t0) / max(1, self.options.steps))
        else:
            self.h = 1e-3
        self.steps = self.options.steps
        self.end_note = ""
        if stop is not None and stop > self.t0:  # never step past the default stop time
            fit = int(math.floor((stop - self.t0) / self.h + 1e-9))
            if fit < self.steps:
                self.steps = max(1, fit)
                self.end_note = f"; {self.steps} step(s): the default experiment stops at {stop:g}"
        self.start_inputs = {p: _default(p) for p in self.inputs}
        self.retries = 0
        self.save_states = False
        """Save the FMU state before every step (to redo a discarded one): switched on
        when the probe run meets a discard, so that FMUs which never discard are not
        asked for states outside the state checks."""
        self._probed = False

    # instances
    def open(self, name: str = "validator") -> Any:
        from cosim.slave import open_slave

        if self.once and self.live:
            raise CheckPartial("a second live instance would be needed, which "
                               "canBeInstantiatedOnlyOncePerProcess rules out")
        slave = open_slave(self.fmu, instance_name=name, unzip_dir=self.unzip)
        self.live.append(slave)
        return slave

    def free(self, slave: Any) -> None:
        if slave in self.live:
            self.live.remove(slave)
        slave.free()

    def free_all(self) -> None:
        for slave in list(self.live):
            try:
                self.free(slave)
            except Exception:  # the instance is already broken: the check has failed anyway
                pass

    def renew(self, slave: Any) -> Any:
        """A fresh instance in place of `slave`, initialised and one step on: fmi2Reset of
        the same instance when only one is allowed per process, else a new one."""
        if self.once:
            slave.fmu.reset()
        else:
            self.free(slave)
            slave = self.open()
        self.initialize(slave, self.start_inputs)
        self.run(slave, 0, min(1, self.steps), self.start_inputs)
        return slave

    def last_messages(self) -> str:
        texts = [f"{s.fmu.instanceName}: {s.last_error()}" for s in self.live if s.last_error()]
        return "; ".join(texts)

    # values
    def set(self, slave: Any, values: dict[Port, Any]) -> None:
        if self.fmi3:
            for port, value in values.items():
                getattr(slave.fmu, f"set{self.type3[port.vr]}")([port.vr], [value])
            return
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for port, value in values.items():
            kind = "Integer" if port.type == "Enumeration" else port.type
            refs, vals = groups.setdefault(kind, ([], []))
            refs.append(port.vr)
            vals.append(value)
        for kind, (refs, vals) in groups.items():
            setter = {"Real": slave.fmu.setReal, "Integer": slave.fmu.setInteger,
                      "Boolean": slave.fmu.setBoolean, "String": slave.fmu.setString}[kind]
            setter(refs, [str(v) for v in vals] if kind == "String" else vals)

    def get(self, slave: Any, port: Port) -> Any:
        if self.fmi3:
            return getattr(slave.fmu, f"get{self.type3[port.vr]}")([port.vr])[0]
        kind = "Integer" if port.type == "Enumeration" else port.type
        getter = {"Real": slave.fmu.getReal, "Integer": slave.fmu.getInteger,
                  "Boolean": slave.fmu.getBoolean, "String": slave.fmu.getString}[kind]
        return getter([port.vr])[0]

    def snap(self, slave: Any) -> Snap:
        if self.fmi3:
            values = [float(self.get(slave, p)) for p in self.outputs if p.type == "Real"]
            others = [self.get(slave, p) for p in self.outputs if p.type != "Real"]
            return struct.pack(f"<{len(values)}d", *values), tuple(others)
        reals = [p.vr for p in self.outputs if p.type == "Real"]
        values = slave.fmu.getReal(reals) if reals else []
        others: list[Any] = []
        for kind, getter in (("Integer", slave.fmu.getInteger),
                             ("Enumeration", slave.fmu.getInteger),
                             ("Boolean", slave.fmu.getBoolean),
                             ("String", slave.fmu.getString)):
            refs = [p.vr for p in self.outputs if p.type == kind]
            if refs:
                others.extend(getter(refs))
        return struct.pack(f"<{len(values)}d", *values), tuple(others)

    # runs
    def initialize(self, slave: Any, values: dict[Port, Any]) -> None:
        from cosim.slave import begin_initialization

        begin_initialization(slave, self.t0, None)
        if values:
            self.set(slave, values)
        slave.fmu.exitInitializationMode()

    def time_at(self, k: int) -> float:
        return self.t0 + k * self.h

    def run(self, slave: Any, first: int, steps: int, inputs: Inputs) -> list[Snap]:
        """Steps first .. first+steps-1 (time t0 + k h, never accumulated), outputs after each.

        `inputs` are held, or a function of the step index k (a deterministic profile).
        A discarded step is redone as `advance` says; StepDiscarded when it cannot be.
        """
        snaps: list[Snap] = []
        for k in range(first, first + steps):
            values = inputs(k) if callable(inputs) else inputs
            if values:
                self.set(slave, values)
            try:
                self.advance(slave, self.time_at(k), self.time_at(k + 1))
            except StepDiscarded as stop:
                stop.step = k
                raise
            snaps.append(self.snap(slave))
        return snaps

    @property
    def can_redo(self) -> bool:
        """A discarded step can be redone: from a saved state, with another step size."""
        return self.variable_step and self.can_state

    def advance(self, slave: Any, t: float, t_end: float, depth: int = 0) -> None:
        """fmi2DoStep from t to t_end. On fmi2Discard (section 4.2.2) the step is redone
        from the FMU state saved before it, as two halves, where the FMU allows it
        (canHandleVariableCommunicationStepSize and canGetAndSetFMUstate); otherwise, or
        when the FMU ends the simulation (fmi2Terminated), StepDiscarded."""
        from fmpy.fmi1 import FMICallException

        state = slave.fmu.getFMUstate() if self.can_redo and self.save_states else None
        try:
            mark = len(slave.messages)
            try:
                slave.fmu.doStep(t, t_end - t)
                return
            except FMICallException as err:
                if err.status != 2:
                    raise
            said = [text for st, text in slave.messages[mark:] if st != "ok"]
            why = (f"fmi2DoStep({t:.10g}, {t_end - t:.6g}) returned fmi2Discard"
                   + (f" ({_first_line(said[-1])})" if said else ""))
            terminated, last = _slave_status(slave)
            if terminated:
                raise StepDiscarded(f"the FMU ended the simulation at t = {last} ({why}, "
                                    "fmi2Terminated true)", terminated=True)
            if state is None:
                reason = ("canHandleVariableCommunicationStepSize is false"
                          if not self.variable_step else
                          "canGetAndSetFMUstate is false, so the step cannot be redone"
                          if not self.can_state else
                          "no state was saved before it (the probe run met no discard)")
                raise StepDiscarded(f"{why}; not redone: {reason}", redoable=self.can_redo)
            if depth >= _MAX_HALVINGS:
                raise StepDiscarded(f"{why}, still at 1/{2 ** depth} of the step")
            slave.fmu.setFMUstate(state)
            self.retries += 1
            middle = t + 0.5 * (t_end - t)
            self.advance(slave, t, middle, depth + 1)
            self.advance(slave, middle, t_end, depth + 1)
        finally:
            if state is not None:
                slave.fmu.freeFMUstate(state)

    def simulate(self, slave: Any, values: dict[Port, Any], steps: int,
                 inputs: Inputs | None = None) -> list[Snap]:
        """Initialise with `values`, then `steps` steps with `inputs` (default: held values)."""
        self.initialize(slave, values)
        if inputs is None:
            inputs = {p: v for p, v in values.items() if p.causality == "input"}
        return [self.snap(slave)] + self.run(slave, 0, steps, inputs)

    def probe(self) -> None:
        """One run at the start values, to find where the FMU stops taking steps (a discard
        that cannot be redone, or its own end of the simulation); later runs stop before."""
        if self._probed:
            return
        s = self.open("validator-probe")
        try:
            self.initialize(s, self.start_inputs)
            self.run(s, 0, self.steps, self.start_inputs)
        except StepDiscarded as stop:
            if stop.redoable and not self.save_states:  # again, saving states to redo
                self.free(s)
                self.save_states = True
                return self.probe()
            self.steps = stop.step
            self.end_note = f"; runs end after {stop.step} step(s): {stop}"
        finally:
            if s in self.live:
                self.free(s)
        self._probed = True

    def need_steps(self, n: int = 1) -> None:
        if self.steps < n:
            raise CheckPartial(f"needs {n} step(s) before the FMU stops{self.end_note}")

    def difference(self, a: list[Snap], b: list[Snap]) -> str | None:
        """Where two recorded runs first differ (bit for bit), or None."""
        if len(a) != len(b):
            return f"{len(a)} against {len(b)} points"
        real_names = [p.name for p in self.outputs if p.type == "Real"]
        other_names = [p.name for p in self.outputs if p.type != "Real"]
        for k, ((ra, oa), (rb, ob)) in enumerate(zip(a, b, strict=True)):
            if ra != rb:
                n = len(real_names)
                va, vb = struct.unpack(f"<{n}d", ra), struct.unpack(f"<{n}d", rb)
                i = next(i for i in range(n) if ra[8 * i:8 * i + 8] != rb[8 * i:8 * i + 8])
                return f"point {k}: {real_names[i]} = {va[i]!r} against {vb[i]!r}"
            if oa != ob:
                i = next(i for i in range(len(oa)) if oa[i] != ob[i])
                return f"point {k}: {other_names[i]} = {oa[i]!r} against {ob[i]!r}"
        return None

    def bad_log(self, slave: Any, since: int = 0) -> list[str]:
        return [f"{status}: {text}" for status, text in slave.messages[since:]
                if status in ("discard", "error", "fatal")]

    def run_note(self) -> str:
        """What the detail should say about shortened runs and redone steps."""
        redone = (f"; {self.retries} discarded step(s) redone with smaller steps"
                  if self.retries else "")
        return self.end_note + redone


def _slave_status(slave: Any) -> tuple[bool, str]:
    """(fmi2Terminated, fmi2LastSuccessfulTime as text) after a discard; an FMU may
    answer fmi2Discard to either (section 4.2.3), which reads as not terminated."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

    try:
        terminated = bool(slave.fmu.getBooleanStatus(fmi2Terminated))
    except Exception:  # status not available: the FMU did not say it wants to end
        terminated = False
    try:
        last = f"{slave.fmu.getRealStatus(fmi2LastSuccessfulTime):.10g}"
    except Exception:
        last = "(not reported)"
    return terminated, last


def _first_line(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else ""


def _status_of(call: Callable[..., Any], *args: Any) -> int:
    """Run one FMI call; its status (0 when it returned normally)."""
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as err:
        return int(err.status)
    return 0


# ------------------------------------------------------------------------- the checks
def _check_sequence(hz: _Harness) -> str:
    n = hz.steps
    s = hz.open()
    first = hz.simulate(s, hz.start_inputs, n)
    s.fmu.reset()
    second = hz.simulate(s, hz.start_inputs, n)
    s.fmu.terminate()
    hz.live.remove(s)
    s.free(terminate=False)  # freeInstance, checked by FMPy like every other call
    if (diff := hz.difference(first, second)) is not None:
        raise CheckFailed(f"the run after fmi2Reset differs from the first (section 2.1.6: "
                          f"after fmi2Reset the FMU is as after fmi2Instantiate): {diff}")
    done = (f"{n} steps of {hz.h:g} s, reset, same again: {len(hz.outputs)} output(s) "
            f"identical bit for bit at {n + 1} points{hz.run_note()}")
    bad = [text for text in hz.bad_log(s) if not text.startswith("discard")]
    if bad:  # allowed (2.1.5: logging is free), but an importer takes them for failures
        raise CheckFailed(f"{len(bad)} message(s) at error or worse while every call returned "
                          f"fmi2OK, the first: {_first_line(bad[0])}; {done}",
                          severity="warning")
    return done


def _perturbation(hz: _Harness) -> tuple[dict[Port, Any], str]:
    """Values for the 'other' instance: perturbed inputs, else perturbed parameters."""
    # a different size per variable: equal steps on a reference and its measurement
    # would cancel in a controller's error and change nothing
    changed = {p: v for i, p in enumerate(hz.inputs)
               if (v := perturbed(p, 1.0 / (1.0 + 0.7 * i))) is not None}
    if changed:
        return {**hz.start_inputs, **changed}, "inputs"
    params = [p for p in hz.ports if p.causality == "parameter"]
    return {p: v for i, p in enumerate(params)
            if (v := perturbed(p, 1.0 / (1.0 + 0.7 * i))) is not None}, "parameters"


def _check_instances(hz: _Harness) -> str:
    n = hz.steps
    solo = hz.open("validator-solo")
    reference = hz.simulate(solo, hz.start_inputs, n)
    hz.free(solo)
    other_values, what = _perturbation(hz)
    a, b, c = hz.open("validator-a"), hz.open("validator-b"), hz.open("validator-c")
    hz.initialize(a, hz.start_inputs)
    hz.initialize(c, hz.start_inputs)
    b_note = ""
    try:
        hz.initialize(b, other_values)
    except Exception as err:  # the other instance may refuse its values: it is not checked
        b_note = f"; the perturbed instance failed to initialise ({err})"
    b_inputs = {p: v for p, v in other_values.items() if p.causality == "input"}
    runs: dict[str, list[Snap]] = {"a": [hz.snap(a)], "b": [], "c": [hz.snap(c)]}
    if not b_note:
        runs["b"].append(hz.snap(b))
    for k in range(n):
        for key, slave, inputs in (("a", a, hz.start_inputs), ("b", b, b_inputs),
                                   ("c", c, hz.start_inputs)):
            if key == "b" and b_note:
                continue
            try:
                runs[key] += hz.run(slave, k, 1, inputs)
            except Exception as err:
                if key != "b":
                    raise
                b_note = f"; the perturbed instance stopped at step {k} ({err})"
    for key in ("a", "c"):
        if (diff := hz.difference(reference, runs[key])) is not None:
            raise CheckFailed(f"instance {key.upper()} (start values, run beside an instance "
                              f"with other {what}) differs from a run alone: {diff}")
    moved = sum(x != y for x, y in zip(runs["a"], runs["b"], strict=False))
    hz.free_all()
    names = ", ".join(p.name for p, v in other_values.items()
                      if v != hz.start_inputs.get(p, _default(p))) or "none"
    return (f"A and C (start values) identical to a run alone over {n} steps while B ran "
            f"with other {what} ({names}); B's outputs differed at {moved} of "
            f"{len(runs['b'])} points{b_note}{hz.run_note()}")


def _rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:  # not Linux: peak RSS is the best available
        import resource

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024


def _check_memory(hz: _Harness) -> str:
    opts = hz.options
    steps = min(1, hz.steps)

    def cycle() -> None:
        s = hz.open("validator-cycle")
        hz.initialize(s, hz.start_inputs)
        hz.run(s, 0, steps, hz.start_inputs)
        hz.free(s)

    for _ in range(opts.memory_warmup):
        cycle()
    before = _rss_bytes()
    for _ in range(opts.memory_cycles):
        cycle()
    growth = (_rss_bytes() - before) / 1e6
    text = (f"RSS {before / 1e6:.1f} MB, +{growth:.2f} MB after {opts.memory_cycles} "
            f"instantiate/initialise/step/free cycles ({1e3 * growth / opts.memory_cycles:.0f} "
            f"kB per cycle; warm-up {opts.memory_warmup} cycles; bound "
            f"{opts.memory_limit_mb:g} MB)")
    if growth >= opts.memory_limit_mb:
        raise CheckFailed(text)
    return text


def _state_profile(hz: _Harness) -> Callable[[int], dict[Port, Any]]:
    """Inputs swinging to both sides of their start values (period 7 steps), so that the
    internal state moves even where the start values are an equilibrium or one side
    saturates a controller."""
    target, what = _perturbation(hz)
    if what != "inputs":
        return lambda k: hz.start_inputs
    start = hz.start_inputs

    def swing(p: Port, v: Any, w: float) -> Any:
        if p.type != "Real":
            return v
        x = start[p] + w * (v - start[p])
        return min(max(x, -math.inf if p.min is None else p.min),
                   math.inf if p.max is None else p.max)

    def profile(k: int) -> dict[Port, Any]:
        w = ((k % 7) - 3) / 3.0
        return {p: swing(p, v, w) for p, v in target.items()}

    return profile


def _state_runs(hz: _Harness, check: Callable[[Callable[[int], dict[Port, Any]]], str]) -> str:
    """Run `check` with the moving profile; if the FMU refuses it, with the start values
    (over which the probe run showed it takes every step)."""
    hz.need_steps(2)
    profile = _state_profile(hz)
    try:
        return check(profile) + hz.run_note()
    except (_InputsRefused, StepDiscarded) as err:
        hz.free_all()
        try:
            result = check(lambda k: hz.start_inputs)
        except _InputsRefused as again:
            raise CheckFailed(f"the run before saving the state failed: {again}") from None
        return result + f" (with start inputs: the moving profile failed: {err})" + \
            hz.run_note()


def _run_to_save_point(hz: _Harness, inputs: Callable[[int], dict[Port, Any]], n: int,
                       name: str) -> Any:
    """An instance initialised and stepped n times; _InputsRefused if that fails."""
    from fmpy.fmi1 import FMICallException

    s = hz.open(name)
    try:
        hz.simulate(s, inputs(0), n, inputs)
    except FMICallException as err:
        raise _InputsRefused(f"{err} {_first_line(s.last_error())}".strip()) from None
    return s


def _check_state(hz: _Harness) -> str:
    serialize = bool(hz.md.coSimulation.canSerializeFMUstate)

    def check(inputs: Callable[[int], dict[Port, Any]]) -> str:
        n = max(1, hz.steps // 2)
        m = max(1, hz.steps - n)
        s = _run_to_save_point(hz, inputs, n, "validator")
        saved = hz.snap(s)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state) if serialize else None
        reference = hz.run(s, n, m, inputs)
        restores = [("fmi2SetFMUstate", state)]
        if blob is not None:
            restores.append(("deserialized state", s.fmu.deSerializeFMUstate(blob)))
        for label, st in restores:
            s.fmu.setFMUstate(st)
            if (diff := hz.difference([saved], [hz.snap(s)])) is not None:
                raise CheckFailed(f"outputs right after restoring the {label} differ: {diff}")
            if (diff := hz.difference(reference, hz.run(s, n, m, inputs))) is not None:
                raise CheckFailed(f"the {m} steps after restoring the {label} differ: {diff}")
        for _, st in restores:
            s.fmu.freeFMUstate(st)
        hz.free(s)
        moved = sum(r != saved for r in reference)
        how = "get/set and serialize/deserialize" if blob is not None else \
            "get/set (canSerializeFMUstate is false)"
        return (f"{how}: saved after {n} steps; the {m} steps after each restore identical bit "
                f"for bit ({len(blob) if blob else 0} bytes serialized; outputs moved at "
                f"{moved} of {m} points)")

    return _state_runs(hz, check)


def _check_state_new_instance(hz: _Harness) -> str:
    def check(inputs: Callable[[int], dict[Port, Any]]) -> str:
        n = max(1, hz.steps // 2)
        m = max(1, hz.steps - n)
        s = _run_to_save_point(hz, inputs, n, "validator")
        saved = hz.snap(s)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        s.fmu.freeFMUstate(state)
        reference = hz.run(s, n, m, inputs)
        hz.free(s)
        problem = _restore_in_new(hz, blob, saved, reference, n, m, inputs, initialise=False)
        if problem is None:
            return (f"deserialized into a new, uninitialised instance: the {m} steps identical "
                    "bit for bit")
        fallback = _restore_in_new(hz, blob, saved, reference, n, m, inputs, initialise=True)
        also = ("; it does work in a new instance that was initialised first" if fallback is None
                else f"; also after initialising the new instance: {fallback}")
        raise CheckFailed(f"new, uninitialised instance: {problem}{also}")

    return _state_runs(hz, check)


def _restore_in_new(hz: _Harness, blob: bytes, saved: Snap, reference: list[Snap], n: int,
                    m: int, inputs: Inputs, initialise: bool) -> str | None:
    from fmpy.fmi1 import FMICallException

    t = hz.open("validator-restored")
    try:
        if initialise:
            hz.initialize(t, hz.start_inputs)
        state = t.fmu.deSerializeFMUstate(blob)
        t.fmu.setFMUstate(state)
        t.fmu.freeFMUstate(state)
        if (diff := hz.difference([saved], [hz.snap(t)])) is not None:
            return f"outputs right after restoring differ: {diff}"
        if (diff := hz.difference(reference, hz.run(t, n, m, inputs))) is not None:
            return f"the {m} steps after restoring differ: {diff}"
        return None
    except FMICallException as err:
        return f"{err} {_first_line(t.last_error())}".strip()
    finally:
        hz.free_all()


def _started(hz: _Harness) -> Any:
    """A new instance, initialised at the start values and one step on."""
    s = hz.open()
    hz.initialize(s, hz.start_inputs)
    hz.run(s, 0, 1, hz.start_inputs)
    return s


def _check_parameters(hz: _Harness) -> str:
    """Set each fixed parameter and constant after initialisation, take a step (section
    4.2.4 forbids fmi2GetXXX right after fmi2SetXXX), read it back."""
    from fmpy.fmi1 import FMICallException

    hz.need_steps(2)
    frozen = frozen_ports(hz.ports)
    s, k = _started(hz), 1
    refused: list[str] = []
    for port in frozen:
        new = perturbed(port)
        if new is None:
            new = _default(port) + 1 if port.type in ("Real", "Integer", "Enumeration") else None
        if new is None:
            continue
        if k >= hz.steps:  # never past where the FMU stops: start over
            s, k = hz.renew(s), 1
        before = hz.get(s, port)
        mark = len(s.messages)
        status = _status_of(hz.set, s, {port: new})
        if status == 4:
            raise CheckFailed(f"setting {port.name} returned fmi2Fatal")
        if status == 3:  # fmi2Error: refused; the instance is unusable, continue on a new one
            refused.append(f"{port.name} (status error)")
            s, k = hz.renew(s), 1
            continue
        try:
            hz.run(s, k, 1, hz.start_inputs)
        except FMICallException as err:
            raise CheckFailed(f"after setting {port.variability} {port.name} (status "
                              f"{_STATUS.get(status, status)}) the next step fails: {err} "
                              f"{_first_line(s.last_error())}") from None
        k += 1
        after = hz.get(s, port)
        logged = [text for st, text in s.messages[mark:] if st in ("warning", "error", "fatal")]
        if after != before:
            raise CheckFailed(f"{port.variability} {port.name} changed from {before!r} to "
                              f"{after!r} after initialisation (FMI 2.0 forbids the importer "
                              "to set it; the FMU does not guard it)")
        if status != 2 and not any(st == "error" for st, _ in s.messages[mark:]):
            raise CheckFailed(f"setting {port.variability} {port.name} was ignored silently "
                              f"(status ok, no error message; {len(logged)} warning(s))")
        refused.append(f"{port.name} ({'status discard' if status == 2 else 'logged error'})")
    hz.free(s)
    return (f"{len(refused)} refused, value unchanged, next step ok: " + ", ".join(refused))


def _check_init_outputs(hz: _Harness) -> str:
    """Masters that propagate initial values (libcosim: one round per FMU, ecos) read the
    outputs in initialization mode; stale values there give a t0 that FMPy-style masters,
    which read them after exitInitializationMode, do not see."""
    inputs, _ = _perturbation(hz)
    params = [p for p in hz.ports if p.causality == "parameter"]
    moved = {**{p: v for i, p in enumerate(params)
                if (v := perturbed(p, 1.0 / (1.0 + 0.7 * i))) is not None}, **inputs}
    label, note = "perturbed inputs and parameters", ""
    try:
        diff = _init_mode_difference(hz, moved)
    except CheckPartial:
        raise
    except Exception as err:  # perturbed values may be refused: fall back to the starts
        hz.free_all()
        label, note = "start values", f" (perturbed values refused: {err})"
        diff = _init_mode_difference(hz, hz.start_inputs)
    if diff is not None:
        raise CheckFailed(f"with {label}, {diff.removeprefix('point 0: ')} (in initialization "
                          "mode against after exitInitializationMode)")
    return (f"{len(hz.outputs)} output(s) identical in initialization mode and after it, "
            f"with {label}{note}")


def _init_mode_difference(hz: _Harness, values: dict[Port, Any]) -> str | None:
    s = hz.open()
    from cosim.slave import begin_initialization

    begin_initialization(s, hz.t0, None)
    hz.set(s, values)
    during = hz.snap(s)
    s.fmu.exitInitializationMode()
    after = hz.snap(s)
    hz.free(s)
    return hz.difference([during], [after])


def _check_bad_inputs(hz: _Harness) -> str:
    """Each invalid value is set at a communication point, then one fmi2DoStep (no redo:
    the discard is the answer being tested). After a discard the FMU is restored to the
    state saved before the step and must take a valid step from there (section 4.2.2;
    fmi2DoStep right after a discard is not allowed, section 4.2.4); without
    canGetAndSetFMUstate the check goes on with a fresh instance."""
    hz.need_steps(2)
    cases = bad_input_cases(hz.ports)
    unbounded = [p.name for p in hz.inputs if p.type == "Real" and p.min is None
                 and p.max is None]
    s, k = _started(hz), 1
    outcomes: dict[str, int] = {}
    problems: list[str] = []
    recovered = 0
    for port, bad in cases:
        label = f"{port.name} = {bad!r}"
        hz.progress(label)
        if k >= hz.steps:
            s, k = hz.renew(s), 1
        if hz.can_state:
            hz.progress(f"fmi2GetFMUstate before {label}")
        saved = s.fmu.getFMUstate() if hz.can_state else None
        hz.progress(label)
        mark = len(s.messages)
        t = hz.time_at(k)
        status = _status_of(hz.set, s, {**hz.start_inputs, port: bad})
        where = "fmi2SetReal" if port.type == "Real" else "fmi2SetInteger"
        if status in (0, 1):
            where = "fmi2DoStep"
            status = _status_of(s.fmu.doStep, t, hz.h)
        message = [text for st, text in s.messages[mark:] if st != "ok"]
        name = _STATUS.get(status, str(status))
        outcomes[name] = outcomes.get(name, 0) + 1
        if status in (0, 1):
            problems.append(f"{label} accepted (status {name})")
            k += 1
        else:
            if not message:
                problems.append(f"{label}: {name} from {where} without a logged message")
            if status == 2 and saved is not None:
                try:  # restore the state before the step, then a valid step from there
                    s.fmu.setFMUstate(saved)
                    hz.run(s, k, 1, hz.start_inputs)
                    k += 1
                    recovered += 1
                except Exception as err:
                    problems.append(f"{label}: no recovery after the discard from the state "
                                    f"saved before the step ({err} "
                                    f"{_first_line(s.last_error())})")
                    s, k = hz.renew(s), 1
            else:
                if status not in (2, 3):
                    problems.append(f"{label}: status {name} (expected discard or error)")
                s, k = hz.renew(s), 1
        if saved is not None:
            s.fmu.freeFMUstate(saved)
    hz.free(s)
    summary = ", ".join(f"{v} {kind}" for kind, v in sorted(outcomes.items()))
    if problems:
        raise CheckFailed("; ".join(problems[:4]) + (f" (+{len(problems) - 4} more)"
                                                     if len(problems) > 4 else ""))
    note = (f"; no min/max on {', '.join(unbounded)}: out-of-range not tested" if unbounded
            else "")
    how = (f"recovered from the saved state after {recovered} discard(s)" if hz.can_state
           else "recovery not tested (canGetAndSetFMUstate is false)")
    return (f"{len(cases)} invalid value(s) on {len({p.name for p, _ in cases})} input(s): "
            f"{summary}, each with a message; {how}{note}")


_CHECK_FUNCTIONS: dict[str, Callable[[_Harness], str]] = {
    "sequence": _check_sequence,
    "instances": _check_instances,
    "memory": _check_memory,
    "state": _check_state,
    "state-new-instance": _check_state_new_instance,
    "parameters": _check_parameters,
    "init-outputs": _check_init_outputs,
    "bad-inputs": _check_bad_inputs,
}
_NEEDS_PROBE = {"sequence", "instances", "state", "state-new-instance", "parameters",
                "bad-inputs", "memory"}


def _child_main(job_text: str) -> int:
    """Entry point of a child process: run the checks, one JSON line per event."""
    job = json.loads(job_text)
    options = CheckOptions(**job["options"])
    with open(job["out"], "a", buffering=1) as out:  # line-buffered: survives a crash
        def emit(record: dict[str, Any]) -> None:
            out.write(json.dumps(record) + "\n")
            out.flush()

        hz = _Harness(Path(job["fmu"]), Path(job["unzip"]), options,
                      progress=lambda text: emit({"progress": text}))
        for check in job["checks"]:
            emit({"start": check})
            severity = None
            hz.retries = 0
            try:
                if check in _NEEDS_PROBE:
                    hz.progress("the probe run at the start values")
                    hz.probe()
                    hz.progress("")
                result, detail = "pass", _CHECK_FUNCTIONS[check](hz)
            except CheckFailed as err:
                result, detail, severity = "fail", str(err), err.severity
            except CheckPartial as err:
                result, detail = "partial", str(err)
            except StepDiscarded as err:
                result, detail = "partial", f"{err}; the check stopped there"
            except Exception as err:  # an FMI call failed outside what the check expects
                last = hz.last_messages()
                result, detail = "fail", f"{err}" + (f" ({_first_line(last)})" if last else "")
            finally:
                hz.free_all()
            record = {"check": check, "result": result, "detail": detail}
            if severity:
                record["severity"] = severity
            emit(record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
