"""Ensemble plots: a histogram per metric, each metric against each parameter, the fronts.

Failed cases are drawn at the bottom of the scatter panels as red crosses (their metric may
be missing), so a parameter range where runs fail shows at a glance.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..files import atomic_write
from .spec import Spec

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown")


def _numeric(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
        value)


def _save(fig: Any, path: Path) -> Path:
    atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110), binary=True)
    return path


def write_plots(spec: Spec, rows: dict[int, dict[str, Any]], out: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files: dict[str, Path] = {}
    ordered = [rows[k] for k in sorted(rows)]
    labels = [e.label for e in spec.systems]
    params = [k for k in (ordered[0] if ordered else {})
              if k not in ("case_id", "draw", "system", "success", "status", "message",
                           "wall_time_s", "worker") and k not in spec.metrics]
    params = [p for p in params if any(_numeric(r.get(p)) for r in ordered)
              and len({r.get(p) for r in ordered}) > 1]
    metrics = [m for m in spec.metrics if any(_numeric(r.get(m)) for r in ordered)]
    if not metrics:
        return files

    # histograms of every metric, one colour per system
    cols = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(4.2 * cols, 3.0 * nrow), squeeze=False)
    for ax, metric in zip(axes.flat, metrics, strict=False):
        for colour, label in zip(_COLOURS, labels, strict=False):
            x = [r[metric] for r in ordered if r["system"] == label and r["status"] == "ok"
                 and _numeric(r.get(metric))]
            if x:
                ax.hist(x, bins=20, alpha=0.55, color=colour, label=label)
        ax.set_xlabel(metric, fontsize=8)
        ax.set_ylabel("cases", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{spec.name}: metric distributions ({len(ordered)} cases)", fontsize=10)
    fig.tight_layout()
    files["histograms"] = _save(fig, out / "histograms.png")
    plt.close(fig)

    # every metric against every parameter; failures marked
    if params:
        fig, axes = plt.subplots(len(metrics), len(params),
                                 figsize=(3.0 * len(params), 2.4 * len(metrics)),
                                 squeeze=False)
        for i, metric in enumerate(metrics):
            finite = [r[metric] for r in ordered if _numeric(r.get(metric))]
            floor = min(finite) if finite else 0.0
            for j, param in enumerate(params):
                ax = axes[i][j]
                for colour, label in zip(_COLOURS, labels, strict=False):
                    pts = [(r[param], r[metric]) for r in ordered if r["system"] == label
                           and r["success"] and _numeric(r.get(param))
                           and _numeric(r.get(metric))]
                    if pts:
                        ax.scatter(*zip(*pts, strict=True), s=6, color=colour, label=label)
                bad = [(r[param], r[metric] if _numeric(r.get(metric)) else floor)
                       for r in ordered if not r["success"] and _numeric(r.get(param))]
                if bad:
                    ax.scatter(*zip(*bad, strict=True), s=14, marker="x", color="red",
                               label="failed")
                if i == len(metrics) - 1:
                    ax.set_xlabel(param, fontsize=7)
                if j == 0:
                    ax.set_ylabel(metric, fontsize=7)
                ax.tick_params(labelsize=6)
        axes[0][0].legend(fontsize=6)
        fig.tight_layout()
        files["scatter"] = _save(fig, out / "metrics_vs_parameters.png")
        plt.close(fig)

    if spec.pareto:
        from .results import pareto_front

        x_name, y_name = spec.pareto
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for colour, label in zip(_COLOURS, labels, strict=False):
            pts = [(r[x_name], r[y_name], r["case_id"]) for r in ordered
                   if r["system"] == label and r["status"] == "ok"
                   and _numeric(r.get(x_name)) and _numeric(r.get(y_name))]
            if not pts:
                continue
            ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=12, color=colour,
                       alpha=0.5, label=f"{label} (all)")
            front = set(pareto_front(pts))
            fp = sorted((p for p in pts if p[2] in front), key=lambda p: p[0])
            ax.plot([p[0] for p in fp], [p[1] for p in fp], "-o", color=colour, ms=4,
                    label=f"{label} front")
        ax.set_xlabel(x_name)
        ax.set_ylabel(y_name)
        ax.set_title(f"{spec.name}: Pareto fronts")
        ax.legend(fontsize=8)
        fig.tight_layout()
        files["pareto"] = _save(fig, out / "pareto.png")
        plt.close(fig)
    return files
