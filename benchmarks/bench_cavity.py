"""Microseconds per CavityModel.advance() call on a held 1.8 m ventilated cavity.

    python benchmarks/bench_cavity.py [--repeat N] [--calls N]

5 m depth, 70 m/s, ventilation that holds 1.8 m at steady state (about 257 slices at the
default dt = 1e-4 s). The inputs change every call, as in a co-simulation (the position
follows the velocity, the side force wobbles), so nothing can be cached. Rows: the default
step, a 10x coarser internal step (advance(1e-3) at dt = 1e-3, 26 slices), and the default
step followed by station_geometry() as a Cavity FMU wrapper would call it. Reports the
median of several timing runs. Numbers only; not a test.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.cavity.model import (  # noqa: E402
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)


def bench(dt: float, calls: int, repeat: int, with_stations: bool) -> tuple[float, int, float]:
    params = CavityParams(dt=dt)
    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0, params)
    vel = np.array([70.0, 0.0, 0.0])
    forces = [np.array([-2050.0, 20.0 * np.sin(0.1 * i), 5.0]) for i in range(64)]
    runs = []
    model = CavityModel(params)
    for _ in range(repeat):
        inputs = CavityInputs(np.array([0.0, -5.0, 0.0]), vel, np.zeros(3), forces[0], mdot)
        model.initialize(inputs)
        pos = inputs.cavitator_position.copy()
        start = time.perf_counter()
        for i in range(calls):
            inputs = CavityInputs(pos, vel, np.zeros(3), forces[i & 63], mdot)
            model.advance(dt, inputs)
            pos = pos + vel * dt
            if with_stations:
                model.station_geometry(CavityInputs(pos, vel, np.zeros(3), forces[i & 63], mdot))
        runs.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(runs), model.n_slices, model.length


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    print(f"{'case':<34}{'us/call':>10}{'slices':>8}{'length m':>10}")
    for label, dt, stations in (("advance(1e-4), dt = 1e-4", 1e-4, False),
                                ("advance(1e-3), dt = 1e-3", 1e-3, False),
                                ("advance(1e-4) + station_geometry", 1e-4, True)):
        us, n, length = bench(dt, args.calls, args.repeat, stations)
        print(f"{label:<34}{us:>10.1f}{n:>8d}{length:>10.4f}")


if __name__ == "__main__":
    main()
