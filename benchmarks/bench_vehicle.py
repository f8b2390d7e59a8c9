"""Microseconds per Vehicle internal step (1e-4 s) in-process, compiled kernel and numpy.

    python benchmarks/bench_vehicle.py [--calls N] [--repeat R] [--wetted 0,4,8,20]

One "step" is what the Vehicle FMU's doStep does for a 1e-4 s communication step: take
new inputs, integrate one RK4 step, produce the outputs. Two rows per wetted count:

- model: `VehicleModel.advance(1e-4, inputs)` then `output_vector()` and
  `section_state()`, the inputs a packed (6, K) block (VehicleInputs.from_stations) whose
  values change at every call, as the cavity's do in a co-simulation;
- fmu: the Vehicle slave class itself, in-process (no FMI C layer): the station inputs
  written into its storage, then `do_step(t, 1e-4)` (input range check, the model's
  advance, the outputs written back to the storage).

The cavity is a straight cylinder (fmus/vehicle/synthetic.py) tilted against the body so
that a chosen number of the 20 stations are wetted. Each figure is the best of R runs of
N calls (other processes on the machine only ever slow a run down); compiled and numpy
runs interleave, and the ratio is taken between figures of the same run. The first line
calibrates the machine (one small numpy ufunc call).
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
H = 1e-4


def station_blocks(params: VehicleParams, n_wet: int) -> list[tuple[float, np.ndarray]]:
    """N_VARIANTS slightly different (delta_h, (6, K) station block) with n_wet wetted
    stations each."""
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
        out.append((0.01 + 1e-4 * i, np.stack([getattr(g, name) for name in STATION_FIELDS])))
    return out


def best_of(fn: Callable[[], None], calls: int, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls * 1e6)
    return best


def model_step(params: VehicleParams, n_wet: int, kernels: str) -> tuple[Callable, int]:
    variants = station_blocks(params, n_wet)
    block = variants[0][1].copy()
    inputs = VehicleInputs.from_stations(variants[0][0], 0.0, 0.0, block)
    model = VehicleModel(params, kernels=kernels)
    model.initialize(inputs)
    model.advance(H, inputs)
    wet = model.section_state()[1]
    counter = [0]

    def step() -> None:
        i = counter[0] = counter[0] + 1
        if i >= 400:  # stay near the initial pose, where the stations are wet
            counter[0] = 0
            model.initialize(inputs)
        inputs.delta_h, block[:] = variants[i % N_VARIANTS]
        model.advance(H, inputs)
        model.output_vector()
        model.section_state()

    return step, wet


def fmu_step(params: VehicleParams, n_wet: int, kernels: str) -> Callable:
    """The Vehicle slave, in-process; kernels through SUPERCAV_KERNELS as an FMU reads it."""
    from fmus.common import native
    from fmus.vehicle.vehicle_fmu import Vehicle

    before = os.environ.get(native.MODE_ENV)
    os.environ[native.MODE_ENV] = kernels
    try:
        slave = Vehicle(instance_name="bench")
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
    finally:
        if before is None:
            del os.environ[native.MODE_ENV]
        else:
            os.environ[native.MODE_ENV] = before
    if slave.model.kernels != kernels:
        raise RuntimeError(f"the Vehicle slave runs {slave.model.kernels}, not {kernels}")
    variants = station_blocks(params, n_wet)
    first = slave.blocks["station[{}].radius"].start
    stations = slave.real[first:first + variants[0][1].size].reshape(variants[0][1].shape)
    vr_dh = slave.vr["delta_h"]
    stations[:] = variants[0][1]
    t = [0.0, 0]
    state = slave._get_fmu_state()

    def step() -> None:
        i = t[1] = t[1] + 1
        if i >= 400:
            t[1] = 0
            slave._set_fmu_state(state)
            t[0] = 0.0
        slave.real[vr_dh], stations[:] = variants[i % N_VARIANTS]
        if not slave.do_step(t[0], H):
            raise RuntimeError("do_step failed")
        t[0] += H

    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--wetted", default="0,4,8,20")
    args = ap.parse_args()
    a, b, o = np.random.rand(20), np.random.rand(20), np.empty(20)
    cal = best_of(lambda: np.multiply(a, b, out=o), 20000, args.repeat)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"calibration: np.multiply(out=) on 20 floats {cal:.2f} us; load average {load:.2f} "
          f"on {os.cpu_count()} cores")
    print(f"one Vehicle internal step of {H:g} s (inputs in, RK4 step, outputs out), us, "
          f"best of {args.repeat} x {args.calls} calls")
    print(f"{'path':6s} {'wetted':>6s} {'compiled':>9s} {'numpy':>9s} {'ratio':>7s}")
    params = VehicleParams()
    for n_wet in (int(w) for w in args.wetted.split(",")):
        fast, wet = model_step(params, n_wet, "compiled")
        slow, _ = model_step(params, n_wet, "numpy")
        ffast, fslow = fmu_step(params, n_wet, "compiled"), fmu_step(params, n_wet, "numpy")
        slow_calls = max(args.calls // 10, 20)
        tf = ts = tff = tfs = math.inf
        for _ in range(args.repeat):  # interleaved
            tf = min(tf, best_of(fast, args.calls, 1))
            ts = min(ts, best_of(slow, slow_calls, 1))
            tff = min(tff, best_of(ffast, args.calls, 1))
            tfs = min(tfs, best_of(fslow, slow_calls, 1))
        print(f"{'model':6s} {wet:6d} {tf:9.1f} {ts:9.1f} {ts / tf:7.1f}")
        print(f"{'fmu':6s} {wet:6d} {tff:9.1f} {tfs:9.1f} {tfs / tff:7.1f}")


if __name__ == "__main__":
    main()
