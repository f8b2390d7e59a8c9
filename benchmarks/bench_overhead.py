"""The master's cost per FMU per macro step against bare FMPy calls, on a trivial FMU.

    python benchmarks/bench_overhead.py [--fmu-dir DIR] [--steps N] [--repeat R] [--quick]
                                        [--json OUT]

Row (c) of `supercav bench`. A chain of three TestGain FMUs (y = k u: the FMU does next to
nothing, so what is measured is the calling) driven by a constant signal:

- master: `cosim.simulate` on the chain, recording every output at every step (the
  default), so the figure includes the signals, the recording and the status checks; its
  wall time less that of a 10-step run, so that instantiation and initialisation (which
  the bare loops leave out) cancel;
- bare FMPy: the loop one writes by hand on FMPy's FMU2Slave, per FMU per step
  `setReal([u], [x])`, `doStep(t, h)`, `getReal([y])`;
- raw calls: the same three calls through the FMI functions themselves (ctypes, arrays
  made once), the floor that any Python master pays.

Microseconds per FMU per macro step; runs interleave and each figure is the best of R (the
machine may have other work: only ever slower). The TestGain FMU is built with the test
FMUs (`supercav build --testing`); it is built into the FMU folder when missing.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
for _p in (str(ROOT), str(HERE)):
    if _p not in sys.path:  # run as a script from anywhere
        sys.path.insert(0, _p)

N_FMUS = 3
H = 1e-3
SHORT = 10  # steps of the run whose wall time is the master's fixed cost
SYSTEM = """
[components.g1]
fmu = "TestGain.fmu"
parameters = {{ k = 1.0 }}
[components.g2]
fmu = "TestGain.fmu"
parameters = {{ k = 1.0 }}
[components.g3]
fmu = "TestGain.fmu"
parameters = {{ k = 1.0 }}
[signals.u]
kind = "constant"
value = 1.5
targets = "g1.u"
[connections]
"g1.y" = "g2.u"
"g2.y" = "g3.u"
[experiment]
stop_time = {stop}
step = {step}
"""


def _open_chain(fmu_dir: Path) -> list[Any]:
    from cosim.slave import initialize, open_slave

    slaves = [open_slave(fmu_dir / "TestGain.fmu", instance_name=f"g{i}")
              for i in range(1, N_FMUS + 1)]
    for s in slaves:
        initialize(s, values={"k": 1.0})
    return slaves


def bare(fmu_dir: Path, steps: int) -> float:
    slaves = _open_chain(fmu_dir)
    try:
        fmus = [(s.fmu, [s.vr["u"]], [s.vr["y"]]) for s in slaves]
        x = [1.5]
        start = time.perf_counter()
        for k in range(steps):
            t = k * H
            y = x
            for fmu, vu, vy in fmus:
                fmu.setReal(vu, y)
                fmu.doStep(t, H)
                y = fmu.getReal(vy)
        return time.perf_counter() - start
    finally:
        for s in slaves:
            s.free()


def raw_calls(fmu_dir: Path, steps: int) -> float:
    slaves = _open_chain(fmu_dir)
    try:
        calls = []
        for s in slaves:
            f = s.fmu._functions
            vu = (ctypes.c_uint * 1)(s.vr["u"])
            vy = (ctypes.c_uint * 1)(s.vr["y"])
            calls.append((s.fmu.component, f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"],
                          vu, vy))
        value = (ctypes.c_double * 1)(1.5)
        start = time.perf_counter()
        for k in range(steps):
            t = k * H
            for handle, set_real, do_step, get_real, vu, vy in calls:
                set_real(handle, vu, 1, value)
                do_step(handle, t, H, 1)
                get_real(handle, vy, 1, value)
        return time.perf_counter() - start
    finally:
        for s in slaves:
            s.free()


def master(system: Any) -> float:
    from cosim.master import simulate

    result = simulate(system, progress=False)
    if not result.ok:
        raise RuntimeError(result.status_line())
    return result.wall_time


def measure(fmu_dir: Path, steps: int, repeat: int) -> dict[str, Any]:
    from cosim.build import build_all
    from cosim.system import load_system

    if not (fmu_dir / "TestGain.fmu").is_file():
        build_all(fmu_dir, names=["TestGain"])
    best = {"master": math.inf, "short": math.inf, "bare": math.inf, "raw": math.inf}
    with tempfile.TemporaryDirectory(prefix="supercav_bench_") as tmp:
        path = Path(tmp) / "chain.toml"
        path.write_text(SYSTEM.format(stop=steps * H, step=H))
        system = load_system(path, fmu_dir=fmu_dir)
        short = load_system(path, fmu_dir=fmu_dir, stop_time=SHORT * H)
        master(short)  # warm the imports
        for _ in range(repeat):
            best["master"] = min(best["master"], master(system))
            best["short"] = min(best["short"], master(short))
            best["bare"] = min(best["bare"], bare(fmu_dir, steps))
            best["raw"] = min(best["raw"], raw_calls(fmu_dir, steps))
    us = {k: v / (steps * N_FMUS) * 1e6 for k, v in best.items()}
    us["master"] = (best["master"] - best["short"]) / ((steps - SHORT) * N_FMUS) * 1e6
    ratio = us["master"] / us["bare"]
    rows = [
        {"id": "c", "what": "master: us per FMU per macro step (3 TestGain, recording all)",
         "value": us["master"], "unit": "us", "baseline": "bare FMPy FMU2Slave",
         "baseline_value": us["bare"], "ratio": ratio, "target": "<= 1.5",
         "ok": ratio <= 1.5, "note": ""},
        {"id": "c", "what": "  raw FMI calls through ctypes (the floor)", "value": us["raw"],
         "unit": "us", "baseline": "", "baseline_value": None,
         "ratio": us["raw"] / us["bare"], "target": "", "ok": None, "note": ""},
    ]
    return {"benchmark": "overhead", "rows": rows, "notes": [], "steps": steps,
            "repeat": repeat}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu-dir", default=None, help="default $SUPERCAV_FMU_DIR or build/fmus")
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument("--json", metavar="OUT", help="also write the report as JSON")
    args = p.parse_args(argv)
    from cosim.system import default_fmu_dir

    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else default_fmu_dir()
    steps, repeat = (1000, 2) if args.quick else (args.steps, args.repeat)
    report = measure(fmu_dir, steps, repeat)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    else:
        from cosim.bench import format_table

        print(format_table([report]))
    from bench_loop import _exit_now

    _exit_now()  # the shutdown after pythonfmu FMUs may abort: not this benchmark's business
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
