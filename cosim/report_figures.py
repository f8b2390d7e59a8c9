"""Figures of the reproduction report that the per-run PNGs (cosim.plots) do not draw.

The paper's panels that overlay runs (Fig. 13: DQN and PI, both leakage laws; Fig. 17:
ADRC and PID) or show signals outside the plot roles (Fig. 11: pitch rate and angle of
attack; Fig. 14: the ESO states) are drawn here from Results, one `PanelSpec` per panel;
Fig. 12 from reward arrays. Matplotlib's Agg canvas only (no pyplot state), files written
atomically.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import atomic_write
from .plots import CHATTER_WINDOW_S, moving_average
from .results import Result

DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Trace:
    """One recorded variable in a panel, drawn for every run that recorded it."""

    name: str
    label: str = ""
    scale: float = 1.0
    dashed: bool = False
    first_only: bool = False     # the same in every run (a command): draw it once
    smooth: float = 0.0          # > 0: moving average over that window over the raw trace


@dataclass(frozen=True)
class PanelSpec:
    title: str
    ylabel: str
    traces: tuple[Trace, ...]
    hlines: tuple[tuple[float, str], ...] = ()
    vlines: tuple[tuple[float, str], ...] = ()
    band: tuple[float, float] | None = None
    invert_y: bool = False       # depth, positive down, drawn downward


PLANING_FORCE = (Trace("vehicle.planing.force.y", smooth=CHATTER_WINDOW_S),)
PLANING_MOMENT = (Trace("vehicle.planing.moment.z", smooth=CHATTER_WINDOW_S),)


def _figure(n_panels: int, columns: int) -> tuple[object, list[object]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = math.ceil(n_panels / columns)
    fig = Figure(figsize=(6.0 * columns, 2.6 * rows + 0.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(fig.subplots(rows, columns, squeeze=False).ravel())
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _save(fig: object, path: Path) -> Path:
    return atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110),
                        binary=True)


def _series_label(label: str, result: Result) -> str:
    return label if result.ok else f"{label} ({result.status})"


def _draw_panel(ax: object, panel: PanelSpec, series: Mapping[str, Result], letter: str
                ) -> None:
    if panel.band is not None:
        ax.axhspan(*panel.band, color="0.85", alpha=0.6, label="band")
    for value, label in panel.hlines:
        ax.axhline(value, color="0.35", linestyle=":", linewidth=1.0, label=label)
    for value, label in panel.vlines:
        ax.axvline(value, color="0.35", linestyle="-.", linewidth=1.0, label=label)
    for i, (label, result) in enumerate(series.items()):
        for trace in panel.traces:
            if trace.name not in result.values or (trace.first_only and i > 0):
                continue
            text = trace.label if trace.first_only else " ".join(
                x for x in (_series_label(label, result) if len(series) > 1 else "",
                            trace.label) if x) or label
            # one colour per run when runs are compared, so panels read alike
            style: dict[str, str] = {}
            if trace.first_only:
                style["color"] = "k"
            elif len(series) > 1:
                style["color"] = f"C{i}"
            y = np.asarray(result.values[trace.name], float) * trace.scale
            line = "--" if trace.dashed else "-"
            if trace.smooth > 0.0:
                style.setdefault("color", f"C{i}")
                ax.plot(result.time, y, line, linewidth=0.4, alpha=0.2, **style)
                y = moving_average(result.time, y, trace.smooth)
                text = f"{text} ({trace.smooth * 1e3:.0f} ms mean)"
            ax.plot(result.time, y, line, linewidth=1.1 if not trace.smooth else 1.6,
                    label=text, **style)
    ax.set_title(f"({letter}) {panel.title}", fontsize=10)
    ax.set_ylabel(panel.ylabel)
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    if panel.invert_y:
        ax.invert_yaxis()
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")


def overlay(path: Path, title: str, panels: Sequence[PanelSpec],
            series: Mapping[str, Result], columns: int = 2) -> Path:
    """The panels, each with every run of `series` ({label: Result}) that recorded it."""
    fig, axes = _figure(len(panels), columns if len(panels) > 1 else 1)
    for k, (ax, panel) in enumerate(zip(axes, panels, strict=True)):
        _draw_panel(ax, panel, series, "abcdefghij"[k])
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


# ------------------------------------------------------------------------ paper figures
def fig11_uncontrolled(path: Path, series: Mapping[str, Result], body_length: float) -> Path:
    panels = (
        PanelSpec("pitch angle", "theta [deg]", (Trace("vehicle.attitude.theta", scale=DEG),)),
        PanelSpec("pitch rate", "omega_z [deg/s]", (Trace("vehicle.omega.z", scale=DEG),)),
        PanelSpec("angle of attack", "alpha [deg]", (Trace("vehicle.alpha", scale=DEG),)),
        PanelSpec("cavity length", "L [m]", (Trace("cavity.cavity.length"),),
                  hlines=((body_length, "body length"),)),
        PanelSpec("planing (slippage) normal force", "F_y [N]",
                  PLANING_FORCE),
        PanelSpec("planing moment", "M_z [N.m]", PLANING_MOMENT),
    )
    return overlay(path, "Fig. 11: uncontrolled motion (rudders at 0, fixed ventilation)",
                   panels, series)


def fig13_eq59(path: Path, series: Mapping[str, Result], length_ref: float) -> Path:
    panels = (
        PanelSpec("cavity length", "L [m]", (Trace("cavity.cavity.length"),),
                  hlines=((length_ref, "reference"),),
                  band=(length_ref - 0.1, length_ref + 0.1)),
        PanelSpec("ventilation mass flow", "mdot [g/s]",
                  (Trace("cavity.ventilation.mass_flow", scale=1e3),)),
        PanelSpec("speed (Eq. 59)", "V [m/s]", (Trace("speed", "V", first_only=True),)),
        PanelSpec("ambient pressure (Eq. 59)", "p [kPa]",
                  (Trace("ambient_pressure", "p", scale=1e-3, first_only=True),)),
    )
    return overlay(path, "Fig. 13: cavity length under Eq. 59 (band: +-0.1 m)", panels,
                   series)


def fig14_adrc_sine(path: Path, result: Result) -> Path:
    panels = (
        PanelSpec("pitch angle, command and ESO estimate z1", "[deg]", (
            Trace("pitch.theta_ref", "command", DEG, dashed=True),
            Trace("pitch.td.v1", "TD v1", DEG, dashed=True),
            Trace("vehicle.attitude.theta", "theta", DEG),
            Trace("pitch.eso.z1", "z1", DEG, dashed=True))),
        PanelSpec("pitch rate and ESO estimate z2", "[deg/s]", (
            Trace("vehicle.omega.z", "omega_z", DEG),
            Trace("pitch.eso.z2", "z2", DEG, dashed=True))),
        PanelSpec("total disturbance estimate z3", "z3 [rad/s^2]",
                  (Trace("pitch.eso.z3", "z3"),)),
        PanelSpec("horizontal cavitator rudder", "delta_h [deg]",
                  (Trace("vehicle.delta_h", "delta_h", DEG),)),
    )
    return overlay(path, "Fig. 14: ADRC pitch tracking of a sine command, ESO states",
                   panels, {"ADRC": result})


def fig16_fixed_ventilation(path: Path, result: Result, body_length: float,
                            shrink_level: float) -> Path:
    panels = (
        PanelSpec("cavity length vs body length", "L [m]", (Trace("cavity.cavity.length"),),
                  hlines=((body_length, "body length"),
                          (shrink_level, f"{shrink_level / body_length:g} x body")),
                  vlines=((2.5, "2.5 s"),)),
        PanelSpec("depth", "depth, positive down [m]",
                  (Trace("vehicle.depth", "depth"),
                   Trace("depth.depth_ref", "command", dashed=True)), invert_y=True),
        PanelSpec("planing normal force", "F_y [N]", PLANING_FORCE),
        PanelSpec("ventilation mass flow (fixed)", "mdot [g/s]",
                  (Trace("cavity.ventilation.mass_flow", scale=1e3),)),
    )
    return overlay(path, "Fig. 16: depth change with fixed ventilation", panels,
                   {"fixed ventilation": result})


def fig17_depth(path: Path, series: Mapping[str, Result], length_ref: float) -> Path:
    panels = (
        PanelSpec("cavity length", "L [m]", (Trace("cavity.cavity.length"),),
                  hlines=((length_ref, "reference"),),
                  band=(0.9 * length_ref, 1.1 * length_ref)),
        PanelSpec("ventilation mass flow", "mdot [g/s]",
                  (Trace("cavity.ventilation.mass_flow", scale=1e3),)),
        PanelSpec("depth", "depth, positive down [m]",
                  (Trace("vehicle.depth"), Trace("depth.depth_ref", "command", dashed=True,
                                                 first_only=True)), invert_y=True),
        PanelSpec("planing normal force", "F_y [N]", PLANING_FORCE),
        PanelSpec("pitch angle", "theta [deg]", (Trace("vehicle.attitude.theta", scale=DEG),)),
        PanelSpec("planing moment", "M_z [N.m]", PLANING_MOMENT),
    )
    return overlay(path, "Fig. 17: depth change, DQN ventilation, ADRC vs PID pitch "
                   "(band: +-10 % of 1.8 m)", panels, series)


def turn_dive(path: Path, series: Mapping[str, Result]) -> Path:
    panels = (
        PanelSpec("heading", "psi [deg]", (Trace("vehicle.attitude.psi", scale=DEG),
                                           Trace("guidance.heading_command", "command", DEG,
                                                 dashed=True, first_only=True))),
        PanelSpec("depth", "depth, positive down [m]",
                  (Trace("vehicle.depth"), Trace("depth.depth_ref", "command", dashed=True,
                                                 first_only=True)), invert_y=True),
        PanelSpec("vertical rudder", "delta_v [deg]",
                  (Trace("vehicle.delta_v", scale=DEG, smooth=CHATTER_WINDOW_S),)),
        PanelSpec("roll angle", "phi [deg]", (Trace("vehicle.attitude.phi", scale=DEG),)),
        PanelSpec("planing normal force", "F_y [N]", PLANING_FORCE),
        PanelSpec("cavity length", "L [m]", (Trace("cavity.cavity.length"),),
                  band=(0.9 * 1.8, 1.1 * 1.8)),
    )
    return overlay(path, "Beyond the paper: dive and 20 deg turn, ADRC vs PID (band: +-10 % "
                   "of 1.8 m)", panels, series)


def fig12_training(path: Path, rewards: Sequence[float], paper_value: float = 74.0,
                   window: int = 50) -> Path:
    r = np.asarray(rewards, float)
    fig, (ax,) = _figure(1, 1)
    episodes = np.arange(1, r.size + 1)
    ax.plot(episodes, r, color="0.6", linewidth=0.7, label="episode reward")
    if r.size:
        # trailing mean over up to `window` episodes, defined from the first episode on
        sums = np.cumsum(np.concatenate(([0.0], r)))
        lo = np.maximum(0, np.arange(1, r.size + 1) - window)
        mean = (sums[1:] - sums[lo]) / (np.arange(1, r.size + 1) - lo)
        ax.plot(episodes, mean, color="tab:blue", linewidth=1.6,
                label=f"trailing mean of {window} episodes")
    ax.axhline(paper_value, color="tab:red", linestyle=":", label=f"paper: {paper_value:g}")
    ax.set_xlabel("episode")
    ax.set_ylabel("reward (max 100)")
    ax.set_title(f"Fig. 12a: DQN training reward ({r.size} episodes)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def fig12_test(path: Path, rewards: Sequence[float], paper_range: tuple[float, float] = (
        67.0, 74.0)) -> Path:
    r = np.asarray(rewards, float)
    fig, (ax,) = _figure(1, 1)
    ax.bar(np.arange(1, r.size + 1), r, color="tab:blue", label="test episode")
    ax.axhspan(*paper_range, color="tab:red", alpha=0.2, label="paper: 67-74")
    if r.size:
        ax.axhline(float(r.mean()), color="tab:blue", linestyle=":",
                   label=f"mean {r.mean():.1f}")
    ax.set_xlabel("test episode")
    ax.set_ylabel("reward (max 100)")
    ax.set_title(f"Fig. 12b: greedy test episodes of the shipped policy ({r.size})",
                 fontsize=10)
    ax.set_xticks(np.arange(1, r.size + 1))
    ax.grid(True, alpha=0.3, axis="y")
    # below the axes: the bars fill the plot area
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    return _save(fig, path)


def fig10_sweep(csv_path: Path, png_path: Path) -> Path:
    """The sweep plot of fmus.cavity.sweep_plot, moved into place atomically."""
    from fmus.cavity.sweep_plot import plot_sweep

    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{png_path.stem}.", suffix=".png", dir=png_path.parent)
    os.close(fd)
    try:
        plot_sweep(csv_path, Path(tmp))
        os.replace(tmp, png_path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return png_path
