"""Microseconds per macro step: the master against a bare FMPy loop on the same FMUs.

    python benchmarks/bench_master.py [--fmu-dir build/fmus] [--steps 20000] [--repeat 5]

The test FMUs (build them with `supercav build --testing`) as a chain source -> gain ->
integrator. "bare" is the loop one writes by hand on FMPy's FMU2Slave: per FMU setReal,
doStep, getReal with Python lists. The master adds signals, recording at every step and
the failure checks; "master in-process" is the same loop with the FMUs' slave classes
called directly (`simulate(in_process=True)`). The master's figures are its wall time less
that of a 10-step run, so that instantiation and initialisation (which the bare loop
leaves out) cancel. Runs interleave and the minimum is reported (the machine is shared).
Numbers only; not a test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.master import simulate  # noqa: E402
from cosim.slave import initialize, open_slave  # noqa: E402
from cosim.system import load_system  # noqa: E402

SYSTEM = """
[components.source]
fmu = "TestSource.fmu"
[components.gain]
fmu = "TestGain.fmu"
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


def bare(fmu_dir: Path, steps: int, h: float) -> float:
    slaves = [open_slave(fmu_dir / f"{n}.fmu") for n in ("TestSource", "TestGain",
                                                        "TestIntegrator")]
    try:
        for s in slaves:
            initialize(s)
        a, b, c = (s.fmu for s in slaves)
        ya, ub, yb, uc, yc = (slaves[0].vr["y"], slaves[1].vr["u"], slaves[1].vr["y"],
                              slaves[2].vr["u"], slaves[2].vr["x"])
        start = time.perf_counter()
        for k in range(steps):
            t = k * h
            a.doStep(t, h)
            y = a.getReal([ya])
            b.setReal([ub], y)
            b.doStep(t, h)
            y = b.getReal([yb])
            c.setReal([uc], y)
            c.doStep(t, h)
            c.getReal([yc])
        return time.perf_counter() - start
    finally:
        for s in slaves:
            s.free()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu-dir", default="build/fmus")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    fmu_dir = Path(args.fmu_dir)
    h = 0.001
    short_steps = 10
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "chain.toml"
        path.write_text(SYSTEM.format(stop=args.steps * h))
        system = load_system(path, fmu_dir=fmu_dir)
        short = load_system(path, fmu_dir=fmu_dir, stop_time=short_steps * h)
        times: dict[str, list[float]] = {"master": [], "master in-process": [],
                                         "bare FMPy": []}

        def per_step(in_process: bool) -> float:
            long_run = simulate(system, progress=False, in_process=in_process).wall_time
            short_run = simulate(short, progress=False, in_process=in_process).wall_time
            return (long_run - short_run) / (args.steps - short_steps)

        for _ in range(args.repeat):
            times["master"].append(per_step(False))
            times["master in-process"].append(per_step(True))
            times["bare FMPy"].append(bare(fmu_dir, args.steps, h) / args.steps)
    best = {k: min(v) * 1e6 for k, v in times.items()}
    for name, us in best.items():
        print(f"{name:18s} {us:7.1f} us per macro step (3 FMUs)")
    print(f"master / bare      {best['master'] / best['bare FMPy']:7.2f}")
    print(f"master / in-process {best['master'] / best['master in-process']:6.2f}")


if __name__ == "__main__":
    main()
