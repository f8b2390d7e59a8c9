"""The `supercav` command line: a thin layer over the library API.

Every command returns an exit code: 0 for success, 1 for a user error (bad system file,
missing FMU or file, bad option), 2 for a run that an FMU stopped (its partial results are
written first), 128 + the signal number when SIGINT, SIGTERM or SIGHUP stopped a run (130,
143, 129; its partial results are written first). A user error prints one line on stderr,
no traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

DEFAULT_FMU_DIR = Path("build") / "fmus"


def _fmu_dir(args: argparse.Namespace) -> Path:
    from .system import default_fmu_dir

    return Path(args.fmu_dir) if getattr(args, "fmu_dir", None) else default_fmu_dir()


def _note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


# ------------------------------------------------------------------------------ build
def _cmd_build(args: argparse.Namespace) -> int:
    from .build import build_all

    results = build_all(Path(args.out), names=args.names or None,
                        include_testing=args.testing, force=args.force)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.spec.name:22s} {state:11s} {result.path}")
    return 0


# ------------------------------------------------------------------------------ run
def _build_missing(err: Any, args: argparse.Namespace) -> bool:
    """Build the catalog FMUs a system misses in the default FMU folder; False if none."""
    from .system import FMU_DIR_ENV, default_fmu_dir

    if getattr(args, "no_build", False) or args.fmu_dir or os.environ.get(FMU_DIR_ENV):
        return False
    from .catalog import CATALOG

    folder = default_fmu_dir()
    known = {item.name for item in CATALOG}
    names = sorted({p.stem for p in err.missing_fmus
                    if p.parent == folder and p.suffix == ".fmu" and p.stem in known})
    if not names:
        return False
    from .build import build_all

    print(f"building {', '.join(names)} into {folder} (once; `supercav build` builds all)",
          file=sys.stderr)
    build_all(folder, names=names)
    return True


def _load(args: argparse.Namespace, **extra: Any) -> Any:
    from .system import SystemFileError, load_system

    def load() -> Any:
        return load_system(args.system, fmu_dir=_fmu_dir(args), overrides=args.set or None,
                           swaps=args.swap or None, maps=getattr(args, "map", None) or None,
                           **extra)

    try:
        system = load()
    except SystemFileError as err:
        # the README's quick start runs a scenario on a fresh clone: build what is missing
        if not err.missing_fmus or not _build_missing(err, args):
            raise
        system = load()
    for note in system.notes:
        _note(note)
    return system


def _format_metric(value: Any) -> str:
    if isinstance(value, float):
        return "n/a" if not math.isfinite(value) else f"{value:.6g}"
    return "n/a" if value is None else str(value)


def _output_folder(out: Path, force: bool) -> Path:
    """Check `--out` before anything runs; return the temporary sibling to write into.

    The results are written there and renamed into place once complete, so a folder is
    never half-overwritten; an existing folder with files in it needs `--force`."""
    import tempfile

    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is an existing file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f"--out {out} already holds results (pass --force to replace "
                         "them, or choose another folder)")
    from .files import private_to_public

    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    private_to_public(staging, directory=True)
    return staging


def _move_into_place(staging: Path, out: Path) -> None:
    import shutil
    import tempfile

    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        out.rename(old / out.name)
        staging.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        staging.rename(out)


def _cmd_run(args: argparse.Namespace) -> int:
    import shutil

    from .master import exit_status_of_signal, simulate, stop_on_signals

    system = _load(args, stop_time=args.stop_time, step=args.step,
                   output_interval=args.output_interval, algorithm=args.algorithm)
    progress = False if args.quiet else None
    out = Path(args.out) if args.out else Path("results") / system.name
    # from here on a signal only asks the run to stop; the results are still written
    with stop_on_signals(redeliver=False):
        staging = _output_folder(out, args.force)
        try:
            result = simulate(system, progress=progress, spool_dir=staging,
                              in_process=args.in_process)
            if args.plot and not args.quiet and sys.stderr.isatty():
                # after the progress bar, the plots take seconds: say what is going on
                print("writing the results and plotting ...", file=sys.stderr, flush=True)
            written = result.write_outputs(staging, plot=args.plot)
            _move_into_place(staging, out)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    written = {key: out / path.name for key, path in written.items()}
    if not args.quiet:
        for key, value in result.metrics().items():
            if key != "status":
                print(f"{key:30s} {_format_metric(value)}")
        print(f"wrote {', '.join(str(p) for p in written.values())}")
    if result.status.startswith("interrupted"):
        print(f"supercav run: {result.status_line()} (partial results in {out})",
              file=sys.stderr)
        return exit_status_of_signal(result.stop_signal or 2)
    if not result.ok and system.ends_as_expected(result.status):
        # the scenario says it ends this way (the paper's uncontrolled divergence)
        print(f"{result.status_line()}\n  as the scenario expects: {system.expected[1]}")
        for line in _swap_lines(system):
            print(line)
        return 0
    if not result.ok:
        print(f"supercav run: {result.status_line()} (partial results in {out})",
              file=sys.stderr)
        for line in _swap_lines(system):
            print(line, file=sys.stderr)
        return 2
    print(result.status_line())
    for line in _swap_lines(system):
        print(line)
    return 0


def _swap_lines(system: Any) -> list[str]:
    """What a reader of the summary must know: which components run another FMU."""
    return [f"  {name}: swapped to {comp.fmu.name} ({comp.fmu})"
            + (f", mapped: {', '.join(f'{m.role}={m.var}' for m in comp.map.maps.values())}"
               if comp.map is not None and comp.map.maps else "")
            for name, comp in system.components.items()
            if comp.label.startswith("--swap")]


# ------------------------------------------------------------------------------ list / info
def _cmd_list(args: argparse.Namespace) -> int:
    from .scenarios import list_scenarios

    scenarios = list_scenarios()
    width = max((len(n) for n, _ in scenarios), default=0)
    for name, description in scenarios:
        print(f"{name:{width}s}  {description}")
    return 0


def _find_fmu(text: str, fmu_dir: Path) -> Path:
    path = Path(text)
    for candidate in (path, fmu_dir / path, fmu_dir / f"{text}.fmu"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no FMU {text} (looked in . and {fmu_dir}; build them with "
                            "`supercav build`)")


def _cmd_info(args: argparse.Namespace) -> int:
    from fmpy import read_model_description

    from .system import start_value, variable_unit

    path = _find_fmu(args.fmu, _fmu_dir(args))
    try:
        md = read_model_description(str(path))
    except Exception as err:  # FMPy raises plain exceptions for broken archives
        raise ValueError(f"cannot read {path}: {err}") from None
    kinds = [k for k, present in (("co-simulation", md.coSimulation),
                                  ("model exchange", md.modelExchange)) if present]
    print(f"{md.modelName}  ({path})")
    print(f"  FMI {md.fmiVersion} {', '.join(kinds)}; generated by {md.generationTool}")
    if md.description:
        print(f"  {md.description}")
    if md.defaultExperiment is not None:
        d = md.defaultExperiment
        parts = [f"{k} {getattr(d, a)}" for k, a in (("start", "startTime"), ("stop", "stopTime"),
                                                      ("step", "stepSize")) if getattr(d, a)]
        if parts:
            print(f"  default experiment: {', '.join(parts)}")
    for title, causality in (("inputs", "input"), ("outputs", "output"),
                             ("parameters", "parameter")):
        rows = [v for v in md.modelVariables if v.causality == causality]
        print(f"\n{title} ({len(rows)}):")
        if not rows:
            continue
        table = []
        for v in rows:
            start = start_value(v)
            rng = ""
            if v.min is not None or v.max is not None:
                lo, hi = ("" if x is None else x for x in (v.min, v.max))
                rng = f"[{lo}, {hi}]"
            table.append((v.name, v.type, variable_unit(v, "1") if v.type == "Real" else "",
                          "" if start is None else str(start), rng, v.description or ""))
        widths = [max(len(r[i]) for r in table) for i in range(5)]
        for r in table:
            print("  " + "  ".join(r[i].ljust(widths[i]) for i in range(5)) + "  " + r[5])
    return 0


# ------------------------------------------------------------------------------ plot / ssp
def _cmd_plot(args: argparse.Namespace) -> int:
    from .plots import plot_result
    from .results import read_results

    result = read_results(args.results)
    out = Path(args.out) if args.out else Path(args.results).parent
    if not len(result.time):
        raise ValueError(f"{args.results} has no samples to plot")
    for path in plot_result(result, out):
        print(path)
    return 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from .ssp import export_ssp

    system = _load(args)
    for warning in export_ssp(system, args.out, parameters="ssv" if args.ssv else "inline"):
        print(f"warning: {warning}", file=sys.stderr)
    print(f"wrote {args.out}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    try:
        from .validate import validate_paths
    except ImportError as err:
        raise RuntimeError(f"the FMU validator is not available ({err})") from None
    if args.fmus:
        paths = [_find_fmu(p, _fmu_dir(args)) for p in args.fmus]
    else:
        folder = _fmu_dir(args)
        paths = sorted(folder.glob("*.fmu"))
        if not paths:
            raise FileNotFoundError(f"no FMUs in {folder} (build them with `supercav build`)")
    problems = validate_paths(paths, strict=args.strict, as_json=args.json)
    return 1 if problems else 0  # errors (and warnings with --strict); the summary counts


def _cmd_sweep(args: argparse.Namespace) -> int:
    from fmus.cavity.sweep import run_sweep
    from fmus.cavity.sweep_plot import plot_sweep

    out = Path(args.out)
    csv_path = run_sweep(out)
    png_path = out / "cavity_sweep.png"
    plot_sweep(csv_path, png_path)
    print(f"wrote {csv_path}, {png_path}")
    return 0


def _cmd_train_dqn(args: argparse.Namespace) -> int:
    from .rl.train_dqn import main as train_main

    rest = args.train_args
    return train_main(rest[1:] if rest[:1] == ["--"] else rest)


def _cmd_eval_ventilation(args: argparse.Namespace) -> int:
    from .rl.evaluate import run as eval_run

    return eval_run(args)


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import run_report

    index = run_report(Path(args.out), fmu_dir=_fmu_dir(args), quick=args.quick)
    print(f"wrote {index}")
    return 0


def _cmd_ensemble(args: argparse.Namespace) -> int:
    from .ensemble import load_spec, run_ensemble

    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path("results") / f"ensemble-{spec.name}"
    run = run_ensemble(spec, out, n_cases=args.cases, seed=args.seed, workers=args.workers,
                       scheduler=args.scheduler, fmu_dir=_fmu_dir(args),
                       shared_fmu_dir=args.shared_fmus, resume=args.resume,
                       keep_runs=args.keep_runs, progress=False if args.quiet else None,
                       build=not args.no_build)
    s = run.summary
    lo, hi = s["success_rate_ci95"]
    print(f"{spec.name}: {s['cases']} cases, {s['successes']} succeeded "
          f"({100 * (s['success_rate'] or 0):.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f} %) "
          f"in {run.wall_time_s:.0f} s on {s['workers']} worker(s)")
    for label, block in s["systems"].items():
        print(f"  {label}: {block['successes']}/{block['cases']} succeeded, statuses "
              f"{block['statuses']}")
    print(f"wrote {', '.join(str(p) for p in run.files.values())}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_benchmarks

    return run_benchmarks(args.names, quick=args.quick, repeat=args.repeat)


# ------------------------------------------------------------------------------ flight
def _trim_from_args(args: argparse.Namespace) -> Any:
    from .flight import trim

    return trim(args.speed, args.depth, cavity_length=args.cavity_length, sigma_c=args.sigma,
                overrides=args.set, turn_rate=args.turn_rate,
                lateral_acceleration=args.lateral_acceleration)


def _cmd_trim(args: argparse.Namespace) -> int:
    if args.schedule:
        from .flight import write_schedule

        print(f"wrote {write_schedule(Path(args.schedule), args.set)}")
        return 0
    point = _trim_from_args(args)
    print(point.to_json() if args.json else point.table())
    return 0


def _cmd_linearize(args: argparse.Namespace) -> int:
    from .flight import linear_model_json, linearize, write_linear_model

    model = linearize(_trim_from_args(args), cavity=args.cavity)
    if args.out:
        write_linear_model(model, Path(args.out))
    if args.json:
        print(linear_model_json(model))
    else:
        print(model.trim.table())
        print(model.table())
        if args.out:
            print(f"wrote {args.out}")
    return 0


def _flight_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--speed", type=float, default=70.0, help="speed, m/s (default 70)")
    p.add_argument("--depth", type=float, default=5.0,
                   help="depth of the centre of mass, m, positive down (default 5)")
    cavity = p.add_mutually_exclusive_group()
    cavity.add_argument("--cavity-length", type=float, metavar="L",
                        help="steady cavity length, m (default 1.8)")
    cavity.add_argument("--sigma", type=float, metavar="SIGMA_C",
                        help="the cavity's cavitation number instead of its length")
    turn = p.add_mutually_exclusive_group()
    turn.add_argument("--turn-rate", type=float, metavar="R",
                      help="a steady level turn at R rad/s (positive to port) instead of "
                           "straight flight")
    turn.add_argument("--lateral-acceleration", type=float, metavar="A",
                      help="a steady level turn with centripetal acceleration A m/s^2 "
                           "(9.81: a 1 g turn; positive to port)")
    p.add_argument("--set", action="append", metavar="MODEL.FIELD=VALUE", default=[],
                   help="a vehicle or cavity model parameter (vehicle.mass=7.9, "
                        "cavity.leakage_gamma=0.02); repeatable")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")


# ------------------------------------------------------------------------------ parser
def _system_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", help="system file (TOML) or built-in scenario name")
    p.add_argument("--set", action="append", metavar="COMP.VAR=VALUE", default=[],
                   help="set a parameter, an input start value or a signal field "
                        "(SIGNAL.FIELD=VALUE); repeatable")
    p.add_argument("--swap", action="append", metavar="COMP=FILE.fmu", default=[],
                   help="replace a component's FMU by one with the same interface; repeatable")
    p.add_argument("--map", action="append", metavar="COMP.ROLE_VAR=FMU_VAR[:UNIT]",
                   default=[],
                   help="a role variable of COMP played by the FMU's FMU_VAR, in UNIT (deg, mm, "
                        "g/s, ...; default: its declared unit), with :gain=G, :offset=O or "
                        ":sign=-1 (role = gain * FMU + offset); repeatable (docs/master.md)")
    p.add_argument("--fmu-dir", help="folder of the FMUs named in the system file (default "
                                     "$SUPERCAV_FMU_DIR or build/fmus)")
    p.add_argument("--no-build", action="store_true",
                   help="do not build missing FMUs into the default folder build/fmus")


class _Parser(argparse.ArgumentParser):
    """argparse, with a bad option a user error like any other: exit status 1."""

    def error(self, message: str) -> Any:
        self.print_usage(sys.stderr)
        self.exit(1, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="supercav",
        description="FMI co-simulation and control of ventilated supercavitating vehicles")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs into build/fmus/")
    p.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder")
    p.add_argument("--testing", action="store_true", help="also build the test FMUs")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("run", help="run a system file or a built-in scenario")
    _system_options(p)
    p.add_argument("--stop-time", type=float, metavar="T", help="override the stop time, s")
    p.add_argument("--step", type=float, metavar="H",
                   help="override the communication step, s (a component's step multiple "
                        "keeps its sampling period, docs/master.md)")
    p.add_argument("--output-interval", type=float, metavar="DT",
                   help="override the output interval, s (a multiple of the step)")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                   help="override the coupling algorithm")
    p.add_argument("--out", metavar="DIR", help="output folder (default results/NAME)")
    p.add_argument("--plot", action="store_true", help="also write the PNG panels")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no metrics listing")
    p.add_argument("--force", action="store_true",
                   help="replace the results already in the output folder")
    p.add_argument("--in-process", action="store_true",
                   help="run every FMU's own Python slave class in this process, by the "
                        "same loop (the same numbers, without the FMI calls' cost)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("info", help="describe an FMU: variables, units, start values")
    p.add_argument("fmu", help="FMU file, or a name in the FMU folder (Vehicle)")
    p.add_argument("--fmu-dir", help="FMU folder (default $SUPERCAV_FMU_DIR or build/fmus)")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("plot", help="plot a results CSV into PNG panels")
    p.add_argument("results", help="results CSV (FMPy format)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the CSV's folder)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("export-ssp", help="export a system as an SSP 1.0 archive")
    _system_options(p)
    p.add_argument("out", help="the .ssp file to write")
    p.add_argument("--ssv", action="store_true",
                   help="parameter values in .ssv files instead of inline")
    p.set_defaults(func=_cmd_export_ssp)

    p = sub.add_parser("validate", help="check FMUs against the FMI standard and the "
                                        "project's rules")
    p.add_argument("fmus", nargs="*", help="FMU files or names (default: all in the folder)")
    p.add_argument("--fmu-dir", help="FMU folder (default $SUPERCAV_FMU_DIR or build/fmus)")
    p.add_argument("--strict", action="store_true",
                   help="count warnings as problems too (default: errors only)")
    p.add_argument("--json", action="store_true",
                   help="print the results as JSON (for CI) instead of the table")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("sweep", help="parameter sweeps of a model (cavity: paper Fig. 10)")
    p.add_argument("model", choices=("cavity",), help="the model to sweep")
    p.add_argument("--out", default="results/sweep", metavar="DIR", help="output folder")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("train-dqn", help="train the DQN ventilation controller (needs the "
                                         "train extra: torch, gymnasium)", add_help=False)
    p.add_argument("train_args", nargs=argparse.REMAINDER,
                   help="options of the training script (see `supercav train-dqn --help`)")
    p.set_defaults(func=_cmd_train_dqn)

    p = sub.add_parser("eval-ventilation",
                       help="the DQN policy and the PI rival on a held-out set of scenarios")
    p.add_argument("--policy", help="policy .npz (default: the shipped one)")
    p.add_argument("--episodes", type=int, help="held-out scenarios (default 100)")
    p.add_argument("--seed", type=int, help="seed of the held-out set (default 20000, which "
                                            "training never uses)")
    p.add_argument("--duration", type=float, help="s per scenario (default 5)")
    p.add_argument("--cavity-dt", type=float,
                   help="internal step of the cavity model, s (default 5e-4)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")
    p.set_defaults(func=_cmd_eval_ventilation)

    p = sub.add_parser("report", help="regenerate every figure and number of the paper's "
                                      "Section 5 into a report")
    p.add_argument("--out", default="report", metavar="DIR", help="output folder")
    p.add_argument("--fmu-dir", help="FMU folder (default $SUPERCAV_FMU_DIR or build/fmus)")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs, for a smoke test (numbers are not the paper's)")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("trim", help="steady level flight or a steady level turn of the "
                                    "vehicle in its steady cavity: pitch, rudders, thrust, "
                                    "planing")
    _flight_options(p)
    p.add_argument("--schedule", metavar="FILE.json",
                   help="instead: solve the trim over the default grid of speeds and cavity "
                        "lengths (the depth loop's feed-forward table) and write it here")
    p.set_defaults(func=_cmd_trim)

    p = sub.add_parser("linearize", help="state-space model (A, B, C, D) about a trim, with "
                                         "its eigenvalues and modes")
    _flight_options(p)
    p.add_argument("--cavity", choices=("quasi-steady", "frozen"), default="quasi-steady",
                   help="how the cavity responds to the perturbed motion (default "
                        "quasi-steady: the steady cavity of the perturbed pose)")
    p.add_argument("--out", metavar="FILE.npz", help="write the matrices and labels here")
    p.set_defaults(func=_cmd_linearize)

    p = sub.add_parser("ensemble", help="run many cases of a system on Dask: Monte Carlo "
                       "robustness studies and design grids (docs/ensembles.md)")
    p.add_argument("spec", help="ensemble spec (TOML) or built-in study (robustness, "
                   "pitch-controllers)")
    p.add_argument("--cases", type=int, metavar="N", help="number of cases (default: the "
                   "spec's)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes of the local cluster, one thread each (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running dask scheduler "
                   "(tcp://host:8786) instead of a local cluster")
    p.add_argument("--seed", type=int, metavar="S", help="seed (default: the spec's)")
    p.add_argument("--out", metavar="DIR", help="output folder (default "
                   "results/ensemble-NAME)")
    p.add_argument("--resume", action="store_true", help="carry on in an existing output "
                   "folder: the finished cases of its cases.csv are not run again")
    p.add_argument("--keep-runs", action="store_true", help="also write each case's "
                   "results.csv under runs/")
    p.add_argument("--fmu-dir", help="folder of the FMUs (default $SUPERCAV_FMU_DIR or "
                   "build/fmus; the catalog FMUs are built there when missing)")
    p.add_argument("--shared-fmus", action="store_true", help="the workers read the FMUs "
                   "from --fmu-dir, a path they all see, instead of receiving them as bytes")
    p.add_argument("--no-build", action="store_true", help="do not build missing FMUs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_ensemble)

    p = sub.add_parser("bench", help="run the benchmarks and print their table")
    p.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument("--repeat", type=int, metavar="N", help="runs of each timed measurement "
                   "of the loop, the fastest reported (default 3, 1 with --quick)")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train-dqn"]:  # every option belongs to the training script
        argv = ["train-dqn", "--", *argv[1:]]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("supercav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # output piped into `head` and the reader left: nothing went wrong here
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (KeyError, ValueError, FileNotFoundError, RuntimeError, OSError) as err:
        # SystemFileError (a ValueError) lists every problem of the file on one line
        if hasattr(err, "one_line"):
            message: Any = err.one_line()
        else:
            message = err.args[0] if isinstance(err, KeyError) and err.args else err
        # a problem's own detail lines (the table of a role check) keep their layout
        first, *detail = str(message).split("\n")
        text = " ".join(first.split()) + "".join("\n" + line.rstrip() for line in detail)
        print(f"supercav {args.command}: {text}", file=sys.stderr)
        return 1


def entry() -> None:
    """Console entry point: `main()`, and a normal exit with its code (the interpreter's
    finalisation and every exit handler run; the FMUs' binary makes that safe, see
    docs/compliance.md, "An abort at exit")."""
    sys.exit(main())

