"""`supercav bench`: run the scripts under benchmarks/ and print their figures as one table.

The benchmarks are scripts of the source tree (benchmarks/ next to the cosim package), not
part of the installed package: `supercav bench` finds them from an editable install
(`pip install -e .`) or a checkout, and says so when the folder is not there.

Two scripts report rows of the table (each figure against a baseline measured in the same
run, docs/performance.md):

- `loop` (benchmarks/bench_loop.py): (a) the depth scenario over FMI, wall time and
  real-time factor at h = 1e-4 s and at the scenario's step, and the difference of their
  results; (b) the same system in-process (the master's loop with every FMU's slave class
  called directly) and the price of FMI, (a)/(b); (d) what one step of each model costs
  in-process and over FMI; (e) peak resident memory;
- `overhead` (benchmarks/bench_overhead.py): (c) the master's cost per FMU per macro step
  against bare FMPy calls on a trivial FMU;
- `ensemble` (benchmarks/bench_ensemble.py, not run by default: minutes): (f) ensemble
  throughput on 1 and 2 Dask workers and the price of a case against a bare `supercav run`.

The older scripts (`cavity`, `vehicle`, `master`, `dqn_env`) can be named too; they print
their own tables, which follow the main one. The FMUs come from $SUPERCAV_FMU_DIR, else
build/fmus, which is first brought up to date (`supercav build --testing`, idempotent):
benchmarking FMUs built from older sources would measure the wrong code.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

TABLE_SCRIPTS = {"loop": "bench_loop.py", "overhead": "bench_overhead.py",
                 "ensemble": "bench_ensemble.py"}
"""Benchmarks that report rows of the table (they take --json OUT, --fmu-dir, --quick)."""
OTHER_SCRIPTS = {"cavity": "bench_cavity.py", "vehicle": "bench_vehicle.py",
                 "master": "bench_master.py", "dqn_env": "bench_dqn_env.py"}
"""Benchmarks that print their own output, shown after the table."""
QUICK_ARGS = {"cavity": ["--repeat", "1", "--calls", "200"],
              "vehicle": ["--repeat", "1", "--calls", "40"],
              "master": ["--steps", "500", "--repeat", "1"],
              "dqn_env": ["--episodes", "1"]}
DEFAULT = ("loop", "overhead")
NEEDS_FMU_DIR = {"loop", "overhead", "master", "ensemble"}


def benchmarks_dir() -> Path:
    """benchmarks/ of the source tree this cosim package belongs to."""
    folder = Path(__file__).resolve().parent.parent / "benchmarks"
    if not folder.is_dir():
        raise FileNotFoundError(
            f"no benchmarks folder at {folder}: the benchmarks are scripts of the source tree, "
            "not of the installed package; run `supercav bench` from an editable install "
            "(pip install -e . in a checkout of supercav)")
    return folder


def run_benchmarks(names: list[str], quick: bool, repeat: int | None = None) -> int:
    """Run the named benchmarks (default: the table's) and print one table; exit status.
    `repeat`: runs of each timed measurement of `loop` (its default when None)."""
    if repeat is not None and repeat < 1:
        raise ValueError(f"--repeat must be 1 or more, got {repeat}")
    folder = benchmarks_dir()
    chosen = list(dict.fromkeys(names)) or list(DEFAULT)
    known = {**TABLE_SCRIPTS, **OTHER_SCRIPTS}
    unknown = [n for n in chosen if n not in known]
    if unknown:
        raise ValueError(f"unknown benchmark(s) {', '.join(unknown)}; the benchmarks are "
                         f"{', '.join(known)}")
    missing = [known[n] for n in chosen if not (folder / known[n]).is_file()]
    if missing:
        raise FileNotFoundError(f"{folder} lacks {', '.join(missing)}")
    fmu_dir = _fmu_dir() if any(n in NEEDS_FMU_DIR for n in chosen) else None
    reports: list[dict[str, Any]] = []
    texts: list[tuple[str, str]] = []
    failed: list[str] = []
    for name in chosen:
        script = folder / known[name]
        args = ["--fmu-dir", str(fmu_dir)] if name in NEEDS_FMU_DIR else []
        if name in TABLE_SCRIPTS:
            with tempfile.TemporaryDirectory(prefix="supercav_bench_") as tmp:
                out = Path(tmp) / "report.json"
                extra = ["--repeat", str(repeat)] if repeat is not None and name == "loop" else []
                ok, log = _run(script, [*args, *(["--quick"] if quick else []), *extra,
                                        "--json", str(out)])
                if ok and out.is_file():
                    reports.append(json.loads(out.read_text()))
                else:
                    failed.append(name)
                    texts.append((name, log))
        else:
            ok, log = _run(script, [*args, *(QUICK_ARGS.get(name, []) if quick else [])])
            texts.append((name, log))
            if not ok:
                failed.append(name)
    print(format_machine(machine()))
    if quick:
        print("note: --quick runs a fraction of the simulated time: the machinery is "
              "exercised, the figures mean little")
    for rep in reports:
        for note in rep.get("notes", []):
            print(f"note: {note}")
    if reports:
        print(format_table(reports))
    for name, text in texts:
        print(f"\n--- {name} ({known[name]}) ---")
        print(text.rstrip())
    if failed:
        print(f"supercav bench: {', '.join(failed)} failed", file=sys.stderr)
        return 1
    return 0


def _fmu_dir() -> Path:
    from .system import FMU_DIR_ENV, default_fmu_dir

    folder = default_fmu_dir()
    if os.environ.get(FMU_DIR_ENV):
        if not folder.is_dir():
            raise FileNotFoundError(f"${FMU_DIR_ENV} = {folder} is not a folder")
        return folder
    from .build import build_all

    rebuilt = [r.spec.name for r in build_all(folder, include_testing=True) if r.rebuilt]
    if rebuilt:
        print(f"built {', '.join(rebuilt)} into {folder} from the current sources",
              file=sys.stderr)
    return folder


def _run(script: Path, args: list[str]) -> tuple[bool, str]:
    proc = subprocess.run([sys.executable, str(script), *args], capture_output=True,
                          text=True)
    text = proc.stdout + (f"\n{proc.stderr}" if proc.returncode and proc.stderr else "")
    return proc.returncode == 0, text


# ------------------------------------------------------------------------------ the table
def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for module in ("numpy", "fmpy", "pythonfmu"):
        try:
            versions[module] = __import__(module).__version__
        except (ImportError, AttributeError):
            versions[module] = "?"
    from fmus.cavity import compiled
    from fmus.common import native

    kernels = ("compiled" if compiled.library() is not None
               else f"numpy ({native.reason(compiled.NAME)})")
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            **versions, "os": platform.platform(), "cavity_kernels": kernels,
            "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")}


def format_machine(m: dict[str, Any]) -> str:
    return (f"machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy "
            f"{m['numpy']}, FMPy {m['fmpy']}, pythonfmu {m['pythonfmu']}; {m['os']}; "
            f"load average {m['load']:.2f}; cavity kernels "
            f"{m.get('cavity_kernels', '?')}")


def format_table(reports: list[dict[str, Any]]) -> str:
    """One table of the rows of every report."""
    head = ("", "measure", "value", "baseline", "ratio", "target", "")
    table = [head]
    for r in (r for rep in reports for r in rep["rows"]):
        base = ""
        if r.get("baseline_value") is not None:
            base = f"{r['baseline']} {_fmt(r['baseline_value'])}".strip()
        ok = "" if r.get("ok") is None else ("ok" if r["ok"] else "SHORT")
        ratio = "" if r.get("ratio") is None else f"{r['ratio']:.2f}"
        table.append((r["id"], r["what"], f"{_fmt(r['value'])} {r['unit']}".strip(), base,
                      ratio, r.get("target", ""), ok))
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    lines = []
    for j, row in enumerate(table):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(x: float) -> str:
    if x != x:
        return "n/a"
    a = abs(x)
    if a == 0.0:
        return "0"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 1:
        return f"{x:.2f}"
    if a >= 1e-3:
        return f"{x:.4f}"
    return f"{x:.2e}"
