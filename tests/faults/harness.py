"""The fault-injection suite: every case in a child process, every outcome classified.

Outcomes:
- `handled`: the fault was refused or survived as it should: an FMI status of discard or
  worse with a logged message that says what went wrong (or, for the calls whose status
  pythonfmu 0.7.0 cannot make anything but fmi2OK, an error-level message and a value
  marked as none: NaN, 0, ""); for the command line, the expected exit status, a message
  on stderr and the files the docs promise;
- `silent wrong value`: everything looked fine (or a status without any message), but the
  value, the status or the files are wrong;
- `traceback to the user`: a Python traceback on stderr or in an FMU's log;
- `host crash`: the child died by a signal, Python reported a fatal error, or an FMU
  answered fmi2Fatal (pythonfmu then releases the instance, and the host crashes when it
  frees it);
- `hang`: the child did not finish within its time limit.

`python -m tests.faults [FMU_DIR]` runs the whole suite and prints the table and the
counts; tests/faults/test_faults.py does the same under pytest.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from .fmu_cases import ALONE
from .fmu_cases import CASES as FMU_CASES

REPO = Path(__file__).resolve().parents[2]
HANDLED, SILENT, TRACEBACK, CRASH, HANG = ("handled", "silent wrong value",
                                           "traceback to the user", "host crash", "hang")
OUTCOMES = (HANDLED, SILENT, TRACEBACK, CRASH, HANG)
FMU_TIMEOUT = 40.0
CLI_TIMEOUT = 60.0


@dataclass
class Outcome:
    case: str
    outcome: str
    detail: str
    seconds: float


def _env(tmp: Path, fmu_dir: Path) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "SUPERCAV_FMU_DIR": str(fmu_dir),
           "TMPDIR": str(tmp), "PYTHONFAULTHANDLER": "1"}
    return env


def _crashed(returncode: int, stderr: str) -> str:
    if returncode < 0:
        return f"killed by {signal.Signals(-returncode).name}"
    if "Fatal Python error" in stderr:
        return "Fatal Python error: " + stderr.split("Fatal Python error", 1)[1][:120]
    return ""


# ------------------------------------------------------------------------ FMU cases
def run_fmu_cases(names: list[str], fmu_dir: Path, work: Path) -> list[Outcome]:
    """Run `names` in one child; if it ends badly (a crash, say at exit, or a hang), run
    each case in a child of its own, so that the outcome belongs to the case that had it."""
    outcomes = _fmu_child(names, fmu_dir, work)
    if len(names) > 1 and any(o.outcome in (CRASH, HANG) for o in outcomes):
        return [o for name in names for o in _fmu_child([name], fmu_dir, work)]
    return outcomes


def _fmu_child(names: list[str], fmu_dir: Path, work: Path) -> list[Outcome]:
    tmp = Path(tempfile.mkdtemp(prefix="fmu-", dir=work))
    clock = time.perf_counter()
    limit = FMU_TIMEOUT * len(names)
    try:
        p = subprocess.run([sys.executable, "-X", "faulthandler", "-m",
                            "tests.faults.fmu_cases", ",".join(names), str(fmu_dir)],
                           capture_output=True, text=True, timeout=limit, cwd=tmp,
                           env=_env(tmp, fmu_dir))
    except subprocess.TimeoutExpired:
        return [Outcome(n, HANG, f"no answer in {limit:g} s", limit / len(names))
                for n in names]
    seconds = (time.perf_counter() - clock) / len(names)
    results = {}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            name, _, text = line[len("RESULT "):].partition(" ")
            results[name] = text
    out = []
    for name in names:
        outcome, detail = classify_fmu(p.returncode, results.get(name), p.stderr)
        out.append(Outcome(name, outcome, detail, seconds))
    return out


def classify_fmu(returncode: int, result_text: str | None, stderr: str) -> tuple[str, str]:
    crash = _crashed(returncode, stderr)
    if crash:
        return CRASH, crash
    if "Traceback" in stderr:
        return TRACEBACK, stderr.strip().splitlines()[-1][:200]
    if returncode != 0 or result_text is None:
        return CRASH, f"exit status {returncode} without a result: {stderr.strip()[-200:]}"
    result = json.loads(result_text)
    statuses, messages = result["statuses"], result["messages"]
    texts = [text for _, text in messages]
    if 4 in statuses or any("Fatal py exception" in t for t in texts):
        return CRASH, "fmi2Fatal: " + next((t for t in texts if "Fatal" in t), "")[:200]
    if any("Traceback" in t for t in texts):
        return TRACEBACK, "a Python traceback in the FMU's log"
    if not result["values_ok"]:
        return SILENT, f"statuses {statuses}; messages {texts[-2:]}"
    if result["refusal"]:
        complaints = [t for status, t in messages if status in ("discard", "error")]
        said = [t for t in complaints if result["expect"] in t]
        if not said:
            return SILENT, (f"statuses {statuses}, no message saying {result['expect']!r}: "
                            f"{complaints[-2:]}")
        return HANDLED, said[-1][:160]
    return HANDLED, result.get("note", f"statuses {statuses}")


def fmu_groups(size: int = 6) -> list[list[str]]:
    """The FMU cases in groups of at most `size` sharing a child, by the FMU they load
    first (so a heavy import is paid once per group); ALONE cases alone."""
    import inspect

    def first_fmu(name: str) -> str:
        source = inspect.getsource(FMU_CASES[name])
        for fmu in ("Cavity", "Vehicle", "PitchADRC"):
            if f'"{fmu}"' in source:
                return fmu
        return "TestIntegrator"

    groups: list[list[str]] = [[n] for n in FMU_CASES if n in ALONE]
    by_fmu: dict[str, list[str]] = {}
    for name in FMU_CASES:
        if name not in ALONE:
            by_fmu.setdefault(first_fmu(name), []).append(name)
    for names in by_fmu.values():
        groups += [names[k:k + size] for k in range(0, len(names), size)]
    return groups


# ------------------------------------------------------------------------ CLI cases
@dataclass
class CliCase:
    name: str
    args: list[str]
    status: int
    says: str = ""                     # a fragment stderr must hold
    check: Callable[[Path], str] | None = None  # "" when the files are right
    prepare: Callable[[Path, Path], None] | None = None  # (folder, fmu_dir)
    send: int | None = None            # a signal, sent once the run records


CHAIN = """
name = "chain"
[components.source]
fmu = "TestSource.fmu"
[components.gain]
fmu = "TestGain.fmu"
parameters = {{ k = 3.0 }}
[components.integ]
fmu = "TestIntegrator.fmu"
[connections]
"source.y" = "gain.u"
"gain.y" = "integ.u"
[experiment]
stop_time = {stop}
step = 0.001
[record]
variables = ["source.y", "gain.y", "integ.x"]
"""


def _write_chain(folder: Path, _fmu_dir: Path, stop: float = 1.0) -> None:
    (folder / "chain.toml").write_text(CHAIN.format(stop=stop))


def _long_chain(folder: Path, fmu_dir: Path) -> None:
    _write_chain(folder, fmu_dir, stop=1e7)


def _damaged(suffix: str) -> Callable[[Path, Path], None]:
    """An FMU whose Linux libraries ending in `suffix` are cut to a third."""
    def prepare(folder: Path, fmu_dir: Path) -> None:
        _write_chain(folder, fmu_dir)
        _rewrite_fmu(fmu_dir / "TestGain.fmu", folder / "Damaged.fmu",
                     lambda name, data: data[: len(data) // 3]
                     if name.startswith("binaries/linux64/") and name.endswith(suffix)
                     else data)
    return prepare


def _broken_source(folder: Path, fmu_dir: Path) -> None:
    _write_chain(folder, fmu_dir)

    def edit(name: str, data: bytes) -> bytes:
        if name.startswith("resources/supercav_testgain") and name.endswith(".py"):
            return data + b"\ndef broken(:\n"
        return data
    _rewrite_fmu(fmu_dir / "TestGain.fmu", folder / "Broken.fmu", edit)


def _absolute_entry(folder: Path, fmu_dir: Path) -> None:
    target = folder / "Absolute.fmu"
    shutil.copy(fmu_dir / "TestGain.fmu", target)
    with zipfile.ZipFile(target, "a") as archive:
        archive.writestr("/etc/supercav-was-here", "an absolute path")


def _rewrite_fmu(source: Path, target: Path, edit: Callable[[str, bytes], bytes]) -> None:
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for info in old.infolist():
            new.writestr(info, edit(info.filename, old.read(info.filename)))


def _existing_results(folder: Path, fmu_dir: Path) -> None:
    _write_chain(folder, fmu_dir)
    (folder / "out").mkdir()
    (folder / "out" / "results.csv").write_text('"time"\n0.0\n')


def _file_as_out(folder: Path, fmu_dir: Path) -> None:
    _write_chain(folder, fmu_dir)
    (folder / "out").write_text("not a folder")


def _partial(status: str = "interrupted") -> Callable[[Path], str]:
    """results.csv with samples, metrics.json with `status`, no temporary files left."""
    def check(folder: Path) -> str:
        out = folder / "out"
        csv = out / "results.csv"
        if not csv.is_file():
            return "no results.csv"
        rows = len(csv.read_text().splitlines()) - 1
        if rows < 2:
            return f"results.csv has {rows} sample(s)"
        metrics = json.loads((out / "metrics.json").read_text())
        if metrics.get("status") != status:
            return f"metrics.json status {metrics.get('status')!r}, expected {status!r}"
        return _nothing_left(folder)
    return check


def _nothing_left(folder: Path) -> str:
    left = sorted(p.name for p in (folder / "tmp").iterdir())
    left += sorted(p.name for p in folder.iterdir() if p.name.startswith("."))
    return f"left behind: {left}" if left else ""


def _replaced(folder: Path) -> str:
    rows = len((folder / "out" / "results.csv").read_text().splitlines())
    return "" if rows == 1002 else f"results.csv has {rows} lines, expected 1002"


def _kept(folder: Path) -> str:
    text = (folder / "out" / "results.csv").read_text()
    return "" if text == '"time"\n0.0\n' else "the existing results were changed"


def _unchanged_file(folder: Path) -> str:
    return "" if (folder / "out").read_text() == "not a folder" else "the file was changed"


RUN = ["run", "chain.toml", "--quiet", "--out", "out"]
DEPTH = ["run", "depth-dqn-adrc", "--quiet", "--out", "out", "--stop-time", "0.01"]
CLI_CASES = [
    *(CliCase(f"vehicle_{label}", [*DEPTH, "--set", f"vehicle.{setting}"], 2,
              f"in vehicle: Vehicle: initialisation will fail: {fragment}")
      for label, setting, fragment in (
          ("mass_negative", "mass=-7.6", "parameter mass = -7.6"),
          ("mass_zero", "mass=0", "mass = 0.0 must be finite and > 0"),
          ("rho_negative", "rho=-1", "parameter rho = -1.0"),
          ("initial_velocity_zero", "initial_velocity.x=0", "initial_velocity.x = 0.0"),
          ("initial_velocity_backwards", "initial_velocity.x=-70",
           "initial_velocity.x = -70.0"))),
    CliCase("sigint_keeps_partial_results", RUN, 130, "interrupted by SIGINT",
            _partial(), _long_chain, signal.SIGINT),
    CliCase("sigterm_keeps_partial_results", RUN, 143, "interrupted by SIGTERM",
            _partial(), _long_chain, signal.SIGTERM),
    CliCase("sighup_keeps_partial_results", RUN, 129, "interrupted by SIGHUP",
            _partial(), _long_chain, signal.SIGHUP),
    CliCase("depth_1e6_s_records_and_is_interrupted",
            ["run", "depth-dqn-adrc", "--quiet", "--out", "out", "--stop-time", "1e6",
             "--step", "1e-3"], 130, "interrupted by SIGINT", _partial(), None,
            signal.SIGINT),
    CliCase("out_is_an_existing_file", RUN, 1, "is an existing file, not a folder",
            _unchanged_file, _file_as_out),
    CliCase("out_holds_results_without_force", RUN, 1, "pass --force", _kept,
            _existing_results),
    CliCase("out_holds_results_with_force", [*RUN, "--force"], 0, "", _replaced,
            _existing_results),
    CliCase("damaged_binaries", [*RUN, "--swap", "gain=Damaged.fmu"], 2, "is truncated",
            lambda f: _nothing_left(f), _damaged(".so")),
    CliCase("damaged_library_behind_the_loader", [*RUN, "--swap", "gain=Damaged.fmu"], 2,
            "TestGain.pythonfmu.so is truncated", lambda f: _nothing_left(f),
            _damaged(".pythonfmu.so")),
    CliCase("broken_python_source", [*RUN, "--swap", "gain=Broken.fmu"], 2, "SyntaxError",
            lambda f: _nothing_left(f), _broken_source),
    CliCase("validate_absolute_zip_entry", ["validate", "Absolute.fmu"], 1,
            "", None, _absolute_entry),
    CliCase("set_on_a_connected_input", [*RUN, "--set", "gain.u=5"], 1,
            "input gain.u is driven by source.y", None, _write_chain),
    CliCase("swap_repeated", [*RUN, "--swap", "gain=TestGain.fmu", "--swap",
                              "gain=TestGain.fmu"], 1, "given 2 times", None, _write_chain),
    CliCase("unknown_option", [*RUN, "--bogus"], 1, "unrecognized arguments", None,
            _write_chain),
]


def _validate_says_absolute(stdout: str) -> bool:
    return "is an absolute path" in stdout


def run_cli_case(case: CliCase, fmu_dir: Path, work: Path) -> Outcome:
    folder = work / f"cli-{case.name}"
    (folder / "tmp").mkdir(parents=True)
    if case.prepare is not None:
        case.prepare(folder, fmu_dir)
    args = [*case.args]
    if args[0] == "validate":
        args = [*args, "--fmu-dir", str(folder)]
    clock = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "cosim", *args],
                            cwd=folder, env=_env(folder / "tmp", fmu_dir), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        if case.send is not None:
            _signal_once_recording(proc, folder, case.send)
        stdout, stderr = proc.communicate(timeout=CLI_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return Outcome(case.name, HANG, f"no exit in {CLI_TIMEOUT:g} s", CLI_TIMEOUT)
    seconds = time.perf_counter() - clock
    crash = _crashed(proc.returncode, stderr)
    if crash:
        return Outcome(case.name, CRASH, crash, seconds)
    if "Traceback" in stderr:
        return Outcome(case.name, TRACEBACK, stderr.strip().splitlines()[-1][:200], seconds)
    problems = []
    if proc.returncode != case.status:
        problems.append(f"exit status {proc.returncode}, expected {case.status}")
    if case.says and case.says not in stderr:
        problems.append(f"stderr lacks {case.says!r}: {stderr.strip()[-300:]!r}")
    if args[0] == "validate" and not _validate_says_absolute(stdout):
        problems.append("validate did not report the absolute entry")
    if case.check is not None and not problems:
        found = case.check(folder)
        if found:
            problems.append(found)
    if problems:
        return Outcome(case.name, SILENT, "; ".join(problems), seconds)
    last = stderr.strip().splitlines()[-1] if stderr.strip() else f"exit {proc.returncode}"
    return Outcome(case.name, HANDLED, last[:160], seconds)


def _signal_once_recording(proc: subprocess.Popen, folder: Path, signum: int) -> None:
    """Send `signum` once the run has flushed its first block of samples to disk."""
    deadline = time.monotonic() + CLI_TIMEOUT / 2
    while time.monotonic() < deadline and proc.poll() is None:
        spools = list(folder.glob(".out.partial-*/supercav-samples-*"))
        if any(p.stat().st_size > 0 for p in spools if p.exists()):
            break
        time.sleep(0.05)
    if proc.poll() is None:
        proc.send_signal(signum)


# ------------------------------------------------------------------------ the suite
def run_suite(fmu_dir: Path, workers: int = 2) -> list[Outcome]:
    work = Path(tempfile.mkdtemp(prefix="supercav-faults-"))
    try:
        jobs: list[Callable[[], list[Outcome]]] = []
        # the slow ones first, so that two workers finish together
        jobs += [lambda c=c: [run_cli_case(c, fmu_dir, work)] for c in CLI_CASES]
        jobs += [lambda g=g: run_fmu_cases(g, fmu_dir, work) for g in fmu_groups()]
        with ThreadPoolExecutor(workers) as pool:
            return [o for found in pool.map(lambda job: job(), jobs) for o in found]
    finally:
        shutil.rmtree(work, ignore_errors=True)


def counts(outcomes: list[Outcome]) -> Counter:
    found = Counter(o.outcome for o in outcomes)
    return Counter({name: found.get(name, 0) for name in OUTCOMES})


def report(outcomes: list[Outcome]) -> str:
    width = max(len(o.case) for o in outcomes)
    lines = [f"{o.case:{width}s}  {o.outcome:22s} {o.seconds:5.1f} s  {o.detail}"
             for o in outcomes]
    total = counts(outcomes)
    lines.append(f"{len(outcomes)} cases: " + ", ".join(f"{n} {k}" for k, n in total.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv:
        fmu_dir = Path(argv[0])
    else:
        from cosim.build import build_all

        fmu_dir = Path(tempfile.mkdtemp(prefix="supercav-fault-fmus-"))
        build_all(fmu_dir, include_testing=True)
    clock = time.perf_counter()
    outcomes = run_suite(fmu_dir)
    print(report(outcomes))
    print(f"wall time {time.perf_counter() - clock:.1f} s")
    bad = sum(n for k, n in counts(outcomes).items() if k != HANDLED)
    return 1 if bad else 0
