"""Microseconds per VehicleModel.advance(1e-4) (one RK4 step) with planing active.

    python benchmarks/bench_vehicle.py [--calls N] [--repeat R]

The cavity is a straight cylinder (fmus/vehicle/synthetic.py) tilted against the body so
that a chosen number of the 20 stations are wetted. The inputs change at every call, as in
a co-simulation where the cavity sends new geometry each macro step, so nothing carries
over between calls. Columns: advance() with the six station arrays as separate inputs;
with them packed in one (6, K) block (VehicleInputs.from_stations, what an FMU wrapper
can hand over); packed plus reading every output, as a wrapper does after each step; and,
for comparison, advance(1e-3) (ten RK4 steps on one set of inputs) per 1e-4 of simulated
time, where the per-call preparation of the planing coefficients is shared.
Each figure is the best of R runs of N calls: other processes on the machine only ever
slow a run down. The first line calibrates the machine (one small numpy ufunc call).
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

from fmus.vehicle.attitude import quat_from_euler, quat_to_rotation  # noqa: E402
from fmus.vehicle.model import VehicleModel  # noqa: E402
from fmus.vehicle.params import STATION_FIELDS, VehicleInputs, VehicleParams  # noqa: E402
from fmus.vehicle.synthetic import straight_cavity_inputs  # noqa: E402

N_VARIANTS = 16


def inputs_for(params: VehicleParams, n_wet: int, packed: bool) -> list[VehicleInputs]:
    """N_VARIANTS slightly different input sets with n_wet wetted stations each."""
    alpha = 0.01
    v = np.array([70.0 * math.cos(alpha), -70.0 * math.sin(alpha), 0.0])
    r = quat_to_rotation(quat_from_euler(0.0, alpha, 0.0))
    s = np.asarray(params.station_s)
    radius, r_body = 0.08, 0.05
    out = []
    for i in range(N_VARIANTS):
        if n_wet == 0:
            g = VehicleInputs.no_contact(params, delta_h=0.01)
        else:
            s_w = s[-n_wet] - 0.5 * (s[1] - s[0]) + 1e-4 * (1.0 + 0.01 * i)
            yc = math.cos(alpha) * ((radius - r_body) + (params.cg_s - s_w) * math.tan(alpha))
            g = straight_cavity_inputs(params, np.zeros(3), r, v, np.zeros(3), radius,
                                       np.array([0.0, yc, 0.0]), np.array([1.0, 0.0, 0.0]),
                                       radius_rate=-0.01 * i, delta_h=0.01)
        if packed:
            block = np.stack([getattr(g, name) for name in STATION_FIELDS])
            g = VehicleInputs.from_stations(g.delta_h, g.delta_v, g.sigma, block)
        out.append(g)
    return out


def best_of(fn: Callable[[], None], calls: int, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls * 1e6)
    return best


def bench(params: VehicleParams, n_wet: int, calls: int, repeat: int, packed: bool,
          read_outputs: bool, duration: float = 1e-4) -> tuple[float, int]:
    variants = inputs_for(params, n_wet, packed)
    model = VehicleModel(params)
    model.initialize(variants[0])
    model.advance(1e-4, variants[0])
    wet = model.wetted_sections
    counter = [0]

    def step() -> None:
        i = counter[0] = counter[0] + 1
        if i * duration >= 0.04:  # stay near the initial pose, where the stations are wet
            counter[0] = 0
            model.initialize(variants[0])
        model.advance(duration, variants[i % N_VARIANTS])
        if read_outputs:
            model.outputs()

    return best_of(step, calls, repeat) * 1e-4 / duration, wet


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    a, b, o = np.random.rand(20), np.random.rand(20), np.empty(20)
    cal = best_of(lambda: np.multiply(a, b, out=o), 20000, args.repeat)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"calibration: np.multiply(out=) on 20 floats {cal:.2f} us; load average {load:.2f} "
          f"on {os.cpu_count()} cores")
    print("VehicleModel.advance(1e-4) = one RK4 step, new inputs every call, best of "
          f"{args.repeat} x {args.calls} calls")
    print(f"{'law':12s} {'wetted':>6s} {'separate us':>12s} {'packed us':>10s} "
          f"{'+outputs us':>12s} {'1e-3 calls':>11s}")
    for law in ("paryshev", "logvinovich"):
        params = VehicleParams(planing_law=law)
        for n_wet in ((0, 4, 8, 20) if law == "paryshev" else (8,)):
            t_sep, wet = bench(params, n_wet, args.calls, args.repeat, False, False)
            t_pk, _ = bench(params, n_wet, args.calls, args.repeat, True, False)
            t_out, _ = bench(params, n_wet, max(args.calls // 4, 1), args.repeat, True, True)
            t_long, _ = bench(params, n_wet, max(args.calls // 10, 1), args.repeat, True, False,
                              1e-3)
            print(f"{law:12s} {wet:6d} {t_sep:12.1f} {t_pk:10.1f} {t_out:12.1f} "
                  f"{t_long:11.1f}")


if __name__ == "__main__":
    main()
