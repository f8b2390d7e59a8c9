"""The co-simulation loop of a depth scenario: FMI against in-process, time and memory.

    python benchmarks/bench_loop.py [--scenario NAME] [--fmu-dir DIR] [--repeat N] [--quick]
                                    [--json OUT]

Rows (a), (b), (d) and (e) of `supercav bench` (docs/performance.md):

(a) the scenario (`depth-dqn-adrc`; `depth-adrc-constant-cavity` while VentilationDQN.fmu is
    not built) run by the master over FMI: 10 s simulated at a 1e-4 s communication step,
    wall time and real-time factor; and at the scenario's own step (1e-3 s), with the
    largest differences of its results from the 1e-4 s run. At the finer step the
    scenario's step multiples are scaled by the ratio of the steps, so that the components
    that have one keep their period in seconds (the ventilation still decides every 10 ms);
    the others (depth and pitch) exchange at every macro step, as the Cavity and the
    Vehicle do;
(b) the same system stepped in-process (benchmarks/inprocess_loop.py: the same models, the
    same order and step multiples, no FMI), at both steps: (a)/(b) is the price of FMI;
(d) what one step of the Cavity and of the Vehicle costs: do_step over FMI (and the
    setReal/getReal around it) in the master's loop against the in-process step;
(e) the peak resident memory of (a), against that of (b).

Every figure comes from a fresh child process (so that the memory peaks are each run's
own); the runs are sequential, on a machine that may have other work: the load average is
printed with the table. Each measurement is made --repeat times (default 3), the FMI and
the in-process runs taking turns; the fastest of each is the figure, the slowest is printed
beside it, and the repeated runs must record the same numbers bit for bit. --quick runs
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
COMPARED = ("vehicle.depth", "vehicle.attitude.theta", "cavity.cavity.length",
            "vehicle.planing.force.y")


def scenario_for(fmu_dir: Path) -> tuple[str, str]:
    """The scenario to run, and a note when it is the stand-in."""
    if (fmu_dir / "VentilationDQN.fmu").is_file():
        return "depth-dqn-adrc", ""
    return ("depth-adrc-constant-cavity",
            f"VentilationDQN.fmu is not in {fmu_dir}: depth-adrc-constant-cavity (the same "
            "loop with the PI ventilation) stands in for depth-dqn-adrc")


def _raw(scenario: str, step: float | None) -> tuple[dict[str, Any], float, dict[str, int]]:
    """The scenario's file as a dict, with the step multiples scaled to a finer step."""
    from cosim.system import read_toml, resolve_source

    raw = read_toml(resolve_source(scenario))
    exp = raw.setdefault("experiment", {})
    default = float(exp["step"])
    multiples = dict(exp.get("step_multiples", {}))
    if step is not None and step != default:
        ratio = default / step
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f"step {step} does not divide the scenario's {default}")
        multiples = {k: int(v) * round(ratio) for k, v in multiples.items()}
        exp["step_multiples"] = multiples
    return raw, (default if step is None else step), multiples


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


# ----------------------------------------------------------------------------- children
def child_fmi(scenario: str, fmu_dir: Path, step: float | None, stop: float,
              out: Path) -> dict[str, Any]:
    from cosim.master import simulate
    from cosim.system import load_system

    raw, h, multiples = _raw(scenario, step)
    system = load_system(raw, fmu_dir=fmu_dir, stop_time=stop, step=h)
    cpu = time.process_time()
    result = simulate(system, progress=False)
    cpu = time.process_time() - cpu
    if not result.ok:
        raise RuntimeError(f"{scenario} at h = {h:g}: {result.status_line()}")
    np.savez(out, time=result.time, **{n: result[n] for n in COMPARED})
    return {"wall": result.wall_time, "cpu": cpu, "sim": stop, "step": h,
            "multiples": multiples, "rss_mb": _peak_rss_mb(), "steps": system.n_steps}


def child_inprocess(scenario: str, step: float | None, stop: float) -> dict[str, Any]:
    import cosim.master  # noqa: F401  (imported before the FMI run's clock starts too)

    _, h, multiples = _raw(scenario, step)
    # the master's wall time includes instantiating the FMUs, which import the models (and
    # scipy, for the Cavity's steady state), and initialising them: this one includes the
    # same imports and initialisation
    t0, cpu = time.perf_counter(), time.process_time()
    from inprocess_loop import InProcessSystem

    system = InProcessSystem(scenario, h, stop, multiples=multiples)
    system.initialize()
    t_start = time.perf_counter() - t0
    wall = system.run()
    cpu = time.process_time() - cpu
    return {"wall": wall + t_start, "cpu": cpu, "loop": wall, "start": t_start, "sim": stop,
            "step": h, "rss_mb": _peak_rss_mb()}


def child_fmi_timed(scenario: str, fmu_dir: Path, step: float, stop: float) -> dict[str, Any]:
    """The master's loop with a clock around each FMI call (us per call per component)."""
    from cosim import master as m
    from cosim.slave import open_slave
    from cosim.system import load_system

    raw, h, _ = _raw(scenario, step)
    system = load_system(raw, fmu_dir=fmu_dir, stop_time=stop, step=h)
    start, n = system.start_time, system.n_steps
    layout = m._Layout(system)
    buf = np.zeros(layout.size)
    for slot, value in layout.constants.items():
        buf[slot] = value
    for s in layout.constant + layout.varying:
        buf[layout.slot[s.name]] = s.value_at(start)
    times = start + np.arange(1, n + 1) * h
    block = (np.column_stack([s.evaluate(times) for s in layout.varying])
             if layout.varying else None)
    slaves = {name: open_slave(system.components[name].fmu, instance_name=name)
              for name in system.order}
    try:
        plans = [m._Plan(i, name, slaves[name], system, layout, buf)
                 for i, name in enumerate(system.order)]
        failure = m._initialize(system, slaves, plans, layout, buf)
        if failure is not None:
            raise RuntimeError(f"initialisation failed: {failure}")
        rows = [p.row() for p in plans]
        acc = {p.name: [0.0, 0.0, 0.0, 0, 0.0] for p in plans}  # set, step, get, calls, rec
        names = [p.name for p in plans]
        clock, take = time.perf_counter, buf.take
        for k in range(n):
            t = start + k * h
            for name, (_ci, every, dt, handle, set_real, do_step, get_real, src, in_np, in_vr,
                       n_in, in_c, out_vr, n_out, out_c, extra_in, extra_out) in zip(
                           names, rows, strict=True):
                if every != 1:
                    if k % every:
                        continue
                    if k + every > n:
                        dt = (n - k) * h
                a = acc[name]
                c0 = clock()
                if n_in:
                    take(src, None, in_np, "clip")
                    if set_real(handle, in_vr, n_in, in_c) > 1:
                        raise RuntimeError(f"{name}: fmi2SetReal failed at t = {t}")
                if extra_in is not None:
                    extra_in(k)
                c1 = clock()
                status = do_step(handle, t, dt, 1)
                c2 = clock()
                if status > 1:
                    raise RuntimeError(f"{name}: fmi2DoStep returned {status} at t = {t}")
                if n_out:
                    get_real(handle, out_vr, n_out, out_c)
                if extra_out is not None:
                    extra_out(k)
                c3 = clock()
                a[0] += c1 - c0
                a[1] += c2 - c1
                a[2] += c3 - c2
                a[3] += 1
            if block is not None:
                buf[layout.sig_lo:layout.sig_hi] = block[k]
            if (k + 1) % system.output_every == 0:
                for p in plans:  # as the master: outputs only recorded, read at the samples
                    if getattr(p, "record_out", None) is not None:  # older masters: none
                        c0 = clock()
                        p.record_out(k)
                        acc[p.name][4] += clock() - c0
    finally:
        for slave in slaves.values():
            slave.free()
    # the reads of outputs that are only recorded (at the samples) are left out of the
    # per-call figures: "record" is their total per macro step
    return {name: {"set": a[0] / a[3] * 1e6, "step": a[1] / a[3] * 1e6,
                   "get": a[2] / a[3] * 1e6, "calls": a[3], "record": a[4] / n * 1e6}
            for name, a in acc.items()}


def child_inprocess_timed(scenario: str, step: float, stop: float) -> dict[str, Any]:
    from inprocess_loop import InProcessSystem

    _, h, multiples = _raw(scenario, step)
    system = InProcessSystem(scenario, h, stop, multiples=multiples)
    system.initialize()
    system.run(timed=True)
    calls = system.calls()
    return {name: {"step": total / calls[name] * 1e6, "calls": calls[name]}
            for name, total in system.timings.items()}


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
    _, default_step, _ = _raw(scenario, None)
    runs_default = default_step > FINE_STEP
    common = ["--scenario", scenario, "--fmu-dir", str(fmu_dir)]
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in ("a_fine", "b_fine", "a_def",
                                                             "b_def", "d_fmi", "d_inp")}
    with tempfile.TemporaryDirectory(prefix="supercav_bench_") as tmp:
        npz: dict[str, list[Path]] = {"fine": [], "default": []}
        for i in range(repeat):
            npz["fine"].append(Path(tmp) / f"fine{i}.npz")
            runs["a_fine"].append(_run_child([
                *common, "--mode", "fmi", "--step", repr(FINE_STEP), "--stop", repr(stop_fine),
                "--npz", str(npz["fine"][-1])]))
            runs["b_fine"].append(_run_child([*common, "--mode", "inprocess", "--step",
                                              repr(FINE_STEP), "--stop", repr(stop_fine)]))
            if runs_default:
                npz["default"].append(Path(tmp) / f"default{i}.npz")
                runs["a_def"].append(_run_child([*common, "--mode", "fmi", "--stop",
                                                 repr(stop_default), "--npz",
                                                 str(npz["default"][-1])]))
                runs["b_def"].append(_run_child([*common, "--mode", "inprocess", "--stop",
                                                 repr(stop_default)]))
            runs["d_fmi"].append(_run_child([*common, "--mode", "fmi-timed", "--step",
                                             repr(FINE_STEP), "--stop", repr(timed_stop)]))
            runs["d_inp"].append(_run_child([*common, "--mode", "inprocess-timed", "--step",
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
    """Repeated runs of one command must record the same numbers, bit for bit."""
    if len(files) < 2:
        return
    with np.load(files[0]) as first:
        ref = {k: first[k] for k in first.files}
    for other in files[1:]:
        with np.load(other) as f:
            for key, value in ref.items():
                if not np.array_equal(f[key], value, equal_nan=True):
                    raise RuntimeError(f"repeated runs differ in {key}: the run is not "
                                       "reproducible")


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
    rows.append(_row("b", f"same system in-process, h = {FINE_STEP:g} s: wall time",
                     b_fine["wall"], "s", "", None, None))
    rows.extend(_slowest("b", b_fine))
    rows.append(_row("b", f"  price of FMI (a)/(b) at h = {FINE_STEP:g} s", ratio, "x",
                     "in-process wall", b_fine["wall"], ratio, "<= 1.3", ratio <= 1.3))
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
                         "x", "in-process wall", b_def["wall"], ratio_d, "<= 1.3",
                         ratio_d <= 1.3))
    for comp, label in (("cavity", "Cavity"), ("vehicle", "Vehicle")):
        f, i = d_fmi[comp], d_inp[comp]
        rows.append(_row("d", f"{label} do_step at h = {FINE_STEP:g} s (FMI)", f["step"], "us",
                         "in-process step", i["step"], f["step"] / i["step"]))
        rows.append(_row("d", f"  {label} setReal + getReal around it", f["set"] + f["get"],
                         "us", "", None, None))
    for comp in d_fmi:
        if comp not in ("cavity", "vehicle"):
            f, i = d_fmi[comp], d_inp[comp]
            total = f["set"] + f["step"] + f["get"]
            rows.append(_row("d", f"  {comp}: set + do_step + get (FMI)", total, "us",
                             "in-process step", i["step"], total / i["step"]))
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
        if args.mode == "fmi":
            out = child_fmi(args.scenario, fmu_dir, args.step, args.stop, Path(args.npz))
        elif args.mode == "inprocess":
            out = child_inprocess(args.scenario, args.step, args.stop)
        elif args.mode == "fmi-timed":
            out = child_fmi_timed(args.scenario, fmu_dir, args.step, args.stop)
        elif args.mode == "inprocess-timed":
            out = child_inprocess_timed(args.scenario, args.step, args.stop)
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
