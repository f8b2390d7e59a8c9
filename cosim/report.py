"""`supercav report`: rerun the paper's Section 5 and write DIR/index.md and DIR/index.html.

Stages: the cavity sweep (Fig. 10); every built-in scenario once, plus the variants where a
corrected formula choice or a design of ours changes a result (planing law for the
uncontrolled run, the depth loop's trim and rate feed-forwards and the propulsion against
the paper's literal loop, the law of the cavity axis drift, the leakage reference area
and a PI rival under Eq. 59); the DQN
test episodes with the shipped policy (Fig. 12); then the findings (numbers in
cosim.report_findings), the extra figures (cosim.report_figures) and the two index files.

    DIR/index.md, DIR/index.html   the table of findings, the runs, the figures
    DIR/findings.json              the same findings, for scripts
    DIR/runs/NAME/                 results.csv, metrics.json and the PNG panels of each run
    DIR/figures/                   the paper's figures that overlay runs
    DIR/sweep/, DIR/dqn/           the sweep CSV, the DQN test rewards

A run that an FMU stops is kept with its status (its findings say so); a run that cannot be
made (a missing FMU, gymnasium not installed) gives "n.a." findings with the reason. Nothing
here raises for a failed run. `quick=True` shortens everything for a smoke test; the report
then says at the top that its numbers are not comparable.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import html
import json
import os
import platform
import re
import sys
import time
import zipfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from . import report_figures as figs
from .files import atomic_write, atomic_write_text
from .report_findings import (
    BODY_LENGTH,
    CAVITY_LENGTH_REF,
    CLAIMS,
    MISS,
    NA,
    SHRINK_FACTOR,
    Finding,
    adrc_sine_findings,
    cavity_hold_findings,
    cavity_settling_finding,
    depth_findings,
    divergence_finding,
    dqn_test_findings,
    dqn_training_finding,
    eq59_finding,
    format_value,
    planing_findings,
    shrink_finding,
    summary,
    sweep_findings,
    unavailable,
)
from .results import Result

POLICY_FILE = Path(__file__).resolve().parents[1] / "fmus/controllers/data/dqn_policy.npz"
DQN_TEST_SEED = 10_000      # cosim.rl.train_dqn's --test-seed: the scenarios of its test
DQN_TEST_EPISODES = 20      # the paper's
QUICK_DQN_EPISODES = 3
QUICK_STOP_S = 0.5
QUICK_SWEEP = {"depths": (0.0, 10.0, 20.0), "speeds": (55.0, 85.0)}
LEAKAGE_LABEL = {"cavity": "leakage S_c (default)", "cavitator": "leakage pi Rn^2 (paper text)"}


# --------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class RunSpec:
    """One simulate() call: a built-in scenario with overrides, swaps, extra records."""

    name: str                                   # folder under runs/, and the run's name
    scenario: str
    variant: str = ""                           # what differs from the scenario as shipped
    overrides: dict[str, Any] = field(default_factory=dict)
    swaps: dict[str, str] = field(default_factory=dict)
    extra_record: tuple[str, ...] = ()


def _eq59_pi_flow(leakage_area: str) -> float:
    """Initial integral of the PI rival: the flow that holds 1.8 m at the t = 0 conditions
    of Eq. 59, as the DQN's start (cosim.rl.eq59 does the same for its PI baseline)."""
    from cosim.rl.eq59 import steady_flow_at_start
    from fmus.cavity.model import CavityParams

    return steady_flow_at_start(params=CavityParams(leakage_area=leakage_area))


def run_specs() -> list[RunSpec]:
    """Every built-in scenario once, then the variants (see the module docstring)."""
    pi = {"ventilation": "VentilationPI.fmu"}
    specs = [
        RunSpec("uncontrolled", "uncontrolled", "planing law paryshev (default)"),
        RunSpec("uncontrolled--logvinovich", "uncontrolled", "planing law logvinovich",
                overrides={"vehicle.planing_law": "logvinovich"}),
        RunSpec("pitch-adrc-sine", "pitch-adrc-sine",
                extra_record=("pitch.eso.z2", "pitch.td.v2")),
        RunSpec("depth-adrc-constant-cavity", "depth-adrc-constant-cavity"),
        RunSpec("depth-fixed-ventilation", "depth-fixed-ventilation"),
        RunSpec("depth-dqn-adrc", "depth-dqn-adrc",
                "trim and rate feed-forward, speed hold (default)"),
        RunSpec("depth-dqn-adrc--no-trim", "depth-dqn-adrc",
                "no trim feed-forward (rate feed-forward and speed hold kept)",
                overrides={"depth.trim_feedforward": False}),
        RunSpec("depth-dqn-adrc--paper", "depth-dqn-adrc",
                "paper's literal loop: Eq. 37 alone, thrust cancels the cavitator drag",
                overrides={"depth.trim_feedforward": False, "depth.rate_feedforward": False,
                           "vehicle.thrust_mode": "cancel_drag"}),
        RunSpec("depth-dqn-adrc--drift-side", "depth-dqn-adrc",
                "cavity axis drift from the rotated body side force (the earlier law)",
                overrides={"cavity.drift_force": "side"}),
        RunSpec("depth-dqn-pid", "depth-dqn-pid", "PID pitch (Eq. 60)"),
        RunSpec("cavity-hold-dqn", "cavity-hold-dqn",
                "beyond the paper: natural-cavity start at 5 m"),
        RunSpec("turn-dive-adrc", "turn-dive-adrc", "beyond the paper: ADRC pitch and heading"),
        RunSpec("turn-dive-pid", "turn-dive-pid", "beyond the paper: PID pitch and heading"),
    ]
    for area in ("cavity", "cavitator"):
        tag = "" if area == "cavity" else "--leakage-cavitator"
        over = {} if area == "cavity" else {"cavity.leakage_area": area}
        specs.append(RunSpec(f"dqn-eq59{tag}", "dqn-eq59", f"DQN, {LEAKAGE_LABEL[area]}",
                             overrides=dict(over)))
        specs.append(RunSpec(f"eq59-pi{tag}", "dqn-eq59", f"PI rival, {LEAKAGE_LABEL[area]}",
                             overrides={**over,
                                        "ventilation.flow_initial": _eq59_pi_flow(area)},
                             swaps=dict(pi)))
    return specs


@dataclass
class RunOutcome:
    spec: RunSpec
    result: Result | None        # None: the run could not be made
    error: str = ""              # why not
    wall_time: float = 0.0
    folder: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return self.result.status if self.result is not None else "not run"


def _scenario_dict(spec: RunSpec) -> dict[str, Any]:
    """The scenario file as a dict, renamed, with the extra variables to record."""
    from .scenarios import scenario_path
    from .system import read_toml

    path = scenario_path(spec.scenario)
    if path is None:
        raise ValueError(f"no built-in scenario {spec.scenario!r}")
    raw = read_toml(path)
    raw["name"] = spec.name
    if spec.extra_record:
        record = dict(raw.get("record", {}))
        record["variables"] = [*record.get("variables", []),
                               *(v for v in spec.extra_record
                                 if v not in record.get("variables", []))]
        raw["record"] = record
    return raw


def _load_error(err: Exception) -> str:
    missing = getattr(err, "missing_fmus", None)
    if missing:
        names = ", ".join(sorted({p.name for p in missing}))
        return f"not run: {names} not found (build with `supercav build`)"
    text = err.one_line() if hasattr(err, "one_line") else str(err)
    return "not run: " + " ".join(text.split())


def run_one(spec: RunSpec, fmu_dir: Path, runs_dir: Path, stop_time: float | None
            ) -> RunOutcome:
    """Load, simulate once, write the run's files; never raises for a failed run."""
    from .master import simulate
    from .system import load_system

    start = time.perf_counter()
    try:
        system = load_system(_scenario_dict(spec), fmu_dir=fmu_dir,
                             overrides=spec.overrides or None, swaps=spec.swaps or None,
                             stop_time=stop_time)
    except (ValueError, OSError, KeyError) as err:
        return RunOutcome(spec, None, _load_error(err), time.perf_counter() - start)
    try:
        result = simulate(system, progress=None)
    except Exception as err:  # the master should not raise; a report must not die if it does
        return RunOutcome(spec, None, f"not run: simulate raised {err!r}",
                          time.perf_counter() - start)
    folder = runs_dir / spec.name
    result.write_outputs(folder, plot=True)
    return RunOutcome(spec, result, "", time.perf_counter() - start, folder,
                      list(system.notes))


# ----------------------------------------------------------------------------- progress
class Progress:
    """One line per stage on stderr: '[ 3/16] depth-dqn-adrc ... ok  21.1 s  (1:23)'."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total, self.done = total, 0
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    @contextmanager
    def stage(self, label: str) -> Iterator[dict[str, str]]:
        """Print the stage's start and end; the body may set box['status']."""
        self.done += 1
        width = len(str(self.total))
        print(f"[{self.done:{width}d}/{self.total}] {label} ...", file=self.stream,
              flush=True)
        box = {"status": "done"}
        t0 = time.perf_counter()
        try:
            yield box
        finally:
            minutes, seconds = divmod(int(self.elapsed()), 60)
            print(f"[{self.done:{width}d}/{self.total}] {label}: {box['status']} in "
                  f"{time.perf_counter() - t0:.1f} s (elapsed {minutes}:{seconds:02d})",
                  file=self.stream, flush=True)


# --------------------------------------------------------------------------- the sweep
def run_cavity_sweep(out: Path, quick: bool) -> tuple[list[dict[str, Any]], Path]:
    """The Fig. 10 sweep (fmus.cavity.sweep), its CSV written atomically; (rows, csv)."""
    from fmus.cavity.sweep import COLUMNS, sweep_rows

    rows = sweep_rows(**(QUICK_SWEEP if quick else {}))

    def write(handle: Any) -> None:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                             for k, v in row.items()})

    return rows, atomic_write(out / "cavity_sweep.csv", write)


# ------------------------------------------------------------------ the cavity settling
SETTLING_T_MAX = 60.0       # s: the pi Rn^2 law needs about 42 s (docs/cavity.md)


def cavity_settling_time(leakage_area: str, t_max: float, depth: float = 5.0,
                         speed: float = 70.0, band: float = 0.1
                         ) -> tuple[float | None, float]:
    """(time, flow): a natural cavity at `depth`, `speed` given the steady flow that holds
    1.8 m, in the cavity model at dt = 1e-3 s (as the sweep); the time after which the
    length stays within +-band of 1.8 m, None if not within t_max."""
    from fmus.cavity.model import (
        CavityInputs,
        CavityModel,
        CavityParams,
        steady_ventilation_for_length,
    )

    params = CavityParams(dt=1e-3, leakage_area=leakage_area)
    flow = steady_ventilation_for_length(CAVITY_LENGTH_REF, depth, speed, params)
    model = CavityModel(params)
    inputs = CavityInputs(cavitator_position=np.array([0.0, -depth, 0.0]),
                          cavitator_velocity=np.array([speed, 0.0, 0.0]),
                          ventilation_mass_flow=0.0)
    model.initialize(inputs)  # steady natural cavity
    inputs.ventilation_mass_flow = flow
    last_outside, chunk = 0.0, 0.05
    while model.time < t_max - 1e-9:
        inputs.cavitator_position = np.array([speed * model.time, -depth, 0.0])
        model.advance(chunk, inputs)
        if abs(model.length - CAVITY_LENGTH_REF) > band * CAVITY_LENGTH_REF:
            last_outside = model.time
    # outside the band at the end of the window: not settled within it
    return (None if last_outside >= model.time - 1e-9 else last_outside), flow


def run_cavity_settling(quick: bool) -> list[Finding]:
    t_max = 5.0 if quick else SETTLING_T_MAX
    out = []
    for area in ("cavity", "cavitator"):
        when, flow = cavity_settling_time(area, t_max)
        out.append(cavity_settling_finding(when, t_max=t_max, flow=flow,
                                           variant=LEAKAGE_LABEL[area]))
    return out


# ------------------------------------------------------------------------------ the DQN
@dataclass
class DqnData:
    """The shipped policy's training curve and our greedy test of it."""

    policy: Path
    train_rewards: list[float] | None = None
    train_source: str = ""
    episodes: int | None = None
    test_rewards: list[float] | None = None
    test_error: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)


def training_curve(policy_path: Path) -> tuple[list[float] | None, str, dict[str, Any]]:
    """Training rewards: a training_curve.csv beside the policy, else the npz metadata."""
    csv_path = policy_path.with_name("training_curve.csv")
    metadata: dict[str, Any] = {}
    try:
        with np.load(policy_path, allow_pickle=False) as data:
            if "metadata" in data.files:
                metadata = json.loads(str(data["metadata"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        metadata = {}
    if csv_path.is_file():
        with csv_path.open(newline="") as handle:
            rewards = [float(row["reward"]) for row in csv.DictReader(handle)]
        return rewards, csv_path.name, metadata
    if metadata.get("train_rewards"):
        return [float(x) for x in metadata["train_rewards"]], "policy metadata", metadata
    return None, "", metadata


def dqn_test(policy_path: Path, episodes: int, seed: int = DQN_TEST_SEED) -> list[float]:
    """Greedy episodes of the numpy policy in the training environment (no torch): the
    first reset seeded, the rest following, as cosim.rl.train_dqn's test."""
    from cosim.rl.cavity_env import CavityLengthEnv, EnvConfig
    from fmus.controllers.dqn_policy import DqnPolicy

    policy = DqnPolicy.load(policy_path)
    env = CavityLengthEnv(EnvConfig(decision_interval=policy.decision_interval,
                                    length_ref=policy.length_ref))
    rewards = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed if k == 0 else None)
        total, done = 0.0, False
        while not done:
            action = int(np.argmax(policy.q_values(obs.astype(np.float64))))
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        rewards.append(total)
    return rewards


def run_dqn(out: Path, quick: bool, policy_path: Path = POLICY_FILE) -> DqnData:
    data = DqnData(policy_path)
    if not policy_path.is_file():
        data.test_error = f"no policy file {policy_path}"
        return data
    data.train_rewards, data.train_source, data.metadata = training_curve(policy_path)
    data.episodes = data.metadata.get("episodes")
    episodes = QUICK_DQN_EPISODES if quick else DQN_TEST_EPISODES
    try:
        data.test_rewards = dqn_test(policy_path, episodes)
    except ImportError as err:
        data.test_error = f"not run: {err} (the DQN environment needs gymnasium)"
        return data
    except Exception as err:  # a broken policy file is a finding, not a crash
        data.test_error = f"not run: {err}"
        return data
    rows = "episode,reward\n" + "".join(f"{k + 1},{r:.6g}\n"
                                        for k, r in enumerate(data.test_rewards))
    atomic_write_text(out / "test_rewards.csv", rows)
    return data


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:12]


def fmu_policy_note(fmu_dir: Path, policy_path: Path) -> str:
    """Whether the VentilationDQN FMU carries the shipped policy (it is copied at build)."""
    fmu = fmu_dir / "VentilationDQN.fmu"
    if not fmu.is_file() or not policy_path.is_file():
        return ""
    try:
        with zipfile.ZipFile(fmu) as archive:
            inside = next((archive.read(n) for n in archive.namelist()
                           if n.endswith("/dqn_policy.npz")), None)
    except (OSError, zipfile.BadZipFile):
        return "VentilationDQN.fmu is not readable"
    if inside is None:
        return "VentilationDQN.fmu holds no dqn_policy.npz"
    shipped = _sha256(policy_path.read_bytes())
    if _sha256(inside) != shipped:
        return (f"VentilationDQN.fmu holds a different policy ({_sha256(inside)}) than "
                f"{policy_path.name} ({shipped}): rebuild it with `supercav build`")
    return f"VentilationDQN.fmu holds the shipped policy (sha256 {shipped})"


# ----------------------------------------------------------------------------- findings
def _na_for(keys: Sequence[str], outcome: RunOutcome, variant: str = "") -> list[Finding]:
    return [unavailable(CLAIMS[k], outcome.error, run=outcome.spec.name, variant=variant)
            for k in keys]


def _with(outcome: RunOutcome, keys: Sequence[str],
          compute: Callable[[Result], list[Finding]], variant: str | None = None
          ) -> list[Finding]:
    """`compute(result)` for a run that was made, "n.a." findings for one that was not."""
    label = outcome.spec.variant if variant is None else variant
    if outcome.result is None:
        return _na_for(keys, outcome, label)
    return compute(outcome.result)


def collect_findings(outcomes: dict[str, RunOutcome], sweep: list[dict[str, Any]] | None,
                     sweep_error: str, dqn: DqnData,
                     settling: Sequence[Finding] = ()) -> list[Finding]:
    """Every row of the table, in the order of the paper's figures."""
    out: list[Finding] = []
    if sweep is None:
        out += [unavailable(CLAIMS[k], sweep_error) for k in ("sweep.trend",
                                                               "sweep.savchenko_gap")]
    else:
        out += sweep_findings(sweep)
    for name in ("uncontrolled", "uncontrolled--logvinovich"):
        o = outcomes[name]
        out += _with(o, ["uncontrolled.diverges"], lambda r, o=o: [divergence_finding(
            r, run=o.spec.name, variant=o.spec.variant)])
    out.append(dqn_training_finding(dqn.train_rewards, episodes=dqn.episodes,
                                    source=dqn.train_source))
    note = f"seed {DQN_TEST_SEED}, shipped policy"
    shipped = dqn.metadata.get("test_rewards")
    if dqn.test_rewards and isinstance(shipped, list) and len(shipped) == len(dqn.test_rewards):
        same = np.allclose(shipped, dqn.test_rewards, atol=1e-3)
        note += ("; the same as the training script's test" if same
                 else "; differs from the training script's test (another seed or policy)")
    if isinstance(dqn.metadata.get("eval_mean"), (int, float)):
        note += (f"; the training script's {dqn.metadata.get('eval_episodes', '?')}-episode "
                 f"evaluation: mean {dqn.metadata['eval_mean']:.1f}")
    out += dqn_test_findings(dqn.test_rewards, reason=dqn.test_error, note=note)
    for name in ("dqn-eq59", "dqn-eq59--leakage-cavitator", "eq59-pi",
                 "eq59-pi--leakage-cavitator"):
        o = outcomes[name]
        found = _with(o, ["eq59.max_dev"], lambda r, o=o: [eq59_finding(
            r, run=o.spec.name, variant=o.spec.variant)])
        if name.startswith("eq59-pi"):  # the project's rival, not a claim of the paper
            found = [replace(f, verdict=NA, note=f"baseline, not judged; {f.note}".strip("; "))
                     for f in found]
        out += found
    out += settling
    o = outcomes["pitch-adrc-sine"]
    out += _with(o, ["adrc_sine.eso_error", "adrc_sine.tracking"],
                 lambda r, o=o: adrc_sine_findings(r, run=o.spec.name))
    o = outcomes["depth-adrc-constant-cavity"]
    out += _with(o, ["depth15.overshoot"], lambda r, o=o: depth_findings(
        r, run=o.spec.name, keys=("depth15.overshoot",)))
    o = outcomes["depth-fixed-ventilation"]
    out += _with(o, ["fixed.shrink_time"], lambda r, o=o: [shrink_finding(r, run=o.spec.name)])
    for name in ("depth-dqn-adrc", "depth-dqn-pid"):
        o = outcomes[name]
        out += _with(o, ["cavity.max_dev", "cavity.steady_error"],
                     lambda r, o=o: cavity_hold_findings(r, run=o.spec.name,
                                                         variant=o.spec.variant))
    depth_keys = ["depth.rise_time", "depth.settling_time", "depth.overshoot",
                  "depth.steady_error"]
    for name in ("depth-dqn-adrc", "depth-dqn-adrc--no-trim", "depth-dqn-adrc--paper",
                 "depth-dqn-adrc--drift-side"):
        o = outcomes[name]
        out += _with(o, depth_keys, lambda r, o=o: depth_findings(
            r, run=o.spec.name, variant=o.spec.variant))
    adrc, pid = outcomes["depth-dqn-adrc"], outcomes["depth-dqn-pid"]
    if adrc.result is None or pid.result is None:
        missing = adrc if adrc.result is None else pid
        out += _na_for(["planing.reduction"], missing)
    else:
        out += planing_findings(adrc.result, pid.result,
                                run="depth-dqn-adrc vs depth-dqn-pid")
    return out


# ------------------------------------------------------------------------------ figures
@dataclass(frozen=True)
class FigureEntry:
    """A figure of the report: the paper's number, a caption, PNGs relative to DIR."""

    figure: str
    caption: str
    images: tuple[str, ...]


def _rel(path: Path | None, root: Path) -> str | None:
    return None if path is None else path.relative_to(root).as_posix()


def _run_pngs(outcome: RunOutcome, root: Path, names: Sequence[str]) -> list[str]:
    if outcome.folder is None:
        return []
    return [p.relative_to(root).as_posix() for n in names
            if (p := outcome.folder / n).is_file()]


def _results(outcomes: dict[str, RunOutcome], labels: dict[str, str]) -> dict[str, Result]:
    """{label: Result} of the runs that have samples."""
    return {label: outcomes[name].result for name, label in labels.items()
            if outcomes[name].result is not None and len(outcomes[name].result.time)}


def draw_figures(root: Path, outcomes: dict[str, RunOutcome], sweep_csv: Path | None,
                 dqn: DqnData) -> list[FigureEntry]:
    """The extra figures into DIR/figures, and the list of every figure of the report."""
    fig_dir = root / "figures"
    entries: list[FigureEntry] = []

    def add(figure: str, caption: str, images: Sequence[str | None]) -> None:
        kept = tuple(i for i in images if i)
        entries.append(FigureEntry(figure, caption if kept else caption + " (not drawn: "
                                   "the runs it needs were not made)", kept))

    png = None
    if sweep_csv is not None:
        png = figs.fig10_sweep(sweep_csv, fig_dir / "fig10_cavity_sweep.png")
    add("Fig. 10", "Steady cavity length against depth at 70 m/s (a) and against speed at "
        "5 m (b): slice model (natural and ventilated at 12.5 g/s) and Savchenko's "
        "correlation at the same cavitation number.", [_rel(png, root)])

    series = _results(outcomes, {"uncontrolled": "Paryshev planing",
                                 "uncontrolled--logvinovich": "Logvinovich planing"})
    png = figs.fig11_uncontrolled(fig_dir / "fig11_uncontrolled.png", series,
                                  BODY_LENGTH) if series else None
    add("Fig. 11", "Uncontrolled motion: attitude, pitch rate, angle of attack, cavity length, "
        "planing force and moment, for both planing laws.", [_rel(png, root)])

    train = test = None
    if dqn.train_rewards:
        train = figs.fig12_training(fig_dir / "fig12a_training.png", dqn.train_rewards)
    if dqn.test_rewards:
        test = figs.fig12_test(fig_dir / "fig12b_test.png", dqn.test_rewards)
    add("Fig. 12", f"DQN training reward per episode ({dqn.train_source or 'none'}) and the "
        "greedy test episodes of the shipped policy.", [_rel(train, root), _rel(test, root)])

    series = _results(outcomes, {"dqn-eq59": "DQN, S_c",
                                 "dqn-eq59--leakage-cavitator": "DQN, pi Rn^2",
                                 "eq59-pi": "PI, S_c",
                                 "eq59-pi--leakage-cavitator": "PI, pi Rn^2"})
    png = figs.fig13_eq59(fig_dir / "fig13_eq59.png", series,
                          CAVITY_LENGTH_REF) if series else None
    add("Fig. 13", "Cavity length under Eq. 59 (speed and pressure varying as 3 rad/s "
        "sines) with the DQN and the PI rival, for both leakage reference areas.",
        [_rel(png, root)])

    o = outcomes["pitch-adrc-sine"]
    png = figs.fig14_adrc_sine(fig_dir / "fig14_adrc_sine.png", o.result) if (
        o.result is not None and len(o.result.time)) else None
    add("Fig. 14", "ADRC pitch tracking of a 0.02 rad, 1 Hz sine: pitch angle, command, TD "
        "output and ESO estimates z1, z2, the total disturbance z3, the rudder.",
        [_rel(png, root)])

    add("Fig. 15", "Depth step 0 -> 5 m with ADRC pitch, cavity held at 1.8 m by the PI "
        "ventilation (the paper's constant cavity): depth, attitude and rudder, planing "
        "force and moment (the run's own panels).",
        _run_pngs(outcomes["depth-adrc-constant-cavity"], root,
                  ("depth.png", "attitude.png", "planing.png", "cavity.png")))

    o = outcomes["depth-fixed-ventilation"]
    png = figs.fig16_fixed_ventilation(
        fig_dir / "fig16_fixed_ventilation.png", o.result, BODY_LENGTH,
        SHRINK_FACTOR * BODY_LENGTH) if o.result is not None and len(o.result.time) else None
    add("Fig. 16", "Depth step with the ventilation fixed at 0.5 g/s: cavity length against "
        "the body length, depth, planing force, mass flow.", [_rel(png, root)])

    series = _results(outcomes, {"depth-dqn-adrc": "DQN + ADRC",
                                 "depth-dqn-pid": "DQN + PID",
                                 "depth-dqn-adrc--paper": "DQN + ADRC, paper's literal loop"})
    png = figs.fig17_depth(fig_dir / "fig17_depth_control.png", series,
                           CAVITY_LENGTH_REF) if series else None
    add("Fig. 17", "Depth step 0 -> 5 m with DQN ventilation: cavity length (a), mass flow "
        "(b), depth (c), planing force (d), pitch, planing moment; ADRC, PID, and ADRC "
        "with the paper's literal depth loop and no propulsion model.",
        [_rel(png, root), *_run_pngs(outcomes["depth-dqn-adrc"], root,
                                     ("depth.png", "cavity.png", "planing.png"))])

    series = _results(outcomes, {"turn-dive-adrc": "ADRC", "turn-dive-pid": "PID"})
    png = figs.turn_dive(fig_dir / "turn_dive.png", series) if series else None
    add("Beyond the paper: turn", "Dive 0 -> 5 m and a 20 deg turn to port from 3 s, ADRC "
        "against PID in pitch and heading: heading, depth, vertical rudder, roll, planing "
        "force, cavity length; the ADRC run's 3-D path.",
        [_rel(png, root), *_run_pngs(outcomes["turn-dive-adrc"], root, ("trajectory.png",))])
    return entries


# ----------------------------------------------------------------------------- markdown
def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def findings_table(findings: Sequence[Finding]) -> list[str]:
    lines = ["| # | figure | quantity | variant | paper | ours | criterion | verdict | note |",
             "|---|---|---|---|---|---|---|---|---|"]
    for i, f in enumerate(findings, 1):
        verdict = f"**{f.verdict}**" if f.verdict == "miss" else f.verdict
        lines.append("| " + " | ".join(_cell(x) for x in (
            i, f.figure, f.quantity, f.variant, f.paper, f.value_text, f.criterion, verdict,
            f.note)) + " |")
    return lines


BEYOND_METRICS = (
    ("cavity_settling_time_s", "cavity settling", "s"),
    ("cavity_length_max_dev_m", "cavity max dev after settling", "m"),
    ("depth_settling_time_s", "depth settling", "s"),
    ("depth_overshoot_m", "depth overshoot", "m"),
    ("depth_steady_state_error_m", "depth steady error", "m"),
    ("heading_settling_time_s", "heading settling", "s"),
    ("heading_overshoot_deg", "heading overshoot", "deg"),
    ("heading_steady_state_error_deg", "heading steady error", "deg"),
    ("roll_max_abs_deg", "roll, largest", "deg"),
    ("planing_force_peak_N", "peak planing force", "N"),
)


def beyond_table(outcomes: Sequence[RunOutcome]) -> list[str]:
    """The metrics of the runs beyond the paper, one column per run."""
    metrics = {o.spec.name: o.result.metrics() for o in outcomes if o.result is not None}
    rows = [(label, unit, key) for key, label, unit in BEYOND_METRICS
            if any(key in m for m in metrics.values())]
    lines = ["| metric | " + " | ".join(metrics) + " |",
             "|---|" + "---|" * len(metrics)]
    for label, unit, key in rows:
        cells = [format_value(m.get(key), unit) if key in m else "" for m in metrics.values()]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def runs_table(outcomes: dict[str, RunOutcome], root: Path) -> list[str]:
    lines = ["| run | scenario | variant | status | simulated to | wall time | files |",
             "|---|---|---|---|---|---|---|"]
    for o in outcomes.values():
        r = o.result
        status = o.error if r is None else (r.status if r.ok else r.status_line())
        t_end = f"{float(r.time[-1]):.4g} s" if r is not None and len(r.time) else "-"
        files = f"[{o.spec.name}/]({_rel(o.folder, root)}/)" if o.folder else "-"
        lines.append("| " + " | ".join(_cell(x) for x in (
            o.spec.name, o.spec.scenario, o.spec.variant, status, t_end,
            f"{o.wall_time:.1f} s", files)) + " |")
    return lines


CRITERIA_TEXT = """\
The paper gives no tolerances; the criteria are ours and each is stated in its row:
"about X" for a time is within +-30 % of X; "about X" for an error is at most X + 30 % (a
smaller error passes); "no overshoot" is an overshoot below 2 % of the 5 m step; "about 30 %
below" is a reduction between 15 and 45 %; "within +-10 %" is the largest |L - 1.8 m| after
the first 0.5 s; "diverges" is a run ended by a vehicle or cavity failure (planing formula
invalid, cavity collapse) or a pitch amplitude that more than doubles from the middle to the
last third of the run; "about the body length by about 2.5 s" is the cavity first falling to
1.25 body lengths within 2.5 s +- 30 %; the rewards (training about 74, test mean near 70,
worst test episode 67) pass at no more than 10 % below the paper's, higher passing (like a
smaller error). A run that an FMU stops where the paper's run
does not is a miss. Rows marked n.a. are informative (no number in the paper, or the project's
baseline) or could not be computed (the note says why). Definitions of the step figures are
those of `cosim.metrics` (docs/master.md)."""


@dataclass
class ReportContext:
    out: Path
    fmu_dir: Path
    quick: bool
    started: datetime
    wall_time: float
    command: str
    dqn: DqnData
    policy_note: str = ""


def render_markdown(ctx: ReportContext, findings: Sequence[Finding],
                    outcomes: dict[str, RunOutcome], figures: Sequence[FigureEntry]) -> str:
    counts = summary(findings)
    lines = ["# Reproduction report: Section 5 of \"Heterogeneous Coupled Control of "
             "Ventilated Supercavitating Vehicles\"", ""]
    if ctx.quick:
        lines += ["> **quick run: not comparable.** Shortened runs, a reduced sweep and "
                  f"{QUICK_DQN_EPISODES} DQN test episodes, for a smoke test: the numbers "
                  "below are not the paper's comparison.", ""]
    meta = ctx.dqn.metadata
    policy = (f"`{ctx.dqn.policy.name}`, {meta.get('episodes', '?')} training episodes, "
              f"seed {meta.get('seed', '?')}" if meta else f"`{ctx.dqn.policy.name}`")
    lines += [
        f"Generated {ctx.started.strftime('%Y-%m-%d %H:%M UTC')} by `{ctx.command}` in "
        f"{ctx.wall_time:.0f} s on {os.cpu_count()} CPU core(s) ({platform.machine()}, "
        f"Python {platform.python_version()}); FMUs from `{ctx.fmu_dir}`; DQN policy "
        f"{policy}." + (f" {ctx.policy_note}." if ctx.policy_note else ""), "",
        f"**{counts['pass']} pass, {counts['miss']} miss, {counts['n.a.']} n.a.** "
        "An account of every miss is in docs/results.md.", "",
        "## Findings", "", *findings_table(findings), "", CRITERIA_TEXT, "",
        "## Runs", "", *runs_table(outcomes, ctx.out), "",
    ]
    beyond = [o for o in outcomes.values()
              if o.spec.variant.startswith("beyond the paper") and o.result is not None]
    if beyond:
        lines += ["## Beyond the paper", "",
                  "Runs the paper does not make, reported without a verdict.", "",
                  *beyond_table(beyond), ""]
    notes = [f"- {o.spec.name}: {n}" for o in outcomes.values() for n in o.notes]
    if notes:
        lines += ["Notes of the system loader:", "", *notes, ""]
    lines += ["## Figures", ""]
    explanations = miss_explanations()
    for entry in figures:
        lines += [f"### {entry.figure}", "", entry.caption, ""]
        lines += [f"![{entry.figure}: {Path(img).stem}]({img})" for img in entry.images]
        lines.append("")
        own = [f for f in findings if _same_figure(f.figure, entry.figure)]
        if own:
            lines += ["| quantity | variant | paper | ours | verdict | note |",
                      "|---|---|---|---|---|---|"]
            lines += ["| " + " | ".join(_cell(x) for x in (
                f.quantity, f.variant, f.paper, f.value_text,
                "**miss**" if f.verdict == MISS else f.verdict, f.note)) + " |" for f in own]
            lines.append("")
        if any(f.verdict == MISS for f in own):
            why = [text for figs, text in explanations if entry.figure in figs]
            lines += [f"> **Why it misses** (docs/results.md): {text}" for text in why]
            if why:
                lines.append("")
    return "\n".join(lines).rstrip() + "\n"


_FIGURE_NUMBER = re.compile(r"Fig\. (\d+)")
RESULTS_DOC = Path(__file__).resolve().parents[1] / "docs" / "results.md"


def _same_figure(finding_figure: str, entry_figure: str) -> bool:
    """"Fig. 17c" belongs to "Fig. 17", "Fig. 1" does not own "Fig. 17"."""
    a, b = _FIGURE_NUMBER.match(finding_figure), _FIGURE_NUMBER.match(entry_figure)
    return bool(a and b and a.group(1) == b.group(1))


def miss_explanations(path: Path = RESULTS_DOC) -> list[tuple[set[str], str]]:
    """(figures named in the heading, first paragraph) of each subsection of the results
    page's account of the misses, so that the report shows each beside its figure; empty
    where the page is not there (an installed package without the repository's docs)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return []
    out: list[tuple[set[str], str]] = []
    for block in re.split(r"^### ", text, flags=re.M)[1:]:
        heading, _, body = block.partition("\n")
        figures = {f"Fig. {n}" for n in _FIGURE_NUMBER.findall(heading)}
        paragraph = body.strip().split("\n\n")[0].split("\n## ")[0]
        if figures and paragraph:
            out.append((figures, " ".join(paragraph.split())))
    return out


# --------------------------------------------------------------------- markdown -> HTML
_INLINE = (
    (re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)"), r'<img alt="\1" src="\2">'),
    (re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)"), r'<a href="\2">\1</a>'),
    (re.compile(r"\*\*([^*]+)\*\*"), r"<strong>\1</strong>"),
)
_CODE = re.compile(r"`([^`]+)`")


def _inline(text: str) -> str:
    """Code spans, images, links and bold of one line of escaped text."""
    parts = _CODE.split(text)
    out = []
    for i, part in enumerate(parts):
        if i % 2:
            out.append(f"<code>{html.escape(part)}</code>")
            continue
        part = html.escape(part, quote=False)
        for pattern, repl in _INLINE:
            part = pattern.sub(repl, part)
        out.append(part)
    return "".join(out)


def _table_cells(line: str) -> list[str]:
    body = line.strip().strip("|")
    cells = re.split(r"(?<!\\)\|", body)
    return [c.strip().replace("\\|", "|") for c in cells]


_VERDICT_CLASS = {"pass": "pass", "<strong>miss</strong>": "miss", "n.a.": "na"}
_IMG_SRC = re.compile(r'<img alt="([^"]*)" src="([^"]+)">')
# Counts, once the page has loaded, the figures that decoded: the headless-browser check
# reads it from the DOM (body data-figures="loaded/total").
_LOAD_PROBE = ("<script>window.addEventListener('load',function(){var i=document.images,"
               "n=0;for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0)n++;}"
               "document.body.setAttribute('data-figures',n+'/'+i.length);});</script>")


def _embed_images(body: str, base: Path) -> str:
    """Images as data: URIs, so that the page is one self-contained file."""
    def embed(match: re.Match[str]) -> str:
        alt, src = match.group(1), match.group(2)
        path = base / src
        try:
            data = base64.b64encode(path.read_bytes()).decode("ascii")
        except OSError:
            return f'<p class="missing">figure {html.escape(src)} is missing</p>'
        return f'<img alt="{alt}" src="data:image/png;base64,{data}">'
    return _IMG_SRC.sub(embed, body)


def markdown_to_html(text: str, title: str = "report", base: Path | None = None) -> str:
    """The subset of Markdown that render_markdown writes: headings, paragraphs, pipe
    tables, images, links, bold, code spans, "- " lists and "> " quotes. With `base` (the
    folder the image paths are relative to) every image is embedded in the page. Verdict
    cells are coloured."""
    body: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
            i += 1
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(_table_cells(lines[i]))
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not all(
                set(c) <= set("-: ") for c in r)]
            body.append("<table>\n<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head)
                        + "</tr>")
            body += ["<tr>" + "".join(_td(_inline(c)) for c in r) + "</tr>" for r in rest]
            body.append("</table>")
        elif line.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            body.append("<ul>\n" + "\n".join(items) + "\n</ul>")
        else:
            quote = line.startswith("> ")
            para = []
            while i < len(lines) and lines[i].strip() and not lines[i].startswith(
                    ("#", "|", "- ")):
                para.append(lines[i][2:] if quote and lines[i].startswith("> ") else lines[i])
                i += 1
            tag = "blockquote" if quote else "p"
            body.append(f"<{tag}>{_inline(' '.join(para))}</{tag}>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;font-size:0.85em}"
             "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top}"
             "th{background:#eee}img{max-width:100%}"
             "td.pass{background:#d9f2d9}td.miss{background:#f8d0d0}td.na{color:#777}"
             "blockquote{background:#fff4e0;border-left:4px solid #e08000;padding:0.5em 1em}"
             ".missing{color:#c00}")
    page = "\n".join(body)
    if base is not None:
        page = _embed_images(page, base)
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{style}</style></head><body>\n"
            + page + "\n" + _LOAD_PROBE + "\n</body></html>\n")


def _td(content: str) -> str:
    cls = _VERDICT_CLASS.get(content.strip())
    return f'<td class="{cls}">{content}</td>' if cls else f"<td>{content}</td>"


# ------------------------------------------------------------------------------- report
def _stop_time(quick: bool) -> float | None:
    return QUICK_STOP_S if quick else None


def _finding_dict(f: Finding) -> dict[str, Any]:
    return {**asdict(f), "value_text": f.value_text}


def run_report(out: Path, fmu_dir: Path | None = None, quick: bool = False) -> Path:
    """Run everything, write DIR/index.md, DIR/index.html, DIR/findings.json; return the
    index.md path. See the module docstring."""
    from .system import default_fmu_dir

    out = Path(out)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir()
    started = datetime.now(timezone.utc)
    specs = run_specs()
    progress = Progress(total=len(specs) + 5)
    print(f"supercav report{' (quick)' if quick else ''}: {len(specs)} runs, FMUs from "
          f"{fmu_dir}, into {out}", file=sys.stderr, flush=True)

    sweep_rows: list[dict[str, Any]] | None = None
    sweep_csv: Path | None = None
    sweep_error = ""
    with progress.stage("cavity sweep (Fig. 10)") as box:
        try:
            sweep_rows, sweep_csv = run_cavity_sweep(out / "sweep", quick)
            box["status"] = f"{len(sweep_rows)} steady cavities"
        except Exception as err:  # a model failure is reported, not fatal
            sweep_error = f"not run: {err}"
            box["status"] = sweep_error

    outcomes: dict[str, RunOutcome] = {}
    for spec in specs:
        with progress.stage(f"run {spec.name}") as box:
            outcome = run_one(spec, fmu_dir, out / "runs", _stop_time(quick))
            outcomes[spec.name] = outcome
            box["status"] = outcome.error or outcome.status

    settling: list[Finding] = []
    with progress.stage("cavity settling under both leakage laws") as box:
        try:
            settling = run_cavity_settling(quick)
            box["status"] = ", ".join(f.value_text for f in settling)
        except Exception as err:  # a model failure is reported, not fatal
            settling = [unavailable(CLAIMS["cavity.settling"], f"not run: {err}")]
            box["status"] = f"not run: {err}"

    with progress.stage("DQN test episodes (Fig. 12)") as box:
        dqn = run_dqn(out / "dqn", quick)
        box["status"] = dqn.test_error or f"{len(dqn.test_rewards or [])} episodes"

    with progress.stage("findings and figures") as box:
        findings = collect_findings(outcomes, sweep_rows, sweep_error, dqn, settling)
        figures = draw_figures(out, outcomes, sweep_csv, dqn)
        counts = summary(findings)
        box["status"] = f"{counts['pass']} pass, {counts['miss']} miss, {counts['n.a.']} n.a."

    with progress.stage("index.md, index.html") as box:
        ctx = ReportContext(out=out, fmu_dir=fmu_dir, quick=quick, started=started,
                            wall_time=progress.elapsed(),
                            command=_command(out, fmu_dir, quick),
                            dqn=dqn, policy_note=fmu_policy_note(fmu_dir, dqn.policy))
        text = render_markdown(ctx, findings, outcomes, figures)
        index = atomic_write_text(out / "index.md", text)
        atomic_write_text(out / "index.html",
                          markdown_to_html(text, "supercav report", base=out))
        payload = {"quick": quick, "started": started.isoformat(),
                   "wall_time_s": ctx.wall_time, "summary": counts,
                   "findings": [_finding_dict(f) for f in findings],
                   "runs": {n: {"status": o.status, "error": o.error,
                                "wall_time_s": o.wall_time} for n, o in outcomes.items()}}
        atomic_write_text(out / "findings.json",
                          json.dumps(payload, indent=1, default=_json_default) + "\n")
        box["status"] = str(index)
    return index


def _command(out: Path, fmu_dir: Path, quick: bool) -> str:
    """The command line that makes this report."""
    from .system import default_fmu_dir

    parts = ["supercav report --out", str(out)]
    if fmu_dir.resolve() != default_fmu_dir().resolve():
        parts += ["--fmu-dir", str(fmu_dir)]
    return " ".join(parts + (["--quick"] if quick else []))


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


__all__ = ["run_report", "run_specs", "collect_findings", "markdown_to_html", "RunSpec",
           "RunOutcome", "Progress"]
