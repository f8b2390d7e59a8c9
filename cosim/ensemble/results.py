"""cases.csv and summary.json: one row per case, and per-metric statistics.

Every column but wall_time_s and worker is a function of the spec and the seed alone, so
two runs of one ensemble on any number of workers write the same rows (sorted by case id;
floats written with repr, which round-trips exactly).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write_text
from .sampling import Case
from .spec import Spec

FINISHED = ("ok", "discard", "error", "invalid", "exception")
"""Statuses of a case that ran to an end (a `lost` case is run again by --resume)."""
TAIL_COLUMNS = ("success", "status", "message", "wall_time_s", "worker")


def columns(spec: Spec, cases: list[Case]) -> list[str]:
    params: list[str] = []
    for case in cases:
        for key in case.values:
            if key not in params:
                params.append(key)
    return ["case_id", "draw", "system", *params, *spec.metrics, *TAIL_COLUMNS]


def succeeded(spec: Spec, status: str, metrics: dict[str, Any]) -> bool:
    """Ran to the end and met every bound of the spec's [success] table."""
    if status != "ok":
        return False
    for metric, bound in spec.success.items():
        value = metrics.get(metric)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        if "max" in bound and value > bound["max"]:
            return False
        if "min" in bound and value < bound["min"]:
            return False
    return True


def make_row(spec: Spec, case: Case, outcome: dict[str, Any]) -> dict[str, Any]:
    metrics = outcome.get("metrics", {})
    row: dict[str, Any] = {"case_id": case.case_id, "draw": case.draw, "system": case.system,
                           **case.values}
    for m in spec.metrics:
        row[m] = metrics.get(m)
    row["success"] = succeeded(spec, outcome["status"], metrics)
    row["status"] = outcome["status"]
    row["message"] = outcome.get("message", "")
    row["wall_time_s"] = outcome.get("wall_time_s")
    row["worker"] = outcome.get("worker", "")
    return row


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def write_cases(path: Path, header: list[str], rows: dict[int, dict[str, Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for case_id in sorted(rows):
        writer.writerow([_cell(rows[case_id].get(c)) for c in header])
    atomic_write_text(path, buffer.getvalue())


def _parse(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_cases(path: Path) -> tuple[list[str], dict[int, dict[str, Any]]]:
    """The header and the rows of an existing cases.csv, by case id."""
    with open(path, encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = {}
        for record in reader:
            row = {c: _parse(v) for c, v in zip(header, record, strict=True)}
            row["message"] = record[header.index("message")] if "message" in header else ""
            row["system"] = record[header.index("system")]
            rows[int(row["case_id"])] = row
    return header, rows


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


PERCENTILES = (5, 25, 50, 75, 95)


def metric_stats(values: list[float]) -> dict[str, Any]:
    x = np.asarray([v for v in values if isinstance(v, (int, float)) and math.isfinite(v)],
                   float)
    if x.size == 0:
        return {"n": 0}
    out: dict[str, Any] = {"n": int(x.size), "mean": float(x.mean()),
                           "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
                           "min": float(x.min()), "max": float(x.max())}
    for q, v in zip(PERCENTILES, np.percentile(x, PERCENTILES), strict=True):
        out[f"p{q}"] = float(v)
    return out


def pareto_front(points: list[tuple[float, float, int]]) -> list[int]:
    """Ids of the points (x, y, id) no other point beats in both x and y (both minimised)."""
    front: list[int] = []
    best_y = math.inf
    for _x, y, ident in sorted(points, key=lambda p: (p[0], p[1])):
        if y < best_y:
            front.append(ident)
            best_y = y
    return front


def summarise(spec: Spec, rows: dict[int, dict[str, Any]], extra: dict[str, Any] | None = None
              ) -> dict[str, Any]:
    """Success rate (Wilson 95 % interval) and metric statistics, overall and per system."""

    def block(selected: list[dict[str, Any]]) -> dict[str, Any]:
        n = len(selected)
        wins = sum(1 for r in selected if r.get("success"))
        lo, hi = wilson_interval(wins, n)
        statuses: dict[str, int] = {}
        for r in selected:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        ok = [r for r in selected if r["status"] == "ok"]
        return {"cases": n, "successes": wins, "success_rate": wins / n if n else None,
                "success_rate_ci95": [lo, hi], "statuses": statuses,
                "metrics": {m: metric_stats([r.get(m) for r in ok]) for m in spec.metrics}}

    all_rows = [rows[k] for k in sorted(rows)]
    out: dict[str, Any] = {"name": spec.name, "seed": extra.get("seed") if extra else None,
                           "success_criteria": spec.success, **block(all_rows),
                           "systems": {}}
    for entry in spec.systems:
        out["systems"][entry.label] = block([r for r in all_rows if r["system"] == entry.label])
    if extra:
        out.update({k: v for k, v in extra.items() if k != "seed"})
    return out


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(summary, indent=2, allow_nan=False) + "\n")
