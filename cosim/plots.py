"""The paper's panels as PNGs: depth, attitude, cavity, planing (whatever is recorded).

Which variable goes in which panel comes from the roles of the system's `[metrics]` table
(see cosim.metrics.ROLES) or, for a bare CSV, from the names (`guess_roles`). Deciding the
figures (`plan_figures`, pure) is kept apart from drawing them (`render`, matplotlib's Agg
canvas, no pyplot state, so it runs headless and leaves the caller's backend alone).
Columns that fill no role are plotted one subplot each when no role is found at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write

MAX_SUBPLOTS = 8
MAX_GENERIC_COLUMNS = 64
_ANGLE_ROLES = ("pitch", "pitch_ref", "rudder", "heading", "heading_ref", "heading_rudder",
                "roll")
CHATTER_WINDOW_S = 0.05
"""Moving-average window drawn over contact forces, s: about one tail-slap cycle (19 Hz),
so that the mean force reads through the chatter; the raw trace stays behind it."""

READABLE = {
    "vehicle.depth": "depth", "depth.depth_ref": "depth command",
    "vehicle.attitude.theta": "pitch", "pitch.theta_ref": "pitch command",
    "vehicle.delta_h": "rudder", "vehicle.planing.force.y": "planing force (body y)",
    "vehicle.planing.force.z": "planing force (body z)",
    "vehicle.planing.moment.z": "planing moment (body z)",
    "vehicle.planing.moment.y": "planing moment (body y)",
    "cavity.cavity.length": "cavity length", "cavity.ventilation.mass_flow": "injected air",
    "vehicle.speed": "speed",
}


def readable_name(name: str) -> str:
    """A label a reader understands: the known signals by their meaning, the rest as
    'component: variable' with spaces for the dots."""
    if name in READABLE:
        return READABLE[name]
    component, _, rest = name.partition(".")
    return f"{component}: {rest.replace('.', ' ')}" if rest else name


def moving_average(time: np.ndarray, values: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average over `window` seconds (uniform samples assumed; shorter at
    the ends)."""
    values = np.asarray(values, dtype=float)
    if values.size < 3 or window <= 0.0:
        return values.copy()
    dt = float(np.median(np.diff(time))) if time.size > 1 else window
    n = max(1, int(round(window / dt)))
    if n < 2:
        return values.copy()
    kernel = np.ones(n)
    total = np.convolve(values, kernel, mode="same")
    count = np.convolve(np.ones(values.size), kernel, mode="same")
    return total / count


def contact_onsets(time: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Times at which a contact force rises from zero: the start of each impact."""
    f = np.abs(np.asarray(force, dtype=float))
    touching = f > 0.0
    starts = np.nonzero(touching[1:] & ~touching[:-1])[0] + 1
    return np.asarray(time)[starts]


@dataclass(frozen=True)
class Line:
    label: str
    name: str | None = None        # recorded variable, or None for a constant
    constant: float | None = None
    dashed: bool = False
    smooth: float = 0.0            # > 0: moving average over that window, raw trace behind


@dataclass(frozen=True)
class Panel:
    title: str
    ylabel: str
    lines: tuple[Line, ...]
    scale: float = 1.0             # rad -> deg for the angle panels
    invert_y: bool = False         # depth is positive down: drawn downward
    mark_contacts: bool = False    # ticks where a contact force starts


@dataclass(frozen=True)
class FigurePlan:
    filename: str
    title: str
    panels: tuple[Panel, ...]


# figure file -> (title, panels: (title, y label, unit, [(role, label, dashed)])); a title
# "A|B" reads A alone and "A B" when the panel has its reference line
GROUPS: tuple[tuple[str, str, tuple[tuple[str, str, str, tuple[tuple[str, str, bool], ...]],
                                    ...]], ...] = (
    ("depth.png", "Depth", (
        ("Depth| vs command", "depth (positive down)", "m", (("depth", "depth", False),
                                                             ("depth_ref", "command", True))),)),
    ("attitude.png", "Attitude", (
        ("Pitch angle| and command", "pitch angle", "rad", (("pitch", "theta", False),
                                                            ("pitch_ref", "command", True))),
        ("Horizontal rudder", "rudder angle", "rad", (("rudder", "delta_h", False),)))),
    ("cavity.png", "Cavity", (
        ("Cavity length| vs reference", "cavity length", "m",
         (("cavity_length", "length", False), ("cavity_length_ref", "reference", True))),
        ("Ventilation", "mass flow", "kg/s", (("mass_flow", "injected air", False),)))),
    ("heading.png", "Heading and roll", (
        ("Heading| vs command", "heading", "rad", (("heading", "psi", False),
                                                   ("heading_ref", "command", True))),
        ("Vertical rudder", "rudder angle", "rad", (("heading_rudder", "delta_v", False),)),
        ("Roll angle", "roll angle", "rad", (("roll", "phi", False),)))),
    ("planing.png", "Planing", (
        ("Planing force", "force", "N", (("planing_force", "", False),)),
        ("Planing moment", "moment", "N.m", (("planing_moment", "", False),)))),
)
_CHATTERING_ROLES = ("planing_force", "planing_moment")

# role -> name suffixes to look for in a CSV without roles, best first
GUESSES: dict[str, tuple[str, ...]] = {
    "depth": ("vehicle.depth", "depth"),
    "depth_ref": ("depth.depth_ref", "depth_ref", "depth_command"),
    "pitch": ("vehicle.attitude.theta", "attitude.theta"),
    "pitch_ref": ("pitch.theta_ref", "theta_ref"),
    "rudder": ("vehicle.delta_h", "delta_h"),
    "cavity_length": ("cavity.cavity.length", "cavity.length"),
    "cavity_length_ref": ("ventilation.cavity.length_ref", "cavity.length_ref"),
    "mass_flow": ("cavity.ventilation.mass_flow", "ventilation.mass_flow"),
    "heading": ("vehicle.attitude.psi", "attitude.psi"),
    "heading_ref": ("guidance.heading_command", "heading_command"),
    "heading_rudder": ("vehicle.delta_v", "delta_v"),
    "roll": ("vehicle.attitude.phi", "attitude.phi"),
}
LIST_GUESSES: dict[str, tuple[str, ...]] = {
    "position": ("vehicle.position.x", "vehicle.position.y", "vehicle.position.z"),
    "planing_force": ("planing.force.y", "planing.force.z"),
    "planing_moment": ("planing.moment.y", "planing.moment.z"),
}


def _find(names: Sequence[str], suffix: str) -> str | None:
    for n in names:
        if n == suffix:
            return n
    for n in names:
        if n.endswith("." + suffix):
            return n
    return None


def guess_roles(names: Sequence[str]) -> dict[str, Any]:
    """Roles from variable names alone (the scenarios' names, or any '...suffix')."""
    roles: dict[str, Any] = {}
    for role, suffixes in GUESSES.items():
        for suffix in suffixes:
            found = _find(names, suffix)
            if found is not None:
                roles[role] = found
                break
    for role, suffixes in LIST_GUESSES.items():
        found = [n for n in (_find(names, s) for s in suffixes) if n is not None]
        if found:
            roles[role] = found
    return roles


def plan_figures(names: Sequence[str], roles: dict[str, Any],
                 units: dict[str, str] | None = None) -> list[FigurePlan]:
    """The figures to draw for these recorded names: role panels, else one per column."""
    units = units or {}
    present = set(names)
    figures: list[FigurePlan] = []
    for filename, title, panel_specs in GROUPS:
        panels: list[Panel] = []
        for panel_title, quantity, unit, line_specs in panel_specs:
            lines: list[Line] = []
            chatter = False
            for i, (role, label, dashed) in enumerate(line_specs):
                value = roles.get(role)
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    if i > 0:  # a number only makes sense as a reference line
                        lines.append(Line(label=label, constant=float(value), dashed=True))
                    continue
                chatter = chatter or role in _CHATTERING_ROLES
                for n in ([value] if isinstance(value, str) else value or []):
                    if n in present:
                        lines.append(Line(label=label or readable_name(n), name=n,
                                          dashed=dashed,
                                          smooth=CHATTER_WINDOW_S if chatter else 0.0))
                if i == 0 and not lines:
                    break  # no primary signal: no panel
            if not lines or lines[0].name is None:
                continue
            scale, shown_unit = 1.0, unit
            if unit == "rad" and all(units.get(x.name, "rad") in ("rad", "")
                                     for x in lines if x.name):
                scale, shown_unit = 180.0 / math.pi, "deg"
            alone, _, with_reference = panel_title.partition("|")
            shown = alone + with_reference if len(lines) > 1 and with_reference else alone
            panels.append(Panel(title=shown, ylabel=f"{quantity} [{shown_unit}]",
                                lines=tuple(lines), scale=scale,
                                invert_y=filename == "depth.png", mark_contacts=chatter))
        if panels:
            figures.append(FigurePlan(filename=filename, title=title, panels=tuple(panels)))
    if figures:
        return figures
    return generic_figures(names, units)


def generic_figures(names: Sequence[str], units: dict[str, str] | None = None
                    ) -> list[FigurePlan]:
    """One subplot per column, MAX_SUBPLOTS per figure: signals.png, signals_2.png, ..."""
    units = units or {}
    chosen = list(names)[:MAX_GENERIC_COLUMNS]
    figures = []
    for page, first in enumerate(range(0, len(chosen), MAX_SUBPLOTS)):
        panels = tuple(
            Panel(title=n, ylabel=f"[{units[n]}]" if units.get(n) else "",
                  lines=(Line(label=n, name=n),))
            for n in chosen[first:first + MAX_SUBPLOTS])
        filename = "signals.png" if page == 0 else f"signals_{page + 1}.png"
        figures.append(FigurePlan(filename=filename, title="Signals", panels=panels))
    return figures


def render(plan: FigurePlan | Sequence[Panel], time: np.ndarray,
           get: Callable[[str], np.ndarray], path: str | Path, title: str = "") -> Path:
    """Draw the panels (stacked, shared time axis) into a PNG at `path`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = plan.panels if isinstance(plan, FigurePlan) else tuple(plan)
    fig = Figure(figsize=(8.0, 2.3 * len(panels) + 0.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, panel in zip(axes, panels, strict=True):
        draw_panel(ax, panel, time, get)
        if panel.invert_y:
            ax.invert_yaxis()
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=11)
    return atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110),
                        binary=True)


def draw_panel(ax: Any, panel: Panel, time: np.ndarray,
               get: Callable[[str], np.ndarray], color: str | None = None,
               prefix: str = "") -> None:
    """One panel's lines on `ax`: chattering ones as a moving average over a faint raw
    trace, with their contact onsets ticked; lines that stay exactly zero while another
    line of the panel does not are left out and named in the title. `color` and `prefix`
    serve overlays of several runs (one colour and label prefix per run)."""
    traces = [(line, np.asarray(get(line.name), float) * panel.scale)
              for line in panel.lines if line.name is not None]
    nonzero = [line for line, y in traces if np.any(y != 0.0)]
    zero = [line.label for line, y in traces if not np.any(y != 0.0)] if nonzero else []
    for k, (line, y) in enumerate(traces):
        if line.label in zero:
            continue
        style = "--" if line.dashed else "-"
        label = f"{prefix}{line.label}"
        c = color if color is not None else f"C{k}"
        if line.smooth > 0.0:
            ax.plot(time, y, style, color=c, linewidth=0.5, alpha=0.25)
            ax.plot(time, moving_average(time, y, line.smooth), style, color=c,
                    linewidth=1.6, label=f"{label} ({line.smooth * 1e3:.0f} ms mean)")
            if panel.mark_contacts:
                onsets = contact_onsets(time, y)
                if onsets.size:
                    ax.plot(onsets, np.zeros_like(onsets), "|", color=c, markersize=6,
                            alpha=0.6, label=f"{prefix}contact starts ({onsets.size})")
        else:
            ax.plot(time, y, style, color=c, label=label, linewidth=1.2)
    for line in panel.lines:
        if line.name is None and line.constant is not None:
            ax.axhline(line.constant * panel.scale, linestyle="--" if line.dashed else "-",
                       color="0.4", label=line.label, linewidth=1.0)
    zero_note = f" ({' and '.join(zero)} zero throughout)" if zero else ""
    ax.set_title(panel.title + zero_note, fontsize=10)
    ax.set_ylabel(panel.ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0] and (len(ax.get_legend_handles_labels()[0]) > 1
                                              or prefix):
        ax.legend(fontsize=8, loc="best")


def render_trajectory(time: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                      path: str | Path, title: str = "") -> Path:
    """The path of the vehicle in 3-D: launch x forward, z to starboard, depth (-y) down,
    with its start and end marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    depth = -np.asarray(y, float)
    ax.plot(x, z, depth, linewidth=1.5, label="path of the centre of mass")
    ax.scatter([x[0]], [z[0]], [depth[0]], color="g", label=f"t = {time[0]:g} s")
    ax.scatter([x[-1]], [z[-1]], [depth[-1]], color="r", label=f"t = {time[-1]:g} s")
    ax.set_xlabel("x (launch, forward) [m]")
    ax.set_ylabel("z (starboard) [m]")
    ax.set_zlabel("depth [m]")
    ax.invert_zaxis()
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=11)
    return atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110),
                        binary=True)


def plot_result(result: Any, path_or_dir: str | Path, title: str | None = None) -> list[Path]:
    """Plot a Result: a folder gets one PNG per figure, a `.png` path gets one figure."""
    names = list(result.values)
    roles = {**guess_roles(names), **result.roles}
    figures = plan_figures(names, roles, result.units)
    if title is None:
        title = result.name if result.ok else f"{result.name}: {result.status}"
    dest = Path(path_or_dir)
    if not figures:
        return []
    if dest.suffix.lower() == ".png":
        panels = [p for f in figures for p in f.panels]
        return [render(panels, result.time, result.__getitem__, dest, title)]
    dest.mkdir(parents=True, exist_ok=True)
    paths = [render(f, result.time, result.__getitem__, dest / f.filename,
                    f"{title} - {f.title}" if title else f.title) for f in figures]
    position = roles.get("position")
    if (isinstance(position, list) and len(position) == 3
            and all(n in result.values for n in position)
            and np.ptp(np.asarray(result[position[2]], float)) > 0.0):
        # only a path that leaves the vertical plane needs the third dimension
        paths.append(render_trajectory(result.time, *(result[n] for n in position),
                                       dest / "trajectory.png",
                                       f"{title} - trajectory" if title else "trajectory"))
    return paths
