"""`supercav bench`: the table's machinery, and the honesty of its in-process baseline.

No timed assertions: the figures depend on the machine. What is checked is that the quick
run prints every row of the table, that a missing benchmarks folder is a clear error, and
that the in-process run (baseline (b): the master's loop with every FMU's slave class
called directly) computes the same numbers as the FMU run, bit for bit, so that (a)/(b)
compares the same work.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import bench, cli
from cosim.master import simulate
from cosim.system import read_toml, resolve_source

BENCHMARKS = Path(bench.__file__).resolve().parents[1] / "benchmarks"


def test_quick_bench_prints_every_row(fmu_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("SUPERCAV_FMU_DIR", str(fmu_dir))
    # two runs of each: the repeated runs must agree bit for bit, and the spread is printed
    status = cli.main(["bench", "--quick", "--repeat", "2"])
    out = capsys.readouterr().out
    assert status == 0, out
    assert out.startswith("machine: ")
    rows = [line for line in out.splitlines() if line[:2] in ("a ", "b ", "c ", "d ", "e ")]
    ids = {line[0] for line in rows}
    assert ids == set("abcde"), out
    text = "\n".join(rows)
    for needle in ("depth-dqn-adrc", "real-time factor", "price of FMI", "Cavity do_step",
                   "the price of FMI alone, (a) - (b)", "real time allows",
                   "slowest of the 2 runs", "same system in-process",
                   "Cavity: set + do_step + get in-process", "depth: set + do_step + get",
                   "pitch: set + do_step + get", "ventilation: set + do_step + get",
                   "Vehicle do_step", "bare FMPy", "peak resident memory"):
        assert needle in text, needle
    # a scenario whose own step is coarser than the paper's 1e-4 s runs at both
    default = read_toml(resolve_source("depth-dqn-adrc"))["experiment"]["step"]
    if default > 1e-4:
        assert f"max |h = {default:g} s run - h = 0.0001 s run| of vehicle.depth" in text


def test_unknown_benchmark_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "nonsense"]) == 1
    err = capsys.readouterr().err
    assert "unknown benchmark(s) nonsense" in err and "loop" in err


def test_missing_benchmarks_folder_is_a_clear_error(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    fake = tmp_path / "site-packages" / "cosim" / "bench.py"
    monkeypatch.setattr(bench, "__file__", str(fake))
    with pytest.raises(FileNotFoundError, match="editable install"):
        bench.benchmarks_dir()
    assert cli.main(["bench"]) == 1
    assert "no benchmarks folder" in capsys.readouterr().err


@pytest.mark.parametrize(("scenario", "step", "stop"), [
    ("depth-dqn-adrc", 1e-3, 0.3),
    ("depth-dqn-adrc", 1e-4, 0.05),
    ("depth-adrc-constant-cavity", 1e-3, 0.2),
])
def test_the_in_process_baseline_is_the_fmu_run_bit_for_bit(fmu_dir: Path, scenario: str,
                                                           step: float, stop: float) -> None:
    # baseline (b): the depth scenarios as bench_loop runs them (at `step`, the loader
    # keeping each component's sampling period), every component in-process, against the
    # FMI run
    from cosim.system import load_system

    raw = read_toml(resolve_source(scenario))
    system = load_system(raw, fmu_dir=fmu_dir, stop_time=stop, step=step)
    fmi = simulate(system, progress=False)
    assert fmi.ok, fmi.status_line()
    own = simulate(system, progress=False, in_process=True)
    assert own.ok, own.status_line()
    assert np.array_equal(own.time, fmi.time)
    for name in system.record:
        assert np.array_equal(own[name], fmi[name], equal_nan=True), name


def test_benchmark_scripts_import_from_anywhere(monkeypatch: pytest.MonkeyPatch,
                                                tmp_path: Path) -> None:
    # the scripts put the repository on sys.path themselves (run as `python benchmarks/...`)
    monkeypatch.chdir(tmp_path)
    for script in ("bench_loop.py", "bench_overhead.py"):
        assert (BENCHMARKS / script).is_file()
    import subprocess

    proc = subprocess.run([sys.executable, str(BENCHMARKS / "bench_loop.py"), "--help"],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("usage: ")


@pytest.fixture
def bench_loop(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import bench_loop

    return bench_loop


def test_repeated_runs_report_the_fastest_and_the_spread(bench_loop) -> None:
    runs = [{"wall": 3.0, "cpu": 3.0, "rss_mb": 100.0, "sim": 1.0},
            {"wall": 2.0, "cpu": 2.1, "rss_mb": 98.0, "sim": 1.0},
            {"wall": 4.0, "cpu": 3.9, "rss_mb": 99.0, "sim": 1.0}]
    best = bench_loop.fastest(runs)
    assert (best["wall"], best["cpu"], best["slowest"], best["runs"]) == (2.0, 2.1, 4.0, 3)
    assert best["rss_mb"] == 100.0  # the memory figure is the worst run's
    [row] = bench_loop._slowest("a", best)
    assert row["value"] == 4.0 and row["ratio"] == 2.0 and "slowest of the 3 runs" in row["what"]
    assert bench_loop._slowest("a", bench_loop.fastest(runs[:1])) == []
    calls = [{"cavity": {"set": 2.0, "step": 9.0}}, {"cavity": {"set": 3.0, "step": 7.0}}]
    assert bench_loop.fastest_calls(calls) == {"cavity": {"set": 2.0, "step": 7.0}}


def test_repeated_runs_must_record_the_same_numbers(bench_loop, tmp_path: Path) -> None:
    files = [tmp_path / f"run{i}.npz" for i in range(3)]
    depth = np.array([0.0, 1.0, np.nan])
    for f in files[:2]:
        np.savez(f, time=np.arange(3.0), depth=depth)
    bench_loop.same_results(files[:2])  # nan where both have nan is the same
    np.savez(files[2], time=np.arange(3.0), depth=np.nextafter(depth, 2.0))
    with pytest.raises(RuntimeError, match="the runs differ in depth"):
        bench_loop.same_results(files)


def test_bench_refuses_no_runs(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--repeat", "0"]) == 1
    assert "--repeat must be 1 or more" in capsys.readouterr().err
