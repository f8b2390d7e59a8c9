"""Processes that load the FMUs and exit: how many of them exit cleanly.

    python benchmarks/bench_exit.py [--fmu-dir DIR] [--runs N] [--hosts python,ecos]
                                    [--fmus Cavity,Vehicle,...]

- python: N runs of a fresh interpreter that instantiates every FMU through FMPy, takes
  20 steps, frees them and ends normally (no os._exit), so that the interpreter's
  finalisation and every exit handler run;
- ecos: N runs of ecospy's `ecos` (a C++ process, no LD_PRELOAD) on each FMU alone.

Prints one line per host and FMU: "<host> <fmu>: <clean> of <N> exited with status 0",
and the failures' exit status and last output line. Exit status 1 if any run failed.
The FMUs are built into a temporary folder unless --fmu-dir is given. The defect this
watches for was an abort at exit ("corrupted double-linked list"), from pythonfmu's
library destructor writing into freed memory; see docs/compliance.md.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PYTHON_CHILD = textwrap.dedent("""
    import sys
    from cosim.slave import open_slave
    for path in sys.argv[1:]:
        slave = open_slave(path, instance_name="instance")
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
        for k in range(20):
            slave.fmu.doStep(k * 1e-3, 1e-3)
        slave.free()
    print("done")
""")


def python_runs(fmus: list[Path], runs: int) -> tuple[int, list[str]]:
    clean, failures = 0, []
    for _ in range(runs):
        done = subprocess.run([sys.executable, "-c", PYTHON_CHILD, *map(str, fmus)],
                              capture_output=True, text=True, cwd=ROOT, timeout=600)
        if done.returncode == 0 and done.stdout.strip().endswith("done"):
            clean += 1
        else:
            tail = (done.stdout + done.stderr).strip().splitlines()[-1:] or ["no output"]
            failures.append(f"status {done.returncode}: {tail[0]}")
    return clean, failures


def ecos_runs(fmu: Path, runs: int) -> tuple[int, list[str]]:
    from cosim.crosstool import EcosError, run_in_ecos

    clean, failures = 0, []
    for _ in range(runs):
        try:
            run_in_ecos(fmu, 0.02, 1e-3)
            clean += 1
        except EcosError as err:
            failures.append(str(err).splitlines()[0][:200])
    return clean, failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu-dir", type=Path, help="built FMUs (default: build them)")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--hosts", default="python,ecos")
    parser.add_argument("--fmus", help="comma-separated names (default: the catalog's)")
    args = parser.parse_args(argv)
    from cosim.build import build_all
    from cosim.catalog import CATALOG

    names = args.fmus.split(",") if args.fmus else [s.name for s in CATALOG if not s.testing]
    with tempfile.TemporaryDirectory(prefix="supercav_exit_") as tmp:
        folder = args.fmu_dir or Path(tmp)
        if args.fmu_dir is None:
            build_all(folder, names=names)
        fmus = [folder / f"{name}.fmu" for name in names]
        bad = 0
        hosts = args.hosts.split(",")
        if "python" in hosts:
            clean, failures = python_runs(fmus, args.runs)
            print(f"python all {len(fmus)} FMUs: {clean} of {args.runs} exited with status 0")
            for failure in failures:
                print(f"  {failure}")
            bad += len(failures)
        if "ecos" in hosts:
            for fmu in fmus:
                clean, failures = ecos_runs(fmu, args.runs)
                print(f"ecos {fmu.stem}: {clean} of {args.runs} exited with status 0",
                      flush=True)
                for failure in failures:
                    print(f"  {failure}")
                bad += len(failures)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
