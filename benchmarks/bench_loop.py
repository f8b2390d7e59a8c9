"""The co-simulation loop of a depth scenario: FMI against in-process, time and memory.

    python benchmarks/bench_loop.py [--scenario NAME] [--fmu-dir DIR] [--repeat N] [--quick]
                                    [--json OUT]

Rows (a), (b), (d) and (e) of `supercav bench` (docs/performance.md):

(a) the scenario (`depth-dqn-adrc`; `depth-adrc-constant-cavity` while VentilationDQN.fmu is
    not built) run by the master over FMI: 10 s simulated at a 1e-4 s communication step
    (the scenarios' default: the Cavity and the Vehicle exchange every 1e-4 s, the
    controllers sample every 1 ms, the ventilation every 10 ms), wall time and real-time
    factor; and, where a scenario's own step is coarser, at that step too, with the
    largest differences of its results from the 1e-4 s run (the loader keeps each
    component's sampling period in seconds at either step);
(b) the same system with every component in-process (`simulate(system, in_process=True)`:
    the master's own loop, each FMU's pythonfmu slave class instantiated in this process
    and called directly, with its own guards; no FMI, no ctypes), at both steps: (a)/(b)
    is the price of FMI (target <= 1.5);
(d) what one step of each model costs in-process (cavity, vehicle, each controller: its
    set, do_step and get in the master's loop, `simulate(timings=)`), against the same
    over FMI, at h = 1e-4 s;
(e) the peak resident memory of (a), against that of (b).

Every figure comes from a fresh child process (so that the memory peaks are each run's
own); the runs are sequential, on a machine that may have other work: the load average is
printed with the table. Each measurement is made --repeat times (default 3), the FMI and
the in-process runs taking turns; the fastest of each is the figure, the slowest is printed
beside it, and every run (repeated, FMI or in-process) must record the same numbers bit
for bit. --quick runs
a fraction of a second of simulated time, once, for a smoke test of the machinery (the
numbers then mean little).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
for _p in (str(ROOT), str(HERE)):
    if _p not in sys.path:  # run as a script from anywhere
        sys.path.insert(0, _p)

FINE_STEP = 1e-4
STOP_TIME = 10.0
QUICK_STOP = {FINE_STEP: 0.05, None: 0.2}  # simulated seconds in --quick
TIMED_STOP = 1.0  # simulated seconds of the per-FMU timing run (d)
REPEAT = 3  # runs of each measurement; a shared VM's speed varies by half from run to run
PRICE_TARGET = 1.5  # (a)/(b): FMI may cost at most half again the in-process run
PRICE_TARGET_TEXT = f"<= {PRICE_TARGET:g}"
COMPONENT_LABELS = {"cavity": "Cavity", "vehicle": "Vehicle"}
COMPARED = ("vehicle.depth", "vehicle.attitude.theta", "cavity.cavity.length",
            "vehicle.planing.force.y")


def scenario_for(fmu_dir: Path) -> tuple[str, str]:
    """The scenario to run, and a note when it is the stand-in."""
    if (fmu_dir / "VentilationDQN.fmu").is_file():
        return "depth-dqn-adrc", ""
    return ("depth-adrc-constant-cavity",
            f"VentilationDQN.fmu is not in {fmu_dir}: depth-adrc-constant-cavity (the same "
            "loop with the PI ventilation) stands in for depth-dqn-adrc")


def _raw(scenario: str, step: float | None) -> tuple[dict[str, Any], float]:
    """The scenario's file as a dict, and the step to run it at (its own by default); the
    loader keeps each component's sampling period at another step (rescaled_multiple)."""
    from cosim.system import read_toml, resolve_source

    raw = read_toml(resolve_source(scenario))
    default = float(raw.setdefault("experiment", {})["step"])
    return raw, (default if step is None else step)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


# ----------------------------------------------------------------------------- children
def child_run(scenario: str, fmu_dir: Path, step: float | None, stop: float, out: Path,
              in_process: bool) -> dict[str, Any]:
    """One run of the master, over FMI or with every component in-process; its wall
    time is the Result's (instantiation and initialisation included, for both alike)."""
    from cosim.master import simulate
    from cosim.system import load_system

    raw, h = _raw(scenario, step)
    system = load_system(raw, fmu_dir=fmu_dir, stop_time=stop, step=h)
    multiples = {name: c.step_multiple for name, c in system.components.items()
                 if c.step_multiple != 1}
    cpu = time.process_time()
    result = simulate(system, progress=False, in_process=in_process)
    cpu = time.process_time() - cpu
    if not result.ok:
        raise RuntimeError(f"{scenario} at h = {h:g}: {result.status_line()}")
    np.savez(out, time=result.time, **{n: result[n] for n in COMPARED})
    return {"wall": result.wall_time, "cpu": cpu, "sim": stop, "step": h,
            "multiples": multiples, "rss_mb": _peak_rss_mb(), "steps": system.n_steps}


def child_timed(scenario: str, fmu_dir: Path, step: float, stop: float,
                in_process: bool) -> dict[str, Any]:
    """The master's run with a clock around each call (`simulate(timings=)`): us per
    call per component; the reads of outputs that are only recorded (at the samples) are
    left out of the per-call figures, "record" is their total per macro step."""
    from cosim.master import simulate
    from cosim.system import load_system

    raw, h = _raw(scenario, step)
    system = load_system(raw, fmu_dir=fmu_dir, stop_time=stop, step=h)
    timings: dict[str, dict[str, float]] = {}
    result = simulate(system, progress=False, in_process=in_process, timings=timings)
    if not result.ok:
        raise RuntimeError(f"{scenario} at h = {h:g}: {result.status_line()}")
    return {name: {"set": t["set"] / t["steps"] * 1e6, "step": t["step"] / t["steps"] * 1e6,
                   "get": t["get"] / t["steps"] * 1e6, "calls": t["steps"],
                   "record": t["record"] / system.n_steps * 1e6}
            for name, t in timings.items()}


# ----------------------------------------------------------------------------- parent
def _run_child(args: list[str]) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="supercav_bench_") as tmp:
        out = Path(tmp) / "out.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(out), *args]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"benchmark child {' '.join(args)} failed:\n{proc.stderr}")
        return json.loads(out.read_text())


def _row(id_: str, what: str, value: float, unit: str, base_name: str = "",
         base: float | None = None, ratio: float | None = None, target: str = "",
         ok: bool | None = None, note: str = "") -> dict[str, Any]:
    return {"id": id_, "what": what, "value": value, "unit": unit, "baseline": base_name,
            "baseline_value": base, "ratio": ratio, "target": target, "ok": ok, "note": note}


def measure(fmu_dir: Path, quick: bool, scenario: str | None = None,
            repeat: int = 1) -> dict[str, Any]:
    """The table's rows. Each timed run is made `repeat` times, the FMI and the in-process
    runs taking turns (so that a slow spell of a shared machine hits both alike); the
    fastest of each is reported, and the slowest beside it, and the repeated runs must give
    the same numbers."""
    if repeat < 1:
        raise ValueError(f"repeat must be 1 or more, got {repeat}")
    notes: list[str] = []
    if scenario is None:
        scenario, note = scenario_for(fmu_dir)
        if note:
            notes.append(note)
    stop_fine = QUICK_STOP[FINE_STEP] if quick else STOP_TIME
    stop_default = QUICK_STOP[None] if quick else STOP_TIME
    timed_stop = QUICK_STOP[FINE_STEP] if quick else TIMED_STOP
    _, default_step = _raw(scenario, None)
    runs_default = default_step > FINE_STEP
    common = ["--scenario", scenario, "--fmu-dir", str(fmu_dir)]
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in ("a_fine", "b_fine", "a_def",
                                                             "b_def", "d_fmi", "d_inp")}
    with tempfile.TemporaryDirectory(prefix="supercav_bench_") as tmp:
        # every run's samples: the repeated runs and the in-process ones must all be the
        # FMI run's numbers, bit for bit
        npz: dict[str, list[Path]] = {"fine": [], "default": []}

        def run(key: str, mode: str, *args: str) -> None:
            folder = "fine" if key.endswith("fine") else "default"
            npz[folder].append(Path(tmp) / f"{key}{len(npz[folder])}.npz")
            runs[key].append(_run_child([*common, "--mode", mode, *args, "--npz",
                                         str(npz[folder][-1])]))

        for _ in range(repeat):
            run("a_fine", "fmi", "--step", repr(FINE_STEP), "--stop", repr(stop_fine))
            run("b_fine", "inprocess", "--step", repr(FINE_STEP), "--stop", repr(stop_fine))
            if runs_default:
                run("a_def", "fmi", "--stop", repr(stop_default))
                run("b_def", "inprocess", "--stop", repr(stop_default))
            for key, mode in (("d_fmi", "fmi-timed"), ("d_inp", "inprocess-timed")):
                runs[key].append(_run_child([*common, "--mode", mode, "--step",
                                             repr(FINE_STEP), "--stop", repr(timed_stop)]))
        for files in npz.values():
            same_results(files)
        diff = None
        if runs_default:
            with np.load(npz["fine"][0]) as f, np.load(npz["default"][0]) as d:
                diff = _differences(f, d)
    rows = build_rows(scenario, default_step, fastest(runs["a_fine"]),
                      fastest(runs["b_fine"]),
                      fastest(runs["a_def"]) if runs_default else None,
                      fastest(runs["b_def"]) if runs_default else None, diff,
                      fastest_calls(runs["d_fmi"]), fastest_calls(runs["d_inp"]))
    from cosim.bench import machine

    return {"benchmark": "loop", "scenario": scenario, "rows": rows, "notes": notes,
            "machine": machine(), "quick": quick, "repeat": repeat}


def fastest(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run of least wall time, with the slowest's wall time, the number of runs and the
    largest peak memory of them all."""
    best = dict(min(runs, key=lambda r: r["wall"]))
    best["slowest"] = max(r["wall"] for r in runs)
    best["runs"] = len(runs)
    best["rss_mb"] = max(r["rss_mb"] for r in runs)
    return best


def fastest_calls(runs: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    """Per component and per figure (set, step, get, ...), the least over the runs."""
    return {comp: {key: min(r[comp][key] for r in runs) for key in runs[0][comp]}
            for comp in runs[0]}


def same_results(files: list[Path]) -> None:
    """Runs of one system (repeated, over FMI or in-process) must record the same
    numbers, bit for bit."""
    if len(files) < 2:
        return
    with np.load(files[0]) as first:
        ref = {k: first[k] for k in first.files}
    for other in files[1:]:
        with np.load(other) as f:
            for key, value in ref.items():
                if not np.array_equal(f[key], value, equal_nan=True):
                    raise RuntimeError(f"the runs differ in {key}: repeated runs, and the "
                                       "in-process runs against those over FMI, must "
                                       "record the same numbers")


def build_rows(scenario: str, default_step: float, a_fine: dict[str, Any],
               b_fine: dict[str, Any], a_def: dict[str, Any] | None,
               b_def: dict[str, Any] | None, diff: dict[str, tuple[float, str]] | None,
               d_fmi: dict[str, Any], d_inp: dict[str, Any]) -> list[dict[str, Any]]:
    """The table's rows from what the children measured."""
    runs_default = a_def is not None
    rows = []
    rtf = a_fine["sim"] / a_fine["wall"]
    rows.append(_row("a", f"{scenario}, {a_fine['sim']:g} s at h = {FINE_STEP:g} s over FMI: "
                     "wall time", a_fine["wall"], "s", "simulated time", a_fine["sim"],
                     a_fine["wall"] / a_fine["sim"], "<= 1 (aim 0.5)",
                     a_fine["wall"] <= a_fine["sim"]))
    rows.append(_row("a", f"  real-time factor at h = {FINE_STEP:g} s", rtf, "x", "", None,
                     None, ">= 1 (aim 2)", rtf >= 1.0))
    rows.append(_row("a", "  CPU time of that run (the machine may be shared)", a_fine["cpu"],
                     "s"))
    rows.extend(_slowest("a", a_fine))
    if runs_default:
        rtf_d = a_def["sim"] / a_def["wall"]
        rows.append(_row("a", f"{scenario}, {a_def['sim']:g} s at h = {default_step:g} s "
                         "(default) over FMI: wall time", a_def["wall"], "s", "simulated time",
                         a_def["sim"], a_def["wall"] / a_def["sim"], "<= 1 (aim 0.5)",
                         a_def["wall"] <= a_def["sim"]))
        rows.append(_row("a", f"  real-time factor at h = {default_step:g} s", rtf_d, "x", "",
                         None, None, ">= 1 (aim 2)", rtf_d >= 1.0))
        rows.append(_row("a", "  CPU time of that run", a_def["cpu"], "s"))
        rows.extend(_slowest("a", a_def))
        for name, (value, unit) in diff.items():
            rows.append(_row("a", f"  max |h = {default_step:g} s run - h = {FINE_STEP:g} s "
                             f"run| of {name}", value, unit))
    ratio = a_fine["wall"] / b_fine["wall"]
    rows.append(_row("b", f"same system in-process (the master's loop, every FMU's slave "
                     f"class called directly), h = {FINE_STEP:g} s: wall time",
                     b_fine["wall"], "s", "", None, None))
    rows.extend(_slowest("b", b_fine))
    rows.append(_row("b", f"  price of FMI (a)/(b) at h = {FINE_STEP:g} s", ratio, "x",
                     "in-process wall", b_fine["wall"], ratio, PRICE_TARGET_TEXT,
                     ratio <= PRICE_TARGET))
    # on a shared machine the CPU times say the same with less of the others' load in it
    rows.append(_row("b", "  CPU time of that run; (a)/(b) in CPU time", b_fine["cpu"], "s",
                     "(a)'s CPU time", a_fine["cpu"], a_fine["cpu"] / b_fine["cpu"]))
    # per macro step against what real time allows (h): the FMI share alone is the floor
    # that no model speed-up removes
    steps = round(a_fine["sim"] / FINE_STEP)
    budget = FINE_STEP * 1e6
    per_b = b_fine["wall"] / steps * 1e6
    per_fmi = (a_fine["wall"] - b_fine["wall"]) / steps * 1e6
    rows.append(_row("b", "  per macro step: the models in-process (b)", per_b, "us",
                     "real time allows", budget, per_b / budget))
    rows.append(_row("b", "  per macro step: the price of FMI alone, (a) - (b)", per_fmi, "us",
                     "real time allows", budget, per_fmi / budget))
    if runs_default:
        ratio_d = a_def["wall"] / b_def["wall"]
        rows.append(_row("b", f"same system in-process, h = {default_step:g} s: wall time",
                         b_def["wall"], "s", "", None, None))
        rows.extend(_slowest("b", b_def))
        rows.append(_row("b", f"  price of FMI (a)/(b) at h = {default_step:g} s", ratio_d,
                         "x", "in-process wall", b_def["wall"], ratio_d, PRICE_TARGET_TEXT,
                         ratio_d <= PRICE_TARGET))
    # (d): what one step of each model costs in-process (its set, do_step and get in the
    # master's loop), against the same over FMI
    for comp, i in d_inp.items():
        f = d_fmi[comp]
        label = COMPONENT_LABELS.get(comp, comp)
        inside = i["set"] + i["step"] + i["get"]
        over_fmi = f["set"] + f["step"] + f["get"]
        rows.append(_row("d", f"{label}: set + do_step + get in-process, h = {FINE_STEP:g} s",
                         inside, "us", "over FMI", over_fmi, over_fmi / inside))
        if comp in ("cavity", "vehicle"):
            rows.append(_row("d", f"  {label} do_step alone in-process", i["step"], "us",
                             "over FMI", f["step"], f["step"] / i["step"]))
    rows.append(_row("e", f"peak resident memory of (a), h = {FINE_STEP:g} s",
                     a_fine["rss_mb"], "MB", "in-process (b)", b_fine["rss_mb"],
                     a_fine["rss_mb"] / b_fine["rss_mb"], "< 500 MB", a_fine["rss_mb"] < 500))
    return rows


def _slowest(id_: str, run: dict[str, Any]) -> list[dict[str, Any]]:
    """The spread of repeated runs, against the fastest (the figure reported)."""
    if run.get("runs", 1) < 2:
        return []
    return [_row(id_, f"  slowest of the {run['runs']} runs (the fastest is the figure)",
                 run["slowest"], "s", "fastest", run["wall"], run["slowest"] / run["wall"])]


def _differences(fine: Any, default: Any) -> dict[str, tuple[float, str]]:
    """Largest differences at the sample times common to both runs."""
    tf, td = fine["time"], default["time"]
    n = min(len(tf), len(td))
    if not np.allclose(tf[:n], td[:n], rtol=0, atol=1e-9):
        raise RuntimeError("the two runs do not sample at the same times")
    units = {"vehicle.depth": "m", "vehicle.attitude.theta": "rad",
             "cavity.cavity.length": "m", "vehicle.planing.force.y": "N"}
    return {name: (float(np.max(np.abs(fine[name][:n] - default[name][:n]))), units[name])
            for name in COMPARED}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=None, help="default: depth-dqn-adrc when its FMUs "
                   "are built, else depth-adrc-constant-cavity")
    p.add_argument("--fmu-dir", default=None, help="default $SUPERCAV_FMU_DIR or build/fmus")
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument("--repeat", type=int, default=None, help="runs of each timed measurement, "
                   f"the fastest reported (default {REPEAT}, 1 with --quick)")
    p.add_argument("--json", metavar="OUT", help="also write the report as JSON")
    p.add_argument("--child", metavar="OUT", help=argparse.SUPPRESS)
    p.add_argument("--mode", help=argparse.SUPPRESS)
    p.add_argument("--step", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--stop", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--npz", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    from cosim.system import default_fmu_dir

    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else default_fmu_dir()
    if args.child:
        if args.mode in ("fmi", "inprocess"):
            out = child_run(args.scenario, fmu_dir, args.step, args.stop, Path(args.npz),
                            args.mode == "inprocess")
        elif args.mode in ("fmi-timed", "inprocess-timed"):
            out = child_timed(args.scenario, fmu_dir, args.step, args.stop,
                              args.mode == "inprocess-timed")
        else:
            raise SystemExit(f"unknown mode {args.mode}")
        Path(args.child).write_text(json.dumps(out))
        _exit_now()
    repeat = args.repeat if args.repeat is not None else (1 if args.quick else REPEAT)
    report = measure(fmu_dir, args.quick, args.scenario, repeat)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    else:
        from cosim.bench import format_machine, format_table

        print(format_machine(report["machine"]))
        for note in report["notes"]:
            print(f"note: {note}")
        print(format_table([report]))
    return 0


def _exit_now() -> None:
    """Leave without the interpreter's shutdown: a process that has loaded pythonfmu FMUs
    can abort in it ("corrupted double-linked list", a known pythonfmu/uarray teardown
    problem) after everything is done, which would fail a finished measurement."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    raise SystemExit(main())
