"""Ensembles on a dask LocalCluster: rows, determinism across worker counts, a killed
worker, --resume, a real scenario."""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from cosim import cli  # noqa: E402
from cosim.ensemble import load_spec, run_ensemble  # noqa: E402

from .conftest import write_chain_spec  # noqa: E402

VARYING = ("wall_time_s", "worker")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _fixed(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in VARYING} for r in rows]


def test_same_rows_with_one_and_two_workers(tmp_path: Path, fmu_dir: Path) -> None:
    spec = load_spec(write_chain_spec(tmp_path))
    one = run_ensemble(spec, tmp_path / "one", n_cases=12, workers=1, fmu_dir=fmu_dir,
                       build=False, progress=False)
    two = run_ensemble(spec, tmp_path / "two", n_cases=12, workers=2, fmu_dir=fmu_dir,
                       build=False, progress=False)
    a, b = _rows(one.files["cases"]), _rows(two.files["cases"])
    assert len(a) == 12 and [r["case_id"] for r in a] == [str(k) for k in range(12)]
    assert _fixed(a) == _fixed(b)
    assert {r["status"] for r in a} == {"ok"}
    assert len({r["worker"] for r in b}) == 2  # both workers took cases
    # the metrics are the chain's: integ.x(1) = k * (offset + amplitude * (1-cos(pi))/pi)
    for r in a:
        assert float(r["final(integ.x)"]) > 0 and float(r["max(gain.y)"]) > 0
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary["cases"] == 12 and summary["workers"] == 2
    lo, hi = summary["success_rate_ci95"]
    assert lo <= summary["success_rate"] <= hi
    assert summary["metrics"]["final(integ.x)"]["n"] == 12
    assert (tmp_path / "two" / "histograms.png").stat().st_size > 1000
    assert (tmp_path / "two" / "metrics_vs_parameters.png").stat().st_size > 1000


def test_a_killed_worker_loses_no_case(tmp_path: Path, fmu_dir: Path) -> None:
    import dask
    from distributed import Client, LocalCluster

    spec = load_spec(write_chain_spec(tmp_path, stop=30.0))  # about 0.5 s a case
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*already in use.*")
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
    client = Client(cluster)
    killed: list[int] = []

    def kill_one_busy_worker() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            busy = [addr for addr, keys in client.processing().items() if keys]
            done = sum(1 for _ in (tmp_path / "out").glob("cases.csv"))
            for nanny in cluster.workers.values():
                if busy and done and nanny.worker_address in busy and nanny.process:
                    pid = nanny.process.pid
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.2)

    try:
        # cases.csv appears with the first rows: kill only once cases are running
        from cosim.ensemble import runner

        saved = runner.SAVE_EVERY_S
        runner.SAVE_EVERY_S = 0.0
        killer = threading.Thread(target=kill_one_busy_worker)
        killer.start()
        run = run_ensemble(spec, tmp_path / "out", n_cases=16, fmu_dir=fmu_dir, build=False,
                           progress=False, client=client)
        killer.join()
    finally:
        runner.SAVE_EVERY_S = saved
        client.close()
        cluster.close()
    assert killed, "no worker was killed: the test did not exercise the retry"
    rows = _rows(run.files["cases"])
    assert len(rows) == 16
    assert {r["status"] for r in rows} == {"ok"}


def test_resume_runs_only_the_missing_cases(tmp_path: Path, fmu_dir: Path) -> None:
    spec = load_spec(write_chain_spec(tmp_path))
    out = tmp_path / "out"
    run_ensemble(spec, out, n_cases=3, workers=1, fmu_dir=fmu_dir, build=False,
                 progress=False)
    first = _rows(out / "cases.csv")
    with pytest.raises(FileExistsError):
        run_ensemble(spec, out, n_cases=5, workers=1, fmu_dir=fmu_dir, build=False,
                     progress=False)
    run_ensemble(spec, out, n_cases=5, workers=1, fmu_dir=fmu_dir, build=False,
                 progress=False, resume=True)
    after = _rows(out / "cases.csv")
    assert len(after) == 5
    assert after[:3] == first  # wall times too: the finished cases did not run again
    with pytest.raises(ValueError, match="another seed"):
        run_ensemble(spec, out, n_cases=5, seed=99, workers=1, fmu_dir=fmu_dir,
                     build=False, progress=False, resume=True)
    # nothing left to run: the files are rewritten without starting a cluster
    again = run_ensemble(spec, out, n_cases=5, workers=1, fmu_dir=fmu_dir, build=False,
                         progress=False, resume=True)
    assert again.summary["cases_run"] == 0 and _rows(out / "cases.csv") == after
    # FMUs rebuilt since the finished cases ran: refused
    identity = json.loads((out / "ensemble.json").read_text())
    identity["fmus_sha256"]["TestGain.fmu"] = "0" * 64
    (out / "ensemble.json").write_text(json.dumps(identity))
    with pytest.raises(ValueError, match="TestGain.fmu differ"):
        run_ensemble(spec, out, n_cases=6, workers=1, fmu_dir=fmu_dir, build=False,
                     progress=False, resume=True)


def test_failing_cases_are_rows_and_the_ensemble_goes_on(
        tmp_path: Path, fmu_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    extra = ('\n[parameters.step_size]\ntargets = ["source.frequency"]\n'
             'distribution = "choice"\nvalues = [0.5, "not-a-number"]\n')
    spec_path = write_chain_spec(tmp_path, extra=extra)
    status = cli.main(["ensemble", str(spec_path), "--cases", "8", "--workers", "1",
                       "--fmu-dir", str(fmu_dir), "--no-build", "--quiet", "--out",
                       str(tmp_path / "out")])
    assert status == 0
    out = capsys.readouterr().out
    assert "chain-mc: 8 cases" in out and "cases.csv" in out
    rows = _rows(tmp_path / "out" / "cases.csv")
    assert len(rows) == 8
    bad = [r for r in rows if r["step_size"] == "not-a-number"]
    good = [r for r in rows if r["step_size"] != "not-a-number"]
    assert bad and good
    assert all(r["status"] == "invalid" and "frequency" in r["message"]
               and r["success"] == "false" for r in bad)
    assert all(r["status"] == "ok" for r in good)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["statuses"] == {"ok": len(good), "invalid": len(bad)}


def test_small_ensemble_of_the_depth_scenarios(tmp_path: Path, fmu_dir: Path) -> None:
    spec_path = tmp_path / "depth.toml"
    spec_path.write_text("""
[ensemble]
name = "depth-small"
seed = 5
stop_time = 0.2
metrics = ["planing_force_peak_N", "depth_mean_abs_error_m", "max(vehicle.speed)"]

[[system]]
label = "adrc"
source = "depth-dqn-adrc"

[[system]]
label = "pid"
source = "depth-dqn-pid"

[parameters.mass]
targets = ["vehicle.mass"]
distribution = "uniform"
low = 0.95
high = 1.05
relative = true

[parameters.speed]
targets = ["speed_command.value", "vehicle.initial_velocity.x"]
distribution = "uniform"
low = 60.0
high = 80.0
""")
    spec = load_spec(spec_path)
    run = run_ensemble(spec, tmp_path / "out", n_cases=4, workers=2, fmu_dir=fmu_dir,
                       build=False, progress=False, keep_runs=True)
    rows = _rows(run.files["cases"])
    assert [r["system"] for r in rows] == ["adrc", "pid", "adrc", "pid"]
    assert {r["status"] for r in rows} == {"ok"}
    for r in rows:  # the speed parameter reached the vehicle: it starts at that speed
        assert abs(float(r["max(vehicle.speed)"]) - float(r["speed"])) < 0.5
    assert rows[0]["mass"] == rows[1]["mass"]
    kept = sorted((tmp_path / "out" / "runs").glob("case-*/results.csv"))
    assert len(kept) == 4
