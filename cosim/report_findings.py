"""The numbers of the reproduction report: the paper's claims, our values, pass or miss.

Numerics only (no files, no plots): `cosim.report` runs the scenarios and draws the figures,
then calls the functions here on the Results. Every claim of the paper's Section 5 that a
number can check is a `Claim` in `CLAIMS`: what is measured, what the paper reports, and an
explicit pass criterion (`Criterion`, whose text goes into the table). A function turns
Results (or reward arrays, or sweep rows) into `Finding`s, one per claim and run.

Criteria (the paper gives no tolerances; these are ours, stated in the table):

- "about X" for a time: within +-30 % of X;
- "about X" for an error: at most X + 30 % (a smaller error than the paper's passes);
- "no overshoot": overshoot below 2 % of the step;
- "about 30 % below": a reduction between 15 and 45 %;
- "within +-10 %": the largest deviation after the start transient (0.5 s) at most 10 %;
- "diverges": the run ends early in a failure of the vehicle or the cavity (the planing
  formula leaves its validity, the cavity collapses) or the pitch amplitude grows: max
  |theta| over the last third of the run more than twice that over the middle third;
- "shrinks to about the body length by about 2.5 s": the cavity first falls to 1.25 body
  lengths at a time within 2.5 s +- 30 %;
- rewards "about 74" / "near 70" / "minimum 67": at least 10 % below the paper's value
  or higher (a reward is a performance figure, like the errors above).

A run that fails where the paper's run does not is a miss, whatever partial samples say; a
run that could not be made (a missing FMU, a missing package) gives "n.a." with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .metrics import (
    final_window,
    max_abs_deviation,
    mean_abs_error,
    peak_magnitude,
    step_metrics,
)
from .results import Result

PASS, MISS, NA = "pass", "miss", "n.a."

CAVITY_LENGTH_REF = 1.8     # m, the paper's reference length
BODY_LENGTH = 0.8           # m
DEPTH_STEP = 5.0            # m
CAVITY_TRANSIENT_S = 0.5    # s, as cosim.metrics' cavity metrics (METRIC_OPTIONS)
EQ59_WINDOW_START_S = 1.0   # s, as cosim.rl.eq59: after the first swing of the sinusoid
SHRINK_FACTOR = 1.25        # "about the body length": at most 1.25 body lengths


# ----------------------------------------------------------------------------- criteria
@dataclass(frozen=True)
class Criterion:
    """A pass test on one number, with the text the table shows."""

    text: str
    test: Callable[[float], bool]

    def verdict(self, value: float | None) -> str:
        if value is None or not math.isfinite(value):
            return MISS  # an undefined figure (never settles, never reached) is not the claim
        return PASS if self.test(value) else MISS


def _text(head: str, unit: str, why: str) -> str:
    return head + (f" {unit}" if unit else "") + (f" ({why})" if why else "")


def about(target: float, rel: float = 0.3, unit: str = "") -> Criterion:
    lo, hi = target * (1 - rel), target * (1 + rel)
    return Criterion(_text(f"{lo:.3g} .. {hi:.3g}", unit, f"+-{rel:.0%}"),
                     lambda v: lo <= v <= hi)


def at_most(limit: float, unit: str = "", why: str = "") -> Criterion:
    return Criterion(_text(f"<= {limit:.3g}", unit, why), lambda v: v <= limit)


def below(limit: float, unit: str = "", why: str = "") -> Criterion:
    return Criterion(_text(f"< {limit:.3g}", unit, why), lambda v: v < limit)


def between(lo: float, hi: float, unit: str = "") -> Criterion:
    return Criterion(_text(f"{lo:.3g} .. {hi:.3g}", unit, ""), lambda v: lo <= v <= hi)


def at_least(limit: float, unit: str = "", why: str = "") -> Criterion:
    return Criterion(_text(f">= {limit:.3g}", unit, why), lambda v: v >= limit)


TRUE = Criterion("yes", lambda v: v >= 0.5)       # booleans are passed as 1.0 / 0.0
NO_CRITERION = Criterion("none (the paper gives no number)", lambda v: True)


# ------------------------------------------------------------------------------- claims
@dataclass(frozen=True)
class Claim:
    """One reported result of the paper: where, what, the paper's words, our test."""

    key: str
    figure: str
    quantity: str
    paper: str
    unit: str
    criterion: Criterion
    judged: bool = True          # False: informative row, verdict "n.a."


def _claims() -> dict[str, Claim]:
    step_tol = 0.02 * DEPTH_STEP
    items = [
        Claim("sweep.trend", "Fig. 10", "cavity length falls with depth, rises with speed "
              "(natural and ventilated)", "consistent with Savchenko's correlation", "",
              TRUE),
        Claim("sweep.savchenko_gap", "Fig. 10", "largest gap of the slice model to "
              "Savchenko's length (natural cavity)", "consistent", "%", NO_CRITERION,
              judged=False),
        Claim("uncontrolled.diverges", "Fig. 11", "uncontrolled motion diverges",
              "diverges (planing-force oscillation grows)", "", TRUE),
        Claim("dqn.train_reward", "Fig. 12a", "DQN training reward, mean of the last 50 "
              "episodes", "about 74 of 100 after 1000 episodes", "",
              at_least(74.0 * 0.9, why="74 - 10 %; higher passes")),
        Claim("dqn.test_mean", "Fig. 12b",
              "DQN test reward, mean of the greedy test episodes",
              "about 70", "", at_least(70.0 * 0.9, why="70 - 10 %; higher passes")),
        Claim("dqn.test_min", "Fig. 12b", "DQN test reward, worst test episode",
              "67 (range 67-74)", "", at_least(67.0 * 0.9, why="67 - 10 %")),
        Claim("eq59.max_dev", "Fig. 13", f"Eq. 59: max |L - 1.8 m| for t >= "
              f"{EQ59_WINDOW_START_S:g} s", "< 0.1 m", "m", below(0.1, "m")),
        Claim("adrc_sine.eso_error", "Fig. 14", "ADRC sine: max |z1 - theta| (ESO "
              "estimate of the pitch angle)", "the ESO estimates theta, omega_z, f", "mrad",
              NO_CRITERION, judged=False),
        Claim("adrc_sine.tracking", "Fig. 14", "ADRC sine: RMS of theta - v1 (tracking of "
              "the smoothed command)", "satisfactory tracking", "mrad", NO_CRITERION,
              judged=False),
        Claim("depth15.overshoot", "Fig. 15", "depth overshoot, ADRC, cavity held by PI",
              "no noticeable overshoot", "m",
              below(step_tol, "m", "2 % of the 5 m step")),
        Claim("fixed.shrink_time", "Fig. 16", f"time the cavity first falls to "
              f"{SHRINK_FACTOR:g} x body length ({SHRINK_FACTOR * BODY_LENGTH:g} m), fixed "
              "ventilation", "about the body length by about 2.5 s", "s", about(2.5, 0.3, "s")),
        Claim("cavity.max_dev", "Fig. 17a", "max |L - 1.8 m| after the first 0.5 s",
              "within +-10 % (0.18 m)", "m", at_most(0.1 * CAVITY_LENGTH_REF, "m")),
        Claim("cavity.steady_error", "Fig. 17a", "cavity steady error, mean |L - 1.8 m| "
              "over the last 10 %", "about 0.1 m", "m",
              at_most(0.13, "m", "0.1 m + 30 %")),
        Claim("depth.rise_time", "Fig. 17c", "depth rise time 10-90 %", "about 3 s", "s",
              about(3.0, 0.3, "s")),
        Claim("depth.settling_time", "Fig. 17c", "depth settling time (2 % band)",
              "about 5 s", "s", about(5.0, 0.3, "s")),
        Claim("depth.overshoot", "Fig. 17c", "depth overshoot", "none", "m",
              below(step_tol, "m", "2 % of the 5 m step")),
        Claim("depth.steady_error", "Fig. 17c", "steady depth error, mean |e| over the last "
              "10 %", "about 0.05 m", "m", at_most(0.065, "m", "0.05 m + 30 %")),
        Claim("planing.reduction", "Fig. 17d", "peak planing force, ADRC below PID",
              "about 30 % lower", "%", between(15.0, 45.0, "%")),
        Claim("planing.peak", "Fig. 17d", "peak planing normal force", "(plotted only)",
              "N", NO_CRITERION, judged=False),
        Claim("cavity.settling", "Fig. 13, 17", "time for a natural cavity at 5 m, 70 m/s to "
              "settle within +-10 % of 1.8 m under the steady flow", "(not reported; the "
              "DQN's episodes last 5 s)", "s", NO_CRITERION, judged=False),
    ]
    return {c.key: c for c in items}


CLAIMS: dict[str, Claim] = _claims()


# ----------------------------------------------------------------------------- findings
@dataclass(frozen=True)
class Finding:
    """One row of the table: a claim checked on one run (or variant)."""

    key: str
    figure: str
    quantity: str
    paper: str
    value: float | None
    unit: str
    verdict: str
    criterion: str
    note: str = ""
    run: str = ""
    variant: str = ""
    boolean: bool = False        # a yes/no claim: value 1.0 is yes, 0.0 no

    @property
    def value_text(self) -> str:
        if self.boolean and self.value is not None:
            return "yes" if self.value >= 0.5 else "no"
        return format_value(self.value, self.unit)


def format_value(value: float | None, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if abs(value) >= 1000:
        text = f"{value:.0f}"
    elif abs(value) >= 100:
        text = f"{value:.1f}"
    else:
        text = f"{value:.3g}"
    return f"{text} {unit}".strip()


def judge(claim: Claim, value: float | None, *, note: str = "", run: str = "",
          variant: str = "") -> Finding:
    """The finding of `claim` for our `value`; informative claims get "n.a."."""
    value = None if value is None or not math.isfinite(float(value)) else float(value)
    verdict = claim.criterion.verdict(value) if claim.judged else NA
    return Finding(claim.key, claim.figure, claim.quantity, claim.paper, value, claim.unit,
                   verdict, claim.criterion.text, note, run, variant,
                   boolean=claim.criterion is TRUE)


def unavailable(claim: Claim, reason: str, *, run: str = "", variant: str = "") -> Finding:
    """A claim that could not be checked (run not made): "n.a." with the reason."""
    return Finding(claim.key, claim.figure, claim.quantity, claim.paper, None, claim.unit,
                   NA, claim.criterion.text, reason, run, variant,
                   boolean=claim.criterion is TRUE)


def run_problem(result: Result) -> str | None:
    """None for a complete run, else the status with the failing component's message."""
    if result.ok:
        return None
    line = result.message.strip().splitlines()[0] if result.message.strip() else ""
    where = f" in {result.failed_component}" if result.failed_component else ""
    return f"run {result.status}{where}" + (f": {line}" if line else "")


def failed(claim: Claim, result: Result, *, run: str = "", variant: str = "") -> Finding:
    """A run the paper completes stopped early: a miss, with the status as the note."""
    base = judge(claim, None, run=run, variant=variant)
    verdict = MISS if claim.judged else NA
    return replace(base, verdict=verdict, note=run_problem(result) or "")


def _role(result: Result, role: str) -> np.ndarray | None:
    name = result.roles.get(role)
    if isinstance(name, str) and name in result.values:
        return np.asarray(result.values[name], float)
    return None


def _roles(result: Result, role: str) -> list[np.ndarray] | None:
    names = result.roles.get(role)
    names = [names] if isinstance(names, str) else list(names or [])
    arrays = [np.asarray(result.values[n], float) for n in names if n in result.values]
    return arrays if arrays and len(arrays) == len(names) else None


def _reference(result: Result, role: str, default: float) -> np.ndarray | float:
    value = result.roles.get(role)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    found = _role(result, role)
    return default if found is None else found


def _need(result: Result, *roles: str) -> str | None:
    missing = [r for r in roles if _role(result, r) is None and _roles(result, r) is None]
    return f"not recorded: {', '.join(missing)}" if missing else None


# ------------------------------------------------------------------ finding functions
def cavity_hold_findings(result: Result, *, run: str = "", variant: str = "") -> list[Finding]:
    """Fig. 17a: the cavity length held within +-10 % of 1.8 m, steady error ~0.1 m."""
    claims = (CLAIMS["cavity.max_dev"], CLAIMS["cavity.steady_error"])
    if not result.ok:
        return [failed(c, result, run=run, variant=variant) for c in claims]
    missing = _need(result, "cavity_length")
    if missing:
        return [unavailable(c, missing, run=run, variant=variant) for c in claims]
    t, length = result.time, _role(result, "cavity_length")
    ref = _reference(result, "cavity_length_ref", CAVITY_LENGTH_REF)
    t_from = float(t[0]) + CAVITY_TRANSIENT_S
    max_dev = max_abs_deviation(t, length, ref, t_from)
    steady = mean_abs_error(t, length, ref, 0.1)
    mean_last = float(np.mean(length[final_window(t, 0.1)]))
    return [judge(claims[0], max_dev, run=run, variant=variant),
            judge(claims[1], steady, run=run, variant=variant,
                  note=f"mean length over the last 10 %: {mean_last:.3f} m")]


def eq59_finding(result: Result, *, run: str = "", variant: str = "",
                 window_start: float = EQ59_WINDOW_START_S) -> Finding:
    """Fig. 13 / Eq. 59: the largest |L - 1.8 m| after the first swing stays below 0.1 m."""
    claim = CLAIMS["eq59.max_dev"]
    if not result.ok:
        return failed(claim, result, run=run, variant=variant)
    missing = _need(result, "cavity_length")
    if missing:
        return unavailable(claim, missing, run=run, variant=variant)
    t, length = result.time, _role(result, "cavity_length")
    ref = _reference(result, "cavity_length_ref", CAVITY_LENGTH_REF)
    late = max_abs_deviation(t, length, ref, float(t[0]) + window_start)
    whole = max_abs_deviation(t, length, ref, float(t[0]))
    return judge(claim, late, run=run, variant=variant,
                 note=f"over the whole run: {whole:.3f} m")


def depth_findings(result: Result, *, run: str = "", variant: str = "",
                   keys: Sequence[str] = ("depth.rise_time", "depth.settling_time",
                                          "depth.overshoot", "depth.steady_error"),
                   ) -> list[Finding]:
    """Fig. 17c (or Fig. 15 with keys=("depth15.overshoot",)): the depth step figures."""
    claims = [CLAIMS[k] for k in keys]
    if not result.ok:
        return [failed(c, result, run=run, variant=variant) for c in claims]
    missing = _need(result, "depth", "depth_ref")
    if missing:
        return [unavailable(c, missing, run=run, variant=variant) for c in claims]
    m = step_metrics(result.time, _role(result, "depth"),
                     _reference(result, "depth_ref", DEPTH_STEP))
    by_key = {"rise_time": m.get("rise_time"), "settling_time": m.get("settling_time"),
              "overshoot": m.get("overshoot"), "steady_error": m.get("steady_state_error")}
    out = []
    for claim in claims:
        value = by_key[claim.key.split(".", 1)[1]]
        note = "never settles within the run" if (
            claim.key.endswith("settling_time") and value is not None
            and not math.isfinite(value)) else ""
        out.append(judge(claim, value, run=run, variant=variant, note=note))
    return out


def planing_peak(result: Result, t_from: float | None = None) -> float | None:
    """Peak of the planing normal force, over t >= t_from when given."""
    forces = _roles(result, "planing_force")
    if forces is None:
        return None
    if t_from is not None:
        keep = np.asarray(result.time) >= t_from
        forces = [f[keep] for f in forces]
    return peak_magnitude(*forces)


def planing_findings(adrc: Result, pid: Result, *, run: str = "",
                     later_from: float | None = 1.0) -> list[Finding]:
    """Fig. 17d: ADRC's peak planing force about 30 % below PID's, over the whole run and
    (variant) after `later_from` s, past the first impact of the tail; and both peaks."""
    claim, peak_claim = CLAIMS["planing.reduction"], CLAIMS["planing.peak"]
    peaks = []
    for label, res in (("ADRC", adrc), ("PID", pid)):
        note = run_problem(res) or ""
        peaks.append(judge(peak_claim, planing_peak(res), run=res.name, variant=label,
                           note=note))
    problems = [p for p in (run_problem(adrc), run_problem(pid)) if p]
    if problems:
        return [replace(judge(claim, None, run=run), note="; ".join(problems)), *peaks]
    out = []
    windows = [(None, "whole run")]
    if later_from is not None:
        windows.append((later_from, f"t >= {later_from:g} s (first impact excluded)"))
    for t_from, variant in windows:
        a, p = planing_peak(adrc, t_from), planing_peak(pid, t_from)
        if a is None or p is None or not p > 0:
            out.append(unavailable(claim, "planing force not recorded or zero", run=run,
                                   variant=variant))
            continue
        reduction = 100.0 * (1.0 - a / p)
        note = f"ADRC {a:.0f} N, PID {p:.0f} N" + ("; ADRC is higher" if reduction < 0
                                                    else "")
        out.append(judge(claim, reduction, run=run, variant=variant, note=note))
    return [*out, *peaks]


def pitch_amplitude_grows(t: np.ndarray, theta: np.ndarray, ratio: float = 2.0) -> bool:
    """max |theta| over the last third of the run > `ratio` x that over the middle third."""
    t, theta = np.asarray(t, float), np.asarray(theta, float)
    if t.size < 3:
        return False
    third = (t[-1] - t[0]) / 3.0
    middle = np.abs(theta[(t >= t[0] + third) & (t < t[0] + 2 * third)])
    last = np.abs(theta[t >= t[0] + 2 * third])
    if middle.size == 0 or last.size == 0:
        return False
    return bool(np.nanmax(last) > ratio * np.nanmax(middle))


FAILURE_WORDS = ("planing", "cavity", "collapse", "radius", "wetted", "immersion")


def divergence_finding(result: Result, *, run: str = "", variant: str = "") -> Finding:
    """Fig. 11: the uncontrolled run diverges (see the module docstring for the test)."""
    claim = CLAIMS["uncontrolled.diverges"]
    if not result.ok:
        text = result.message.lower()
        physical = result.failed_component in ("vehicle", "cavity") and any(
            w in text for w in FAILURE_WORDS)
        note = run_problem(result) or ""
        if not physical:
            note += " (not a planing or cavity failure)"
        return judge(claim, 1.0 if physical else 0.0, run=run, variant=variant, note=note)
    theta = _role(result, "pitch")
    if theta is None:
        return unavailable(claim, "pitch not recorded", run=run, variant=variant)
    grows = pitch_amplitude_grows(result.time, theta)
    note = (f"ran to t = {float(result.time[-1]):.3g} s; max |theta| "
            f"{float(np.nanmax(np.abs(theta))):.3g} rad")
    return judge(claim, 1.0 if grows else 0.0, run=run, variant=variant, note=note)


def first_time_below(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """The first sample time with y <= level, None if never."""
    hits = np.flatnonzero(np.asarray(y, float) <= level)
    return float(np.asarray(t, float)[hits[0]]) if hits.size else None


def shrink_finding(result: Result, *, body_length: float = BODY_LENGTH, run: str = "",
                   variant: str = "") -> Finding:
    """Fig. 16: with fixed ventilation the cavity shrinks to about the body length by
    about 2.5 s. A run stopped by the cavity collapsing (shorter than the body) shrank."""
    claim = CLAIMS["fixed.shrink_time"]
    length = _role(result, "cavity_length")
    if length is None or not len(result.time):
        return unavailable(claim, run_problem(result) or "cavity length not recorded",
                           run=run, variant=variant)
    t = result.time
    level = SHRINK_FACTOR * body_length
    when = first_time_below(t, length, level)
    i_min = int(np.nanargmin(length))
    note = f"min {length[i_min]:.3f} m at t = {t[i_min]:.3g} s"
    at_25 = np.flatnonzero(t >= 2.5)
    if at_25.size:
        note += f"; L(2.5 s) = {length[at_25[0]]:.3f} m"
    problem = run_problem(result)
    if problem:
        note += f"; {problem}"
    return judge(claim, when, run=run, variant=variant, note=note)


def adrc_sine_findings(result: Result, *, run: str = "") -> list[Finding]:
    """Fig. 14 (informative): ESO estimate of theta and tracking of the TD output."""
    claims = (CLAIMS["adrc_sine.eso_error"], CLAIMS["adrc_sine.tracking"])
    names = ("vehicle.attitude.theta", "pitch.eso.z1", "pitch.td.v1")
    if not result.ok:
        return [failed(c, result, run=run) for c in claims]
    if not all(n in result.values for n in names):
        return [unavailable(c, "ESO or TD outputs not recorded", run=run) for c in claims]
    theta, z1, v1 = (np.asarray(result.values[n], float) for n in names)
    eso = 1e3 * float(np.nanmax(np.abs(z1 - theta)))
    tracking = 1e3 * float(np.sqrt(np.nanmean((theta - v1) ** 2)))
    return [judge(claims[0], eso, run=run), judge(claims[1], tracking, run=run)]


def dqn_training_finding(rewards: Sequence[float] | None, *, episodes: int | None = None,
                         source: str = "") -> Finding:
    """Fig. 12a: the mean reward of the last 50 training episodes is about 74."""
    claim = CLAIMS["dqn.train_reward"]
    if rewards is None or not len(rewards):
        return unavailable(claim, "no training curve shipped with the policy")
    r = np.asarray(rewards, float)
    note = f"{episodes if episodes is not None else len(r)} training episodes"
    if source:
        note += f" ({source})"
    return judge(claim, float(np.mean(r[-50:])), note=note)


def dqn_test_findings(rewards: Sequence[float] | None, *, reason: str = "",
                      note: str = "") -> list[Finding]:
    """Fig. 12b: 20 greedy test episodes, mean near 70, min 67, max 74."""
    claims = (CLAIMS["dqn.test_mean"], CLAIMS["dqn.test_min"])
    if rewards is None or not len(rewards):
        return [unavailable(c, reason or "no test episodes") for c in claims]
    r = np.asarray(rewards, float)
    spread = f"{len(r)} episodes: min {r.min():.1f}, max {r.max():.1f}"
    return [judge(claims[0], float(r.mean()), note=f"{spread}; {note}".strip("; ")),
            judge(claims[1], float(r.min()), note=note)]


def sweep_findings(rows: Sequence[Mapping[str, Any]], depth_speed: float = 70.0,
                   speed_depth: float = 5.0) -> list[Finding]:
    """Fig. 10: monotone trends of the steady cavity length, and the gap to Savchenko."""
    trend, gap = CLAIMS["sweep.trend"], CLAIMS["sweep.savchenko_gap"]
    if not rows:
        return [unavailable(trend, "no sweep rows"), unavailable(gap, "no sweep rows")]
    ok, notes = True, []
    for case in sorted({str(r["case"]) for r in rows}):
        by_depth = _series(rows, case, "depth_m", "speed_m_s", depth_speed)
        by_speed = _series(rows, case, "speed_m_s", "depth_m", speed_depth)
        falls = bool(np.all(np.diff(by_depth) < 0)) if len(by_depth) > 1 else False
        rises = bool(np.all(np.diff(by_speed) > 0)) if len(by_speed) > 1 else False
        ok = ok and falls and rises
        notes.append(f"{case}: {'falls' if falls else 'does not fall'} with depth, "
                     f"{'rises' if rises else 'does not rise'} with speed")
    natural = [r for r in rows if r["case"] == "natural"]
    gaps = [abs(float(r["cavity_length_m"]) / float(r["savchenko_length_m"]) - 1.0)
            for r in natural if float(r["savchenko_length_m"]) > 0]
    worst = 100.0 * max(gaps) if gaps else None
    return [judge(trend, 1.0 if ok else 0.0, note="; ".join(notes)),
            judge(gap, worst, note="ICSEP A = 2 vs Savchenko at the same sigma_c")]


def _series(rows: Sequence[Mapping[str, Any]], case: str, x_key: str, fixed_key: str,
            fixed: float) -> np.ndarray:
    """Cavity lengths of one case along x (the other coordinate held at `fixed`). Keyed
    by x: the point (5 m, 70 m/s) belongs to both sweeps and is in the rows twice."""
    by_x = {float(r[x_key]): float(r["cavity_length_m"]) for r in rows
            if r["case"] == case and float(r[fixed_key]) == fixed}
    return np.array([by_x[x] for x in sorted(by_x)])


def cavity_settling_finding(time_s: float | None, *, t_max: float, flow: float,
                            variant: str = "") -> Finding:
    """Informative: how fast the cavity model follows a change of ventilation (why the
    leakage reference area decides whether a 5 s DQN episode can hold 1.8 m)."""
    note = f"steady flow {1e3 * flow:.3g} g/s"
    if time_s is None:
        note += f"; not settled within {t_max:g} s"
    return judge(CLAIMS["cavity.settling"], time_s, variant=variant, note=note)


def summary(findings: Sequence[Finding]) -> dict[str, int]:
    """How many findings pass, miss and are n.a."""
    counts = {PASS: 0, MISS: 0, NA: 0}
    for f in findings:
        counts[f.verdict] = counts.get(f.verdict, 0) + 1
    return counts
