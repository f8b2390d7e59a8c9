"""The report's findings on synthetic Results (every verdict can fail), its Markdown to HTML,
and one quick run of the whole report on the built FMUs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosim.catalog import CATALOG
from cosim.report import (
    Progress,
    RunOutcome,
    RunSpec,
    collect_findings,
    markdown_to_html,
    run_report,
    run_specs,
)
from cosim.report_findings import (
    CLAIMS,
    MISS,
    NA,
    PASS,
    about,
    adrc_sine_findings,
    cavity_hold_findings,
    cavity_settling_finding,
    depth_findings,
    divergence_finding,
    dqn_test_findings,
    dqn_training_finding,
    eq59_finding,
    format_value,
    judge,
    pitch_amplitude_grows,
    planing_findings,
    shrink_finding,
    summary,
    sweep_findings,
)
from cosim.results import Result

T = np.linspace(0.0, 10.0, 10_001)
DEPTH_ROLES = {"depth": "vehicle.depth", "depth_ref": "depth.depth_ref"}
CAVITY_ROLES = {"cavity_length": "cavity.cavity.length", "cavity_length_ref": 1.8}
PLANING_ROLES = {"planing_force": ["vehicle.planing.force.y", "vehicle.planing.force.z"]}


def result(values: dict[str, np.ndarray], roles: dict, t: np.ndarray = T, status: str = "ok",
           message: str = "", component: str | None = None, name: str = "run") -> Result:
    return Result(time=t, values=values, roles=roles, status=status, message=message,
                  failed_component=component, name=name)


def by_key(findings: list) -> dict:
    return {f.key: f for f in findings}


# ------------------------------------------------------------------------ criteria
def test_about_is_symmetric_and_inclusive():
    c = about(3.0, 0.3, "s")
    assert c.verdict(2.1) == PASS and c.verdict(3.9) == PASS
    assert c.verdict(2.09) == MISS and c.verdict(3.91) == MISS
    assert c.verdict(None) == MISS and c.verdict(math.nan) == MISS
    assert c.text == "2.1 .. 3.9 s (+-30%)"


def test_informative_claims_are_not_judged():
    f = judge(CLAIMS["planing.peak"], 123.0)
    assert f.verdict == NA and f.value_text == "123.0 N"


def test_format_value():
    assert format_value(None) == "n/a"
    assert format_value(math.nan, "m") == "n/a"
    assert format_value(0.01234, "m") == "0.0123 m"
    assert format_value(18190.2, "N") == "18190 N"


# ---------------------------------------------------------------------- depth step
def depth_run(final_depth: np.ndarray, **kw) -> Result:
    return result({"vehicle.depth": final_depth, "depth.depth_ref": np.full(T.size, 5.0)},
                  DEPTH_ROLES, **kw)


def smooth_step(t: np.ndarray, tau: float, final: float = 5.0) -> np.ndarray:
    """A critically damped second-order response: no overshoot."""
    return final * (1.0 - (1.0 + t / tau) * np.exp(-t / tau))


def test_depth_findings_pass_for_the_papers_response():
    # tau = 0.9 s: rise 3.02 s, 2 % settling 5.25 s, no overshoot, error -> 0
    found = by_key(depth_findings(depth_run(smooth_step(T, 0.9))))
    assert {k: f.verdict for k, f in found.items()} == {
        "depth.rise_time": PASS, "depth.settling_time": PASS, "depth.overshoot": PASS,
        "depth.steady_error": PASS}
    assert found["depth.rise_time"].value == pytest.approx(3.02, abs=0.02)


def test_depth_findings_miss_each_criterion():
    slow = by_key(depth_findings(depth_run(smooth_step(T, 2.0))))  # rise 6.7 s, never settles
    assert slow["depth.rise_time"].verdict == MISS
    assert slow["depth.settling_time"].verdict == MISS
    assert slow["depth.settling_time"].note == "never settles within the run"
    assert slow["depth.steady_error"].verdict == MISS  # 0.05 m + 30 % exceeded
    over = smooth_step(T, 0.9) + 0.5 * np.exp(-((T - 8.0) ** 2))  # 0.5 m hump past 5 m
    found = by_key(depth_findings(depth_run(over)))
    assert found["depth.overshoot"].verdict == MISS
    assert found["depth.overshoot"].value == pytest.approx(0.5, abs=0.02)


def test_depth_findings_of_a_failed_run_are_misses_with_the_status():
    found = depth_findings(depth_run(smooth_step(T, 0.9), status="discard at t=3",
                                     message="Vehicle: planing formula", component="vehicle"))
    assert all(f.verdict == MISS for f in found)
    assert "discard at t=3 in vehicle" in found[0].note


def test_fig15_overshoot_only():
    found = depth_findings(depth_run(smooth_step(T, 0.9)), keys=("depth15.overshoot",))
    assert [f.key for f in found] == ["depth15.overshoot"] and found[0].verdict == PASS


# --------------------------------------------------------------------- cavity hold
def cavity_run(length: np.ndarray, t: np.ndarray = T, **kw) -> Result:
    return result({"cavity.cavity.length": length}, CAVITY_ROLES, t=t, **kw)


def test_cavity_hold_passes_and_misses():
    good = by_key(cavity_hold_findings(cavity_run(1.8 + 0.05 * np.sin(T))))
    assert good["cavity.max_dev"].verdict == PASS
    assert good["cavity.steady_error"].verdict == PASS
    # the start transient (first 0.5 s) is excluded from the +-10 % check
    start = by_key(cavity_hold_findings(cavity_run(np.where(T < 0.4, 1.0, 1.8))))
    assert start["cavity.max_dev"].verdict == PASS
    bad = by_key(cavity_hold_findings(cavity_run(np.where(T > 5.0, 1.55, 1.8))))
    assert bad["cavity.max_dev"].verdict == MISS
    assert bad["cavity.steady_error"].verdict == MISS
    assert bad["cavity.steady_error"].value == pytest.approx(0.25)


def test_eq59_window_and_verdicts():
    t = np.linspace(0.0, 5.0, 5001)
    start_dip = np.where(t < 0.9, 1.5, 1.8 + 0.05 * np.sin(3 * t))
    f = eq59_finding(cavity_run(start_dip, t=t))
    assert f.verdict == PASS and f.value == pytest.approx(0.05, abs=1e-3)
    assert "0.300 m" in f.note  # the whole run, start included
    assert eq59_finding(cavity_run(1.8 + 0.12 * np.sin(3 * t), t=t)).verdict == MISS


# ------------------------------------------------------------------------ planing
def planing_run(peak: float, status: str = "ok") -> Result:
    fy = peak * np.sin(T) ** 2
    return result({"vehicle.planing.force.y": fy, "vehicle.planing.force.z": 0 * fy},
                  PLANING_ROLES, status=status, name=f"peak{peak}")


def test_planing_reduction():
    found = planing_findings(planing_run(70.0), planing_run(100.0))
    main, later = found[0], found[1]
    assert main.verdict == PASS and main.value == pytest.approx(30.0)
    assert later.variant.startswith("t >= 1 s") and later.verdict == PASS
    assert [f.variant for f in found[2:]] == ["ADRC", "PID"]
    assert planing_findings(planing_run(95.0), planing_run(100.0))[0].verdict == MISS
    higher = planing_findings(planing_run(160.0), planing_run(100.0))[0]
    assert higher.verdict == MISS and "ADRC is higher" in higher.note
    broken = planing_findings(planing_run(70.0), planing_run(100.0, "error at t=1"))[0]
    assert broken.verdict == MISS and "error at t=1" in broken.note


# -------------------------------------------------------------------- divergence
def uncontrolled(theta: np.ndarray, **kw) -> Result:
    return result({"vehicle.attitude.theta": theta}, {"pitch": "vehicle.attitude.theta"}, **kw)


def test_divergence_by_failure_or_growth():
    failure = uncontrolled(np.zeros(T.size), status="discard at t=1.5", component="vehicle",
                           message="Vehicle: cavity radius <= body radius; the planing "
                                   "formula needs the body inside the cavity")
    assert divergence_finding(failure).verdict == PASS
    other = uncontrolled(np.zeros(T.size), status="error at t=1", component="pitch",
                         message="input out of range")
    f = divergence_finding(other)
    assert f.verdict == MISS and "not a planing or cavity failure" in f.note
    growing = uncontrolled(0.01 * np.exp(0.5 * T) * np.sin(10 * T))
    assert divergence_finding(growing).verdict == PASS
    decaying = uncontrolled(0.01 * np.exp(-0.5 * T) * np.sin(10 * T))
    assert divergence_finding(decaying).verdict == MISS
    assert not pitch_amplitude_grows(T, np.sin(10 * T))


# ------------------------------------------------------------------------- shrink
def test_shrink_time():
    shrinking = cavity_run(1.8 - 0.32 * T)  # 1.0 m at 2.5 s
    f = shrink_finding(shrinking)
    assert f.verdict == PASS and f.value == pytest.approx(2.5, abs=1e-3)
    slow = shrink_finding(cavity_run(1.8 - 0.6 * (1 - np.exp(-T))))  # never below 1.2 m
    assert slow.verdict == MISS and slow.value is None and "min 1.2" in slow.note
    early = shrink_finding(cavity_run(1.8 - 1.6 * T))  # 1.0 m at 0.5 s
    assert early.verdict == MISS


# -------------------------------------------------------------- ADRC sine (informative)
def test_adrc_sine_values_in_mrad():
    theta = 0.02 * np.sin(2 * np.pi * T)
    values = {"vehicle.attitude.theta": theta, "pitch.eso.z1": theta + 1e-3,
              "pitch.td.v1": theta - 2e-3}
    eso, tracking = adrc_sine_findings(result(values, {}))
    assert eso.value == pytest.approx(1.0) and tracking.value == pytest.approx(2.0)
    assert eso.verdict == NA and tracking.verdict == NA


# ---------------------------------------------------------------------------- DQN
def test_dqn_rewards():
    assert dqn_training_finding([0.0] * 950 + [74.0] * 50).verdict == PASS
    assert dqn_training_finding([30.0] * 30).verdict == MISS
    assert dqn_training_finding(None).verdict == NA
    mean, worst = dqn_test_findings([67.0, 70.0, 74.0])
    assert mean.verdict == PASS and worst.verdict == PASS
    mean, worst = dqn_test_findings([-5.0, 90.0, 95.0])
    assert mean.verdict == MISS and worst.verdict == MISS
    assert all(f.verdict == NA for f in dqn_test_findings(None, reason="no gymnasium"))


# ------------------------------------------------------------------ cavity settling
def test_cavity_settling_time_of_the_model():
    from cosim.report import cavity_settling_time

    when, flow = cavity_settling_time("cavity", t_max=3.0)
    assert when == pytest.approx(1.6, abs=0.15)  # docs/cavity.md: 1.6 s to 10 %
    assert flow == pytest.approx(0.0121, rel=0.02)
    slow, _ = cavity_settling_time("cavitator", t_max=3.0)  # needs about 42 s
    assert slow is None
    f = cavity_settling_finding(slow, t_max=3.0, flow=5e-4)
    assert f.verdict == NA and "not settled within 3 s" in f.note


# -------------------------------------------------------------------------- sweep
def sweep_rows(sign: float = 1.0) -> list[dict]:
    """Both sweeps through (5 m, 70 m/s), which is in the rows twice as in the real sweep."""
    def length(d: float, v: float) -> float:
        return 1.5 - sign * 0.1 * (d - 5.0) + sign * 0.01 * (v - 70.0)

    rows = []
    for case in ("natural", "ventilated"):
        for d, v in [(d, 70.0) for d in (0.0, 5.0, 10.0)] + [(5.0, v) for v in (55.0, 70.0,
                                                                                 85.0)]:
            rows.append({"case": case, "depth_m": d, "speed_m_s": v,
                         "cavity_length_m": length(d, v), "savchenko_length_m": 1.4})
    return rows


def test_sweep_trend():
    trend, gap = sweep_findings(sweep_rows())
    assert trend.verdict == PASS and trend.value_text == "yes"
    assert gap.verdict == NA and gap.value > 0
    assert sweep_findings(sweep_rows(-1.0))[0].verdict == MISS


# --------------------------------------------------------------- assembling the table
def test_collect_findings_marks_runs_not_made():
    outcomes = {s.name: RunOutcome(s, None, "not run: VentilationDQN.fmu not found")
                for s in run_specs()}
    from cosim.report import DqnData

    findings = collect_findings(outcomes, None, "not run: test", DqnData(Path("x.npz")))
    assert findings and all(f.verdict == NA for f in findings)
    assert any("VentilationDQN.fmu not found" in f.note for f in findings)
    assert summary(findings)[NA] == len(findings)


def test_every_scenario_runs_once():
    from cosim.scenarios import scenario_names

    specs = run_specs()
    assert len({s.name for s in specs}) == len(specs)
    plain = [s.scenario for s in specs if not s.overrides and not s.swaps]
    assert sorted(plain) == scenario_names()


def test_progress_lines():
    import io

    stream = io.StringIO()
    progress = Progress(2, stream)
    with progress.stage("one") as box:
        box["status"] = "ok"
    text = stream.getvalue()
    assert "[1/2] one ..." in text and "[1/2] one: ok in" in text and "elapsed 0:00" in text


def test_markdown_to_html():
    text = ("# Title\n\n> **quick run: not comparable.** x\n\nA `code|x` and [a](b/c.md).\n\n"
            "| a | b |\n|---|---|\n| 1 \\| 2 | <x> |\n\n- item\n\n![cap](f/p.png)\n")
    out = markdown_to_html(text)
    assert "<h1>Title</h1>" in out
    assert "<blockquote><strong>quick run: not comparable.</strong> x</blockquote>" in out
    assert "<code>code|x</code>" in out and '<a href="b/c.md">a</a>' in out
    assert "<th>a</th>" in out and "<td>1 | 2</td>" in out and "<td>&lt;x&gt;</td>" in out
    assert "<li>item</li>" in out and '<img alt="cap" src="f/p.png">' in out


# ------------------------------------------------------------------ the whole report
def test_quick_report(fmu_dir: Path, tmp_path: Path):
    has_dqn = any(s.name == "VentilationDQN" for s in CATALOG)
    index = run_report(tmp_path / "report", fmu_dir=fmu_dir, quick=True)
    text = index.read_text()
    assert "quick run: not comparable" in text.splitlines()[2]
    assert (tmp_path / "report" / "index.html").read_text().startswith("<!DOCTYPE html>")
    for n in ("10", "11", "12", "13", "14", "15", "16", "17"):
        assert f"### Fig. {n}" in text
    images = [line.split("(")[-1].rstrip(")") for line in text.splitlines()
              if line.startswith("![")]
    assert images and all((tmp_path / "report" / i).is_file() for i in images)
    assert (tmp_path / "report" / "runs" / "uncontrolled" / "results.csv").is_file()
    if not has_dqn:  # the DQN runs are reported, not fatal
        assert "VentilationDQN.fmu not found" in text
    else:
        assert (tmp_path / "report" / "runs" / "depth-dqn-adrc" / "results.csv").is_file()


def test_run_one_reports_a_missing_fmu(tmp_path: Path):
    from cosim.report import run_one

    outcome = run_one(RunSpec("u", "uncontrolled"), tmp_path, tmp_path / "runs", 0.1)
    assert outcome.result is None and "not found" in outcome.error
