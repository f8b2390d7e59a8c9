"""Microseconds per Cavity internal step at the paper's 1e-4 s exchange, in-process.

    python benchmarks/bench_cavity.py [--repeat N] [--steps N]

A held 1.8 m ventilated cavity at 5 m depth and 70 m/s (about 257 slices at dt = 1e-4 s),
the inputs changing every step as in a co-simulation (the position follows the velocity,
the side force wobbles). Rows:

- "FMU doStep": the Cavity FMU's slave object (fmus/cavity/cavity_fmu.py) called in this
  process as an FMI importer would, with no FMI layer: the inputs written into its
  storage, do_step(t, 1e-4) (its input checks, one internal step, the scalar outputs and
  the station geometry for the vehicle);
- "model advance + stations": CavityModel.advance(1e-4, CavityInputs) followed by
  station_geometry_into, the Python API.

Each is timed with the compiled kernel and with the numpy reference (SUPERCAV_KERNELS=
numpy), best of --repeat runs, as wall time and as this thread's CPU time (the machine may
be shared: CPU time leaves out the time other processes hold the core). Numbers only; not
a test.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.cavity.cavity_fmu import Cavity  # noqa: E402
from fmus.cavity.model import (  # noqa: E402
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)
from fmus.common import native  # noqa: E402

DT = 1e-4
SPEED, DEPTH = 70.0, 5.0


def _with_kernels(kernels: str, make: Callable[[], object]) -> object:
    saved = os.environ.get(native.MODE_ENV)
    os.environ[native.MODE_ENV] = kernels
    try:
        return make()
    finally:
        if saved is None:
            os.environ.pop(native.MODE_ENV, None)
        else:
            os.environ[native.MODE_ENV] = saved


def fmu_runner(kernels: str) -> Callable[[int], None]:
    """n steps of the in-process Cavity FMU from where the last call stopped."""
    mdot = steady_ventilation_for_length(1.8, DEPTH, SPEED)

    def make() -> Cavity:
        slave = Cavity(instance_name="cavity", resources=None)
        slave.real[slave.vr["cavitator.position.y"]] = -DEPTH
        slave.real[slave.vr["ventilation.mass_flow"]] = mdot
        slave.real[slave.vr["cavitator.force.x"]] = -2050.0
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        return slave

    slave = _with_kernels(kernels, make)
    assert slave.model.kernels == kernels
    real, vr = slave.real, slave.vr
    ix, i_fy = vr["cavitator.position.x"], vr["cavitator.force.y"]
    clock = {"k": 0}

    def run(n: int) -> None:
        k = clock["k"]
        for i in range(k, k + n):
            t = i * DT
            real[ix] = SPEED * t
            real[i_fy] = 20.0 * math.sin(0.1 * i)
            if not slave.do_step(t, DT):
                raise RuntimeError("the Cavity FMU refused a step")
        clock["k"] = k + n

    return run


def model_runner(kernels: str) -> Callable[[int], None]:
    """n calls of CavityModel.advance(1e-4) + station_geometry_into."""
    params = CavityParams()
    mdot = steady_ventilation_for_length(1.8, DEPTH, SPEED, params)
    model = CavityModel(params, kernels=kernels)
    vel, att = np.array([SPEED, 0.0, 0.0]), np.zeros(3)
    forces = [np.array([-2050.0, 20.0 * math.sin(0.1 * i), 5.0]) for i in range(64)]
    model.initialize(CavityInputs(np.array([0.0, -DEPTH, 0.0]), vel, att, forces[0], mdot))
    block = np.zeros((6, params.station_array.size))
    clock = {"k": 0}

    def run(n: int) -> None:
        k = clock["k"]
        for i in range(k, k + n):
            pos = np.array([SPEED * i * DT, -DEPTH, 0.0])
            model.advance(DT, CavityInputs(pos, vel, att, forces[i & 63], mdot))
            model.station_geometry_into(vel, att, block)
        clock["k"] = k + n

    return run


def best_of(run: Callable[[int], None], steps: int, repeat: int) -> tuple[float, float]:
    """(wall, CPU) microseconds per step, the best of `repeat` timed runs."""
    run(min(steps, 200))  # warm up
    wall, cpu = math.inf, math.inf
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.thread_time()
        run(steps)
        c1, w1 = time.thread_time(), time.perf_counter()
        wall, cpu = min(wall, (w1 - w0) / steps * 1e6), min(cpu, (c1 - c0) / steps * 1e6)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(f"us per internal step of 1e-4 s, best of {args.repeat} x {args.steps} steps "
          f"(load average {load:.2f} on {os.cpu_count()} cores)")
    print(f"{'case':<28}{'compiled':>18}{'numpy':>18}{'numpy/compiled':>16}")
    print(f"{'':<28}{'wall    cpu':>18}{'wall    cpu':>18}{'wall   cpu':>16}")
    for label, runner in (("FMU doStep", fmu_runner),
                          ("model advance + stations", model_runner)):
        fast = best_of(runner("compiled"), args.steps, args.repeat)
        slow = best_of(runner("numpy"), max(args.steps // 10, 50), args.repeat)
        print(f"{label:<28}{fast[0]:>10.1f}{fast[1]:>8.1f}{slow[0]:>10.1f}{slow[1]:>8.1f}"
              f"{slow[0] / fast[0]:>9.1f}{slow[1] / fast[1]:>7.1f}")


if __name__ == "__main__":
    main()
