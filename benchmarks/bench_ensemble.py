"""Ensemble throughput with 1 and 2 workers, and the price of a case against a bare run.

    python benchmarks/bench_ensemble.py [--fmu-dir DIR] [--cases N] [--stop-time T]
                                        [--quick] [--json OUT]

Rows (f) of `supercav bench ensemble`. The cases are the `robustness` study's (the depth
manoeuvre with the Sensor FMU, ADRC and PID alternating, plant and sensor spread), cut to
`--stop-time` so that the benchmark takes minutes:

- throughput: cases per minute of `run_ensemble` on a LocalCluster of 1, then 2 worker
  processes (one thread each), from the first case submitted to the last one finished
  (the cluster's start-up is reported apart); the scaling is the ratio of the two;
- per case: the mean wall time of a case inside the 1-worker ensemble after its first
  (the FMUs are loaded by then and reused), against `supercav run` of the same case in a
  fresh process (interpreter start, imports, unpacking and instantiating the FMUs, the
  run, writing results.csv) and against `cosim.master.simulate` of it in this process
  with fresh instances.

On a machine with other work the 2-worker figure suffers first: the load average is
printed with the table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))


def _ensemble(spec: Any, cases: int, workers: int, fmu_dir: Path, tmp: Path) -> Any:
    from cosim.ensemble import run_ensemble

    clock = time.perf_counter()
    run = run_ensemble(spec, tmp / f"w{workers}", n_cases=cases, workers=workers,
                       fmu_dir=fmu_dir, build=False, progress=False)
    run.total = time.perf_counter() - clock
    bad = {r["status"] for r in run.rows.values()} - {"ok"}
    if bad:
        raise RuntimeError(f"{workers}-worker ensemble had cases with status {bad}")
    return run


def measure(fmu_dir: Path, cases: int, stop_time: float) -> dict[str, Any]:
    from cosim.ensemble import load_spec
    from cosim.ensemble.sampling import make_cases, nominal_values
    from cosim.master import simulate
    from cosim.system import load_system

    spec = load_spec("robustness")
    spec.stop_time = stop_time
    with tempfile.TemporaryDirectory(prefix="supercav_bench_ens_") as tmp_name:
        tmp = Path(tmp_name)
        one = _ensemble(spec, cases, 1, fmu_dir, tmp)
        two = _ensemble(spec, cases, 2, fmu_dir, tmp)
        per_case = [one.rows[k]["wall_time_s"] for k in sorted(one.rows)[1:]]
        warm = sum(per_case) / len(per_case)

        # the same case (case 1, the first after the warm-up) run bare
        case = make_cases(spec, 2, nominal=nominal_values(spec, str(fmu_dir)))[1]
        entry = next(e for e in spec.systems if e.label == case.system)
        system_file = tmp / "case.toml"
        system_file.write_text(_toml(entry.raw))
        sets = [f"{k}={v!r}" for k, v in case.overrides.items()]
        cmd = [sys.executable, "-m", "cosim", "run", str(system_file), "--fmu-dir",
               str(fmu_dir), "--stop-time", repr(stop_time), "--quiet", "--out",
               str(tmp / "bare")]
        for s in sets:
            cmd += ["--set", s]
        clock = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        bare = time.perf_counter() - clock
        if proc.returncode != 0:
            raise RuntimeError(f"supercav run failed: {proc.stderr.strip()}")
        system = load_system(system_file, fmu_dir=fmu_dir, overrides=case.overrides,
                             stop_time=stop_time)
        clock = time.perf_counter()
        simulate(system, progress=False)
        inproc = time.perf_counter() - clock

    rate1 = 60.0 * cases / one.compute_wall_time_s
    rate2 = 60.0 * cases / two.compute_wall_time_s
    scaling = rate2 / rate1
    what = f"{cases} robustness cases of {stop_time:g} s"
    rows = [
        {"id": "f", "what": f"ensemble, 1 worker: cases per minute ({what})", "value": rate1,
         "unit": "1/min", "baseline": "", "baseline_value": None, "ratio": None,
         "target": "", "ok": None, "note": ""},
        {"id": "f", "what": "ensemble, 2 workers: cases per minute", "value": rate2,
         "unit": "1/min", "baseline": "1 worker", "baseline_value": rate1,
         "ratio": scaling, "target": ">= 1.7", "ok": scaling >= 1.7, "note": ""},
        {"id": "f", "what": "  rest of the wall time (start-up, files, plots), 1 / 2 workers",
         "value": one.total - one.compute_wall_time_s, "unit": "s",
         "baseline": "2 workers", "baseline_value": two.total - two.compute_wall_time_s,
         "ratio": None, "target": "", "ok": None, "note": ""},
        {"id": "f", "what": "per case in the ensemble (1 worker, FMUs reused)", "value": warm,
         "unit": "s", "baseline": "supercav run", "baseline_value": bare,
         "ratio": warm / bare, "target": "", "ok": None, "note": ""},
        {"id": "f", "what": "  simulate() in-process, fresh FMU instances", "value": inproc,
         "unit": "s", "baseline": "ensemble case", "baseline_value": warm,
         "ratio": inproc / warm, "target": "", "ok": None, "note": ""},
    ]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    notes = [f"load average at the end of the ensemble benchmark: {load:.2f} on "
             f"{os.cpu_count()} cores"]
    return {"benchmark": "ensemble", "rows": rows, "notes": notes, "cases": cases,
            "stop_time": stop_time, "scaling": scaling}


def _toml(raw: dict[str, Any]) -> str:
    """A parsed system file written back as TOML (the subset system files use)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(type(v))

    lines: list[str] = []

    def table(prefix: str, t: dict[str, Any]) -> None:
        plain = {k: v for k, v in t.items() if not isinstance(v, dict)}
        nested = {k: v for k, v in t.items() if isinstance(v, dict)}
        if prefix:
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{json.dumps(k)} = {value(v)}")
        for k, v in nested.items():
            table(f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k), v)

    table("", raw)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu-dir", default=None, help="default $SUPERCAV_FMU_DIR or build/fmus")
    p.add_argument("--cases", type=int, default=16)
    p.add_argument("--stop-time", type=float, default=2.0)
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument("--json", metavar="OUT", help="also write the report as JSON")
    args = p.parse_args(argv)
    from cosim.system import default_fmu_dir

    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else default_fmu_dir()
    cases, stop = (4, 0.2) if args.quick else (args.cases, args.stop_time)
    report = measure(fmu_dir, cases, stop)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    else:
        from cosim.bench import format_table

        for note in report["notes"]:
            print(f"note: {note}")
        print(format_table([report]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
