"""Concurrent forced builds into one folder: every one must succeed.

    python benchmarks/bench_concurrent_build.py [--processes 16] [--out DIR] [NAMES ...]

Starts the processes at once, each `supercav build --force --testing --out DIR [NAMES]`
(default: every FMU, the test FMUs too), waits for all, and prints
"<ok> of <n> concurrent builds succeeded in <s> s", then checks that every FMU in DIR is
a complete archive whose stamp matches its sources and that no temporary file is left.
Exit status 1 if anything failed. Each build writes its FMU under a name of its own and
renames it into place (cosim/build.py), so concurrent builds cannot see each other's
half-written files.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def concurrent_builds(out: Path, processes: int, names: list[str]) -> tuple[int, list[str]]:
    """Run `processes` forced builds into `out` at once: (successes, failure messages)."""
    command = [sys.executable, "-m", "cosim", "build", "--force", "--testing", "--out",
               str(out), *names]
    running = [subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True) for _ in range(processes)]
    ok, failures = 0, []
    for proc in running:
        stdout, stderr = proc.communicate(timeout=1800)
        if proc.returncode == 0:
            ok += 1
        else:
            failures.append(f"status {proc.returncode}: {(stderr or stdout).strip()[-300:]}")
    return ok, failures


def check_folder(out: Path, names: list[str]) -> list[str]:
    """Problems with the FMUs in `out`: unreadable archives, stale stamps, leftovers."""
    from cosim.build import _stamp_of, source_hash
    from cosim.catalog import CATALOG

    problems = []
    for item in CATALOG:
        if names and item.name not in names:
            continue
        fmu = out / f"{item.name}.fmu"
        try:
            with zipfile.ZipFile(fmu) as archive:
                bad = archive.testzip()
            if bad:
                problems.append(f"{fmu.name}: member {bad} is corrupt")
            elif _stamp_of(fmu) != source_hash(item):
                problems.append(f"{fmu.name}: stamp does not match the sources")
        except (OSError, zipfile.BadZipFile) as err:
            problems.append(f"{fmu.name}: {err}")
    problems += [f"left behind: {p.name}" for p in out.iterdir() if not p.name.endswith(".fmu")]
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--processes", type=int, default=16)
    parser.add_argument("--out", type=Path, help="folder (default: a temporary one)")
    parser.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="supercav_cbuild_") as tmp:
        out = args.out or Path(tmp)
        start = time.perf_counter()
        ok, failures = concurrent_builds(out, args.processes, args.names)
        took = time.perf_counter() - start
        print(f"{ok} of {args.processes} concurrent builds succeeded in {took:.0f} s")
        for failure in failures:
            print(f"  {failure}")
        problems = check_folder(out, args.names)
        for problem in problems:
            print(f"  {problem}")
    return 1 if failures or problems else 0


if __name__ == "__main__":
    sys.exit(main())
