"""Held-out evaluation of a ventilation policy against the PI rival (docs/dqn.md).

Both controllers fly the same seeded set of scenarios (`episodes.sample_scenario`, kind
"wide": natural, reference and drawn starts over the envelope, sinusoidal and step
disturbances of speed and pressure), drawn from a seed that training never uses. Each
controller is stepped every `control_dt` (0.01 s, the scenarios' ventilation step; the DQN
holds each decision for its own interval) on the sensed depth, the speed, the cavity length
and the reference, and the cavity model runs through the scenario for `duration` s.

Per episode, over the window t >= `window_start` (1 s: the growth of a natural start is
excluded from the holding figures, not from the reward):

- mean and max of |L - L_ref|, m;
- fraction of the window with |L - L_ref| <= 10 % of L_ref (time after an early end counts
  as outside);
- ended early: the cavity model failed, or the cavity became shorter than the body (an
  FMU run stops there);
- the paper's reward, sum of r = 20 (1 - 10 |L - L_ref| / L_ref) dt over every decision
  interval of the whole episode (no termination).

Scenarios are split by `episodes.feasibility`: holding the reference is physically possible
when sigma_v / sigma_c stays below the pulsation limit and the natural cavity stays shorter
than the reference over the whole episode.

    supercav eval-ventilation [--policy FILE] [--episodes N] [--seed S] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cosim.rl.episodes import Flight, Scenario, feasibility, sample_scenario, step_reward
from fmus.cavity.params import CavityParams
from fmus.common import constants
from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.controllers.dqn_policy import DqnPolicy
from fmus.controllers.ventilation import PiVentilation

DEFAULT_POLICY = Path(__file__).resolve().parents[2] / "fmus/controllers/data/dqn_policy.npz"
DEFAULT_SEED = 20_000
"""Held-out scenarios: training draws from its --seed (1 for the shipped policy) and tests
on 10000 and 10001; 20000 is used by nothing else."""
DEFAULT_EPISODES = 100
BAND = 0.1
"""Holding band, fraction of L_ref."""


def held_out_scenarios(episodes: int, seed: int = DEFAULT_SEED) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    return [sample_scenario(rng, "wide") for _ in range(episodes)]


def pi_rival() -> PiVentilation:
    """The rival: the project's PI (VentilationPI's default gains) with the steady-flow
    feed-forward, the same feed-forward the DQN's actions scale."""
    return PiVentilation(feedforward=True)


def run_episode(controller: Any, scenario: Scenario, *, params: CavityParams,
                duration: float = 5.0, control_dt: float = 0.01,
                length_ref: float = constants.CAVITY_LENGTH_REF,
                window_start: float = 1.0, decision_dt: float = 0.05) -> dict[str, Any]:
    """Fly `scenario` with `controller` (anything with the ventilation role's `step` and a
    `reset`); returns the time series and the episode figures (module doc)."""
    flight = Flight(scenario, params, length_ref=length_ref,
                    input_dt=min(5e-3, control_dt))
    flight.start()
    controller.reset()
    n = round(duration / control_dt)
    times = np.arange(n + 1) * control_dt
    lengths = np.full(n + 1, np.nan)
    flows = np.full(n, np.nan)
    lengths[0] = flight.length
    ended = ""
    for k in range(n):
        flow = float(controller.step(control_dt, depth=flight.sensed_depth(),
                                     speed=flight.speed(), cavity_length=flight.length,
                                     cavity_length_ref=length_ref))
        flows[k] = flow
        try:
            flight.advance(control_dt, flow)
        except (ModelValidityError, ModelInputError) as err:
            ended = f"cavity model failed at t = {times[k + 1]:.2f} s: {err}"
            break
        lengths[k + 1] = flight.length
        if flight.length < params.body_length:
            ended = f"cavity shorter than the body at t = {times[k + 1]:.2f} s"
            break
    error = np.abs(lengths - length_ref)
    window = times >= window_start - 1e-9
    flown = window & np.isfinite(error)
    inside = flown & (error <= BAND * length_ref)
    every = max(1, round(decision_dt / control_dt))
    at_decisions = lengths[every::every]
    reward = float(sum(step_reward(0.0 if not math.isfinite(length) else length,
                                   length_ref, decision_dt) for length in at_decisions))
    return {"time": times, "length": lengths, "mass_flow": flows,
            "mean_abs_error": float(np.mean(error[flown])) if flown.any() else math.nan,
            "max_abs_error": float(np.max(error[flown])) if flown.any() else math.nan,
            "fraction_within": float(np.count_nonzero(inside) / max(1, np.count_nonzero(window))),
            "ended_early": bool(ended), "end_reason": ended, "paper_reward": reward}


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    if not rows:
        return {"episodes": 0}
    def mean(key: str) -> float:
        values = [r[key] for r in rows if math.isfinite(r[key])]
        return float(np.mean(values)) if values else math.nan
    return {"episodes": len(rows), "mean_abs_error_m": mean("mean_abs_error"),
            "max_abs_error_m": float(np.nanmax([r["max_abs_error"] for r in rows])),
            "mean_max_abs_error_m": mean("max_abs_error"),
            "fraction_within": mean("fraction_within"),
            "worst_fraction_within": float(min(r["fraction_within"] for r in rows)),
            "ended_early": int(sum(r["ended_early"] for r in rows)),
            "paper_reward": mean("paper_reward")}


def evaluate(policy_path: str | Path = DEFAULT_POLICY, *, episodes: int = DEFAULT_EPISODES,
             seed: int = DEFAULT_SEED, duration: float = 5.0, control_dt: float = 0.01,
             cavity_dt: float = 5e-4, window_start: float = 1.0,
             progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Run the policy and the PI rival on the held-out set; returns per-episode rows and
    summaries for the feasible, the infeasible and all scenarios."""
    if episodes < 1:
        raise ValueError(f"episodes = {episodes!r} must be >= 1")
    policy = DqnPolicy.load(policy_path)
    params = CavityParams(dt=cavity_dt)
    controllers = {"DQN": policy, "PI + feed-forward": pi_rival()}
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for k, scenario in enumerate(held_out_scenarios(episodes, seed)):
        feas = feasibility(scenario, params, duration=duration)
        row: dict[str, Any] = {"episode": k + 1, "scenario": scenario.to_dict(), **feas}
        for name, controller in controllers.items():
            res = run_episode(controller, scenario, params=params, duration=duration,
                              control_dt=control_dt, window_start=window_start)
            row[name] = {key: res[key] for key in ("mean_abs_error", "max_abs_error",
                                                    "fraction_within", "ended_early",
                                                    "end_reason", "paper_reward")}
        rows.append(row)
        if progress is not None:
            progress(k + 1, episodes)
    summary: dict[str, Any] = {}
    for group, keep in (("feasible", True), ("infeasible", False), ("all", None)):
        chosen = [r for r in rows if keep is None or r["feasible"] == keep]
        summary[group] = {name: _summary([r[name] for r in chosen]) for name in controllers}
    return {"policy": str(policy_path), "episodes": episodes, "seed": seed,
            "duration_s": duration, "control_dt_s": control_dt, "cavity_dt_s": cavity_dt,
            "window_start_s": window_start, "band": BAND, "controllers": list(controllers),
            "summary": summary, "rows": rows, "wall_time_s": time.perf_counter() - t0}


def format_table(report: dict[str, Any]) -> str:
    """The summary as a Markdown table, then the infeasible scenarios one by one."""
    head = ("| scenarios | controller | episodes | mean abs(L - L_ref) m | max m | "
            "within +-10 % | ended early | paper reward |")
    lines = [f"held-out set: {report['episodes']} scenarios, seed {report['seed']}, "
             f"{report['duration_s']:g} s each, holding figures over t >= "
             f"{report['window_start_s']:g} s", "", head, "|" + "---|" * 8]
    for group in ("feasible", "infeasible", "all"):
        for name in report["controllers"]:
            s = report["summary"][group][name]
            if not s["episodes"]:
                continue
            lines.append(f"| {group} | {name} | {s['episodes']} | {s['mean_abs_error_m']:.3f} | "
                         f"{s['max_abs_error_m']:.3f} | {100 * s['fraction_within']:.1f} % | "
                         f"{s['ended_early']} | {s['paper_reward']:.1f} |")
    infeasible = [r for r in report["rows"] if not r["feasible"]]
    if infeasible:
        lines += ["", "infeasible scenarios (within +-10 %, DQN / PI):"]
        for r in infeasible:
            sc = r["scenario"]
            parts = [f"{100 * r[n]['fraction_within']:.0f} %"
                     + (" (ended early)" if r[n]["ended_early"] else "")
                     for n in report["controllers"]]
            lines.append(f"  #{r['episode']}: {sc['speed']:.1f} m/s, {sc['depth']:.1f} m, "
                         f"{sc['depth_rate']:+.2f} m/s, start {sc['start']}: {r['reason']}; "
                         + " / ".join(parts))
    return "\n".join(lines)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    return value


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="python -m cosim.rl.evaluate",
                                          description=__doc__,
                                          formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", type=Path, default=DEFAULT_POLICY,
                   help="policy .npz (default: the shipped one)")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help=f"held-out scenarios (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"seed of the held-out set (default {DEFAULT_SEED}; training never "
                        "uses it)")
    p.add_argument("--duration", type=float, default=5.0, help="s per scenario")
    p.add_argument("--cavity-dt", type=float, default=5e-4,
                   help="internal step of the cavity model, s (the FMU's is 1e-4)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    """Run the evaluation for parsed options (`supercav eval-ventilation`'s too, whose
    options default to None: the defaults here)."""
    def progress(done: int, total: int) -> None:
        if not args.json and sys.stderr.isatty():
            print(f"\r{done}/{total} scenarios", end="", file=sys.stderr, flush=True)

    def given(name: str, default: Any) -> Any:
        value = getattr(args, name, None)
        return default if value is None else value

    report = evaluate(given("policy", DEFAULT_POLICY), episodes=given("episodes",
                                                                       DEFAULT_EPISODES),
                      seed=given("seed", DEFAULT_SEED), duration=given("duration", 5.0),
                      cavity_dt=given("cavity_dt", 5e-4), progress=progress)
    if not args.json and sys.stderr.isatty():
        print(file=sys.stderr)
    if args.json:
        print(json.dumps(_jsonable(report), indent=1))
    else:
        print(format_table(report))
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
