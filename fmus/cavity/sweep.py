"""Fig. 10 of the paper: steady cavity length against depth and against speed, from the
unsteady model run to steady state, with Savchenko's correlation at the same sigma_c.

The sweep runs at dt = 1e-3 s (10x the model's default): slices are then 5.5..8.5 cm
apart, and steady lengths and diameters differ from dt = 1e-4 s by at most 0.4 % (on the
shortest, 0.56 m cavities; checked in tests/fmus/cavity/test_sweep.py), far below the
3..25 % gap to Savchenko being shown. The whole sweep takes about 8 s.
Numerics only; plotting is in sweep_plot.py.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import correlations
from .model import CavityInputs, CavityModel, CavityParams

COLUMNS = ("depth_m", "speed_m_s", "cavity_length_m", "cavity_diameter_m", "sigma",
           "savchenko_length_m", "case")
DEPTHS = tuple(float(d) for d in range(0, 21))
SPEEDS = tuple(float(v) for v in range(55, 86, 5))
DEPTH_SWEEP_SPEED = 70.0
SPEED_SWEEP_DEPTH = 5.0
VENTILATION = 0.0125
"""Fixed injection of the ventilated case, kg/s: holds about 1.8 m at 5 m and 70 m/s."""
SWEEP_DT = 1e-3


def steady_run(depth: float, speed: float, mdot: float, params: CavityParams,
               chunk: float = 0.5, rel_tol: float = 2e-5, t_max: float = 40.0,
               samples: int = 50) -> tuple[float, float, float]:
    """Grow a cavity from nothing at held depth, speed and injection until its length
    changes by less than rel_tol between successive chunks (or t_max is reached, e.g. for
    a self-oscillating cavity). Returns the chunk means (length m, diameter m, sigma_c)."""
    model = CavityModel(replace(params, initial_state="empty"))
    inputs = CavityInputs(
        cavitator_position=np.array([0.0, -depth, 0.0]),
        cavitator_velocity=np.array([speed, 0.0, 0.0]),
        ventilation_mass_flow=mdot,
    )
    model.initialize(inputs)
    sub = chunk / samples
    previous = None
    while True:
        rows = []
        for _ in range(samples):
            inputs.cavitator_position = np.array([speed * model.time, -depth, 0.0])
            model.advance(sub, inputs)
            rows.append((model.length, model.max_diameter, model.sigma_c))
        mean = np.mean(rows, axis=0)
        if previous is not None and abs(mean[0] - previous) <= rel_tol * mean[0]:
            break
        if model.time >= t_max:
            break
        previous = mean[0]
    return float(mean[0]), float(mean[1]), float(mean[2])


def sweep_rows(params: CavityParams | None = None, depths: tuple[float, ...] = DEPTHS,
               speeds: tuple[float, ...] = SPEEDS,
               ventilation: float = VENTILATION) -> list[dict[str, float | str]]:
    """Rows of the sweep: depth sweep at 70 m/s, then speed sweep at 5 m, each natural
    (no gas) and ventilated at `ventilation` kg/s."""
    params = params or CavityParams(dt=SWEEP_DT)
    cases = [(d, DEPTH_SWEEP_SPEED) for d in depths] + [(SPEED_SWEEP_DEPTH, v) for v in speeds]
    rows: list[dict[str, float | str]] = []
    for case, mdot in (("natural", 0.0), ("ventilated", ventilation)):
        for depth, speed in cases:
            length, diameter, sigma = steady_run(depth, speed, mdot, params)
            rows.append({
                "depth_m": depth, "speed_m_s": speed, "cavity_length_m": length,
                "cavity_diameter_m": diameter, "sigma": sigma,
                "savchenko_length_m": correlations.savchenko_length(sigma,
                                                                    params.cavitator_diameter),
                "case": case,
            })
    return rows


def run_sweep(out_dir: Path, params: CavityParams | None = None) -> Path:
    """Write out_dir/cavity_sweep.csv (columns COLUMNS) and return its path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "cavity_sweep.csv"
    rows = sweep_rows(params)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                             for k, v in row.items()})
    return path


if __name__ == "__main__":  # pragma: no cover
    import sys
    import time

    start = time.perf_counter()
    print(run_sweep(Path(sys.argv[1] if len(sys.argv) > 1 else ".")),
          f"{time.perf_counter() - start:.1f} s")
