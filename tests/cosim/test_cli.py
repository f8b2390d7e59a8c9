"""The `supercav` command line through `python -m cosim`, as a user runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import pytest
from fmpy.ssp.ssd import read_ssd
from fmpy.util import read_csv

from cosim import cli

from .conftest import write_system
from .test_master import FAILING

REPO = Path(__file__).resolve().parents[2]


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("SUPERCAV_FMU_DIR", None)
    return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_run_writes_results_and_exits_0(chain, fmu_dir, tmp_path):
    path = chain()
    p = run("run", str(path), "--fmu-dir", str(fmu_dir), "--out", "out", "--plot",
            "--set", "gain.k=4", "--stop-time", "0.5", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    assert "chain: ok (51 samples to t=0.5 s)" in p.stdout
    data = read_csv(str(tmp_path / "out" / "results.csv"))
    assert data["gain.y"][0] == pytest.approx(4.0)
    assert (tmp_path / "out" / "signals.png").is_file()
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["status"] == "ok"


def test_a_failed_run_exits_2_with_one_line_and_keeps_its_results(fmu_dir, tmp_path):
    path = write_system(tmp_path, FAILING.format(method="gauss-seidel"), "failing.toml")
    p = run("run", str(path), "--fmu-dir", str(fmu_dir), "--out", "out", cwd=tmp_path)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "discard at t=0.05 in gain" in lines[0]
    assert "Traceback" not in p.stderr
    assert len(read_csv(str(tmp_path / "out" / "results.csv"))) == 6


def test_a_bad_system_file_exits_1_with_one_line(fmu_dir, tmp_path):
    path = write_system(tmp_path, """
        [components.gain]
        fmu = "TestGain.fmu"

        [connections]
        "gain.y" = "gain.yy"

        [experiment]
        stop_time = 1.0
        step = 0.1
        """, "bad.toml")
    p = run("run", str(path), "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert p.returncode == 1 and p.stdout == ""
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith("supercav run: ") and "bad.toml" in line and "'yy'" in line


def test_missing_fmus_name_the_build_command(tmp_path):
    p = run("run", "depth-dqn-adrc", "--no-build", cwd=tmp_path)
    assert p.returncode == 1
    (line,) = p.stderr.strip().splitlines()
    assert "FMU not found" in line and "supercav build" in line and "Traceback" not in line
    assert not (tmp_path / "build").exists()


def test_run_builds_missing_catalog_fmus_into_the_default_folder(tmp_path):
    path = write_system(tmp_path, """
        [components.gain]
        fmu = "TestGain.fmu"

        [experiment]
        stop_time = 0.01
        step = 0.01
        """)
    p = run("run", str(path), "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "building TestGain into build/fmus" in p.stderr
    assert (tmp_path / "build" / "fmus" / "TestGain.fmu").is_file()
    assert (tmp_path / "results" / "system" / "results.csv").is_file()


def test_list_shows_every_scenario_on_one_line(tmp_path):
    p = run("list", cwd=tmp_path)
    assert p.returncode == 0
    lines = p.stdout.strip().splitlines()
    from cosim.scenarios import scenario_names

    assert len(lines) == len(scenario_names())
    assert any(line.startswith("depth-dqn-adrc ") and "ADRC" in line for line in lines)


def test_info_describes_an_fmu(fmu_dir, tmp_path):
    p = run("info", "TestGain", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "TestGain" in p.stdout and "inputs (1):" in p.stdout
    assert "[-1000000, 1000000]" in p.stdout and "k times the input" in p.stdout
    p = run("info", "Nothing.fmu", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert p.returncode == 1 and "no FMU Nothing.fmu" in p.stderr


def test_plot_and_export_ssp(chain, fmu_dir, tmp_path):
    path = chain()
    assert run("run", str(path), "--fmu-dir", str(fmu_dir), "--out", "out", "--quiet",
               cwd=tmp_path).returncode == 0
    p = run("plot", "out/results.csv", "--out", "plots", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "plots" / "signals.png").is_file()
    p = run("export-ssp", str(path), "chain.ssp", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert {c.name for c in read_ssd(str(tmp_path / "chain.ssp")).system.elements} == {
        "source", "gain", "integ"}


def test_validate_calls_validate_paths_lazily(fmu_dir, monkeypatch, capsys):
    seen = []
    fake = types.ModuleType("cosim.validate")

    def validate_paths(paths, **options):
        seen.extend(paths)
        assert options == {"strict": False, "as_json": False}
        return 1

    fake.validate_paths = validate_paths
    monkeypatch.setitem(sys.modules, "cosim.validate", fake)
    assert cli.main(["validate", "TestGain", "--fmu-dir", str(fmu_dir)]) == 1
    assert seen == [fmu_dir / "TestGain.fmu"]
    seen.clear()
    fake.validate_paths = lambda paths, **options: seen.extend(paths) or 0
    assert cli.main(["validate", "--fmu-dir", str(fmu_dir)]) == 0
    assert fmu_dir / "TestSource.fmu" in seen
    fake.validate_paths = lambda paths, **options: seen.append(options) or 0
    assert cli.main(["validate", "--strict", "--json", "--fmu-dir", str(fmu_dir)]) == 0
    assert seen[-1] == {"strict": True, "as_json": True}


def test_a_run_that_ends_as_its_scenario_expects_says_so(fmu_dir, tmp_path):
    p = run("list", cwd=tmp_path)
    line = next(x for x in p.stdout.splitlines() if x.startswith("uncontrolled "))
    assert "[expected to end in a discard:" in line
    p = run("run", "uncontrolled", "--fmu-dir", str(fmu_dir), "--quiet", "--step", "1e-3",
            "--out", str(tmp_path / "unc"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "discard at t=" in p.stdout and "as the scenario expects:" in p.stdout


def test_a_swapped_component_is_named_in_the_summary(fmu_dir, tmp_path):
    p = run("run", "depth-dqn-adrc", "--fmu-dir", str(fmu_dir), "--quiet", "--stop-time",
            "0.05", "--swap", f"pitch={fmu_dir / 'PitchPID.fmu'}",
            "--out", str(tmp_path / "swapped"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "pitch: swapped to PitchPID.fmu" in p.stdout


def test_a_swap_that_does_not_fit_is_summarised(fmu_dir, tmp_path):
    p = run("run", "depth-dqn-adrc", "--fmu-dir", str(fmu_dir), "--swap",
            f"pitch={fmu_dir / 'Cavity.fmu'}", cwd=tmp_path)
    assert p.returncode == 1
    message = p.stderr.strip()
    assert "does not fit component 'pitch'" in message and "more" in message
    assert "supercav info" in message
    # one summary line, then the role check's table (one row per role variable, a few of
    # the FMU's other names) and a map to start from
    summary, *table = message.splitlines()
    assert len(summary) < 700
    assert "[components.pitch.map]" in table and len(table) <= 2 * 4 + 6
