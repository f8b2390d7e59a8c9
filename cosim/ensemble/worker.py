"""What runs inside a worker process: the FMUs shipped to it, one case run, its row.

The client registers `FmuShipment` with the cluster: on every worker (also one started
later, or restarted after a crash) it writes the FMU files it carries as bytes into a
worker-local folder, or points at a folder all workers share, and opens the worker's
`InstancePool`. `run_case` loads the case's system against that folder with the case's
overrides, runs it through `cosim.master.simulate` with the pooled instances and returns
its metrics; it never raises for a failed run or a bad parameter value: the row says so.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

from .pool import InstancePool

_STATE: dict[str, Any] = {}
LATE_FROM_S = 1.0
"""Start of the window of planing_force_peak_after_1s_N, s after the start."""


class FmuShipment(WorkerPlugin):
    """Puts the ensemble's FMUs on each worker and keeps its instance pool."""

    name = "supercav-fmus"

    def __init__(self, files: dict[str, bytes] | None = None,
                 shared_dir: str | None = None, reuse: bool = True) -> None:
        self.files = files or {}
        self.shared_dir = shared_dir
        self.reuse = reuse

    def setup(self, worker: Any = None) -> None:
        if self.shared_dir:
            folder, owned = Path(self.shared_dir), False
        else:
            folder, owned = Path(tempfile.mkdtemp(prefix="supercav-fmus-")), True
            for name, data in self.files.items():
                (folder / name).write_bytes(data)
        open_worker(folder, owned, self.reuse)

    def teardown(self, worker: Any = None) -> None:
        close_worker()


def open_worker(fmu_dir: Path, owned: bool = False, reuse: bool = True) -> None:
    """Make this process ready to run cases (the plugin does this on a worker)."""
    close_worker()
    _STATE.update(fmu_dir=fmu_dir, owned=owned, pool=InstancePool(reuse=reuse))


def close_worker() -> None:
    pool = _STATE.pop("pool", None)
    if pool is not None:
        pool.close()
    if _STATE.pop("owned", False):
        shutil.rmtree(_STATE["fmu_dir"], ignore_errors=True)
    _STATE.pop("fmu_dir", None)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        worker = get_worker()
        return str(worker.name if worker.name is not None else worker.address)
    except ValueError:  # not inside a dask worker
        return f"pid{os.getpid()}"


SIGNAL_STATISTICS = {"final": lambda x: x[-1], "max": np.max, "min": np.min,
                     "mean": np.mean, "maxabs": lambda x: np.max(np.abs(x))}
"""Metrics on any recorded variable: `max(vehicle.depth)`, `final(integ.x)`, ..."""


def extra_metrics(result: Any, wanted: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """Metrics the ensembles add to `Result.metrics()`.

    depth_mean_abs_error_m: mean |depth command - depth| over the whole run, the depth
    tracking error of the Pareto study (it weighs the transient and the steady state);
    planing_force_peak_after_1s_N: the peak planing force from 1 s after the start on (the
    first impact of the tail, as the run starts in a fresh cavity, excluded: the report's
    row for Fig. 17d does the same);
    STAT(variable) for each such name in `wanted`, STAT one of SIGNAL_STATISTICS.
    """
    out: dict[str, Any] = {}
    for name in wanted:
        stat, _, rest = name.partition("(")
        variable = rest[:-1] if rest.endswith(")") else None
        if stat in SIGNAL_STATISTICS and variable:
            x = result.values.get(variable)
            value = float(SIGNAL_STATISTICS[stat](x)) if x is not None and x.size else None
            out[name] = value if value is not None and math.isfinite(value) else None
    force = result.roles.get("planing_force")
    names = [force] if isinstance(force, str) else list(force or [])
    if names and all(n in result.values for n in names) and result.time.size:
        late = result.time >= result.time[0] + LATE_FROM_S
        if late.any():
            norm = np.sqrt(sum(result.values[n][late] ** 2 for n in names))
            out["planing_force_peak_after_1s_N"] = float(np.max(norm))
    depth, ref = result.roles.get("depth"), result.roles.get("depth_ref")
    if isinstance(depth, str) and depth in result.values and result.time.size:
        y = result.values[depth]
        r = result.values[ref] if isinstance(ref, str) and ref in result.values else (
            float(ref) if isinstance(ref, (int, float)) else None)
        if r is not None:
            value = float(np.mean(np.abs(np.asarray(r) - y)))
            out["depth_mean_abs_error_m"] = value if math.isfinite(value) else None
    return out


def run_case(task: dict[str, Any]) -> dict[str, Any]:
    """Run one case; a row with its metrics, status, message, wall time and worker."""
    from ..master import simulate
    from ..system import SystemFileError, load_system

    clock = time.perf_counter()
    row: dict[str, Any] = {"case_id": task["case_id"], "metrics": {}, "worker": _worker_name()}
    if "pool" not in _STATE:
        raise RuntimeError("this worker has no FMUs: the ensemble's FmuShipment plugin did "
                           "not run on it")
    try:
        system = load_system(task["system"], fmu_dir=_STATE["fmu_dir"],
                             overrides=task["overrides"], stop_time=task.get("stop_time"),
                             step=task.get("step"))
        result = simulate(system, progress=False, instances=_STATE["pool"])
        metrics = {**result.metrics(), **extra_metrics(result, task.get("metrics", ()))}
        metrics.pop("status", None)
        row["metrics"] = metrics
        row["status"] = result.status.split(" ")[0]
        row["message"] = "" if result.ok else (
            f"{result.status}: {result.failed_component or ''}: {result.message}".strip())
        if task.get("keep_run"):
            with tempfile.TemporaryDirectory(prefix="supercav-case-") as tmp:
                path = result.to_csv(Path(tmp) / "results.csv")
                row["run_csv"] = zlib.compress(Path(path).read_bytes())
    except SystemFileError as err:
        row["status"], row["message"] = "invalid", err.one_line()
    except Exception as err:  # a case that breaks must not stop the ensemble
        row["status"], row["message"] = "exception", f"{type(err).__name__}: {err}"
    row["wall_time_s"] = time.perf_counter() - clock
    return row
