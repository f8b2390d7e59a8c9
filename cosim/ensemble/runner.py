"""Running an ensemble on Dask: a LocalCluster of worker processes or a running scheduler.

The client draws every case up front (cosim.ensemble.sampling), ships the FMU files once
to every worker (a worker plugin carrying their bytes, or a folder all workers share),
submits one task per case and collects the rows as they finish. A case whose worker dies
is run again on another worker once (the scheduler's `allowed-failures` = 1), then marked
`lost`; every other failure is the case's own row. cases.csv is rewritten atomically as
rows arrive, so `--resume` can carry on after the client itself was stopped.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..files import atomic_write, atomic_write_text
from . import results as res
from .sampling import Case, make_cases, nominal_values
from .spec import Spec

ALLOWED_FAILURES = 1
"""Times a case may be on a worker that dies before it is given up (one retry)."""
SAVE_EVERY_S = 5.0


@dataclass
class EnsembleRun:
    out_dir: Path
    rows: dict[int, dict[str, Any]]
    summary: dict[str, Any]
    wall_time_s: float
    compute_wall_time_s: float
    """from the first case submitted to the last one finished (no cluster start-up)"""
    files: dict[str, Path] = field(default_factory=dict)


def fmu_names(spec: Spec) -> list[str]:
    """The FMU files the spec's systems use."""
    names: set[str] = set()
    for entry in spec.systems:
        for comp in entry.raw.get("components", {}).values():
            if isinstance(comp, dict) and isinstance(comp.get("fmu"), str):
                names.add(comp["fmu"])
    return sorted(names)


def prepare_fmus(spec: Spec, fmu_dir: Path, build: bool = True) -> dict[str, Path]:
    """Each FMU file of the spec in `fmu_dir`, built first when missing or out of date."""
    from ..catalog import CATALOG

    names = fmu_names(spec)
    known = {item.name for item in CATALOG}
    if build:
        from ..build import build_all

        to_build = [Path(n).stem for n in names if Path(n).stem in known]
        if to_build:
            build_all(fmu_dir, names=to_build)
    paths = {}
    for name in names:
        path = Path(name) if Path(name).is_absolute() else fmu_dir / name
        if not path.is_file():
            raise FileNotFoundError(f"{path}: FMU missing (supercav build --out {fmu_dir})")
        paths[Path(name).name if not Path(name).is_absolute() else name] = path
    return paths


def spec_identity(spec: Spec, seed: int, n_cases: int,
                  fmus: dict[str, Path] | None = None) -> dict[str, Any]:
    """What makes the rows of an ensemble: the spec, the seed and the FMU files."""
    return {"spec": spec.name, "spec_sha256": hashlib.sha256(spec.text.encode()).hexdigest(),
            "seed": seed, "cases": n_cases,
            "fmus_sha256": {name: hashlib.sha256(path.read_bytes()).hexdigest()
                            for name, path in sorted((fmus or {}).items())}}


def _tasks(spec: Spec, cases: list[Case], keep_runs: bool) -> list[dict[str, Any]]:
    raw = {e.label: e.raw for e in spec.systems}
    return [{"case_id": c.case_id, "system": raw[c.system], "overrides": c.overrides,
             "stop_time": spec.stop_time, "step": spec.step, "keep_run": keep_runs,
             "metrics": spec.metrics}
            for c in cases]


def _client(workers: int, scheduler: str | None) -> tuple[Any, Any]:
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.worker.daemon": False}), warnings.catch_warnings():
        # another cluster on this machine holds the default HTTP port: any port will do
        warnings.filterwarnings("ignore", message=".*already in use.*")
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def run_ensemble(spec: Spec, out_dir: str | Path, *, n_cases: int | None = None,
                 seed: int | None = None, workers: int = 2, scheduler: str | None = None,
                 fmu_dir: str | Path | None = None, shared_fmu_dir: bool = False,
                 resume: bool = False, keep_runs: bool = False, progress: bool | None = None,
                 reuse_instances: bool = True, build: bool = True,
                 client: Any = None) -> EnsembleRun:
    """Run (or resume) an ensemble and write cases.csv, summary.json and the plots.

    `client` runs on an existing dask Client (its cluster's allowed-failures is then its
    own). `shared_fmu_dir`: the workers read the FMUs from `fmu_dir` (a path they all see)
    instead of receiving them as bytes.
    """
    from distributed import as_completed
    from distributed.core import CommClosedError
    from distributed.scheduler import KilledWorker

    from ..system import default_fmu_dir
    from .plots import write_plots
    from .worker import FmuShipment, run_case

    clock = time.perf_counter()
    seed = spec.seed if seed is None else seed
    n_cases = n_cases or spec.default_cases()
    out = Path(out_dir)
    folder = Path(fmu_dir) if fmu_dir else default_fmu_dir()
    paths = prepare_fmus(spec, folder, build=build)
    cases = make_cases(spec, n_cases, seed, nominal_values(spec, str(folder)))
    by_id = {c.case_id: c for c in cases}
    header = res.columns(spec, cases)
    identity = spec_identity(spec, seed, n_cases, paths)
    cases_csv, id_file = out / "cases.csv", out / "ensemble.json"
    rows: dict[int, dict[str, Any]] = {}
    if out.exists() and any(out.iterdir()):
        if not resume:
            raise FileExistsError(f"{out} already holds an ensemble (--resume to carry on, "
                                  "or choose another folder)")
        if id_file.is_file():
            before = json.loads(id_file.read_text())
            differs = [k for k in ("spec_sha256", "seed") if before.get(k) != identity[k]]
            if differs:
                raise ValueError(f"--resume: {out} was run with another "
                                 f"{' and '.join(differs)}")
            changed = sorted(name for name, digest in before.get("fmus_sha256", {}).items()
                             if identity["fmus_sha256"].get(name, digest) != digest)
            if changed:
                raise ValueError(f"--resume: {', '.join(changed)} differ from the FMUs the "
                                 f"finished cases in {out} ran with (rebuilt since?): "
                                 "start a new folder, or bring the old FMUs back")
        if cases_csv.is_file():
            old_header, old_rows = res.read_cases(cases_csv)
            rows = {k: r for k, r in old_rows.items()
                    if r.get("status") in res.FINISHED and k in by_id}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(id_file, json.dumps(identity, indent=2) + "\n")
    todo = [c for c in cases if c.case_id not in rows]

    own_client = client is None and bool(todo)
    cluster = None
    compute_wall = 0.0
    n_workers = 0
    if own_client:
        client, cluster = _client(workers, scheduler)
    try:
        if todo:
            plugin = (FmuShipment(shared_dir=str(folder.resolve()), reuse=reuse_instances)
                      if shared_fmu_dir else
                      FmuShipment({name: p.read_bytes() for name, p in paths.items()},
                                  reuse=reuse_instances))
            client.register_plugin(plugin)
            tasks = _tasks(spec, todo, keep_runs)
            token = identity["spec_sha256"][:8]
            futures = {}
            for task in tasks:
                future = client.submit(run_case, task, key=f"case-{token}-{seed}-"
                                       f"{task['case_id']}", pure=False)
                futures[future] = task["case_id"]
            bar = _bar(progress, len(tasks), spec.name)
            last_save = submitted = time.perf_counter()
            for future in as_completed(futures):
                case = by_id[futures[future]]
                try:
                    outcome = future.result()
                except KilledWorker as err:
                    outcome = {"status": "lost", "message": f"its worker died twice: {err}"}
                except (CommClosedError, OSError) as err:
                    outcome = {"status": "lost", "message": f"{type(err).__name__}: {err}"}
                except Exception as err:  # the task itself could not run on the worker
                    outcome = {"status": "exception",
                               "message": f"{type(err).__name__}: {err}"}
                run_csv = outcome.pop("run_csv", None)
                if run_csv is not None:
                    atomic_write(out / "runs" / f"case-{case.case_id:05d}" / "results.csv",
                                 lambda h, data=run_csv: h.write(zlib.decompress(data)),
                                 binary=True)
                rows[case.case_id] = res.make_row(spec, case, outcome)
                if bar is not None:
                    bar.update(1)
                if time.perf_counter() - last_save > SAVE_EVERY_S:
                    res.write_cases(cases_csv, header, rows)
                    last_save = time.perf_counter()
            if bar is not None:
                bar.close()
            compute_wall = time.perf_counter() - submitted
            n_workers = len(client.scheduler_info().get("workers", {}))
    finally:
        # also when stopped (Ctrl-C): the finished rows are kept for --resume
        res.write_cases(cases_csv, header, rows)
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
    res.write_cases(cases_csv, header, rows)
    wall = time.perf_counter() - clock
    summary = res.summarise(spec, rows, {"seed": seed, "workers": n_workers,
                                         "wall_time_s": wall,
                                         "compute_wall_time_s": compute_wall,
                                         "cases_run": len(todo),
                                         **pareto_summary(spec, rows)})
    res.write_summary(out / "summary.json", summary)
    files = {"cases": cases_csv, "summary": out / "summary.json"}
    files.update(write_plots(spec, rows, out))
    return EnsembleRun(out, rows, summary, wall, compute_wall, files)


def pareto_summary(spec: Spec, rows: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """For a spec with [ensemble] pareto = [X, Y]: each system's non-dominated cases."""
    axes = getattr(spec, "pareto", None)
    if not axes:
        return {}
    x_name, y_name = axes
    fronts = {}
    for entry in spec.systems:
        points = [(r[x_name], r[y_name], k) for k, r in rows.items()
                  if r["system"] == entry.label and r.get("status") == "ok"
                  and isinstance(r.get(x_name), (int, float))
                  and isinstance(r.get(y_name), (int, float))
                  and math.isfinite(r[x_name]) and math.isfinite(r[y_name])]
        front = res.pareto_front(points)
        fronts[entry.label] = [{k: rows[i].get(k) for k in rows[i]
                                if k not in ("wall_time_s", "worker", "message")}
                               for i in front]
    return {"pareto": {"x": x_name, "y": y_name, "fronts": fronts}}


def _bar(enabled: bool | None, total: int, name: str) -> Any:
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="case", desc=name, file=sys.stderr)
