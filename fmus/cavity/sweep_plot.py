"""Plot of the Fig. 10 sweep (numerics in sweep.py): cavity length against depth and
against speed, slice model and Savchenko's correlation at the same sigma_c."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)

from .sweep import DEPTH_SWEEP_SPEED, SPEED_SWEEP_DEPTH  # noqa: E402


def _read(csv_path: Path) -> list[dict[str, str]]:
    with Path(csv_path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def plot_sweep(csv_path: Path, png_path: Path) -> Path:
    """Draw the two panels of Fig. 10 from the sweep CSV into `png_path`."""
    rows = _read(csv_path)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    panels = (
        (axes[0], "depth_m", "speed_m_s", DEPTH_SWEEP_SPEED, "depth (m)",
         f"(a) V = {DEPTH_SWEEP_SPEED:g} m/s"),
        (axes[1], "speed_m_s", "depth_m", SPEED_SWEEP_DEPTH, "speed (m/s)",
         f"(b) depth = {SPEED_SWEEP_DEPTH:g} m"),
    )
    styles = {"natural": ("tab:blue", "o"), "ventilated": ("tab:red", "s")}
    for ax, x_key, fixed_key, fixed, x_label, title in panels:
        for case, (colour, marker) in styles.items():
            # Keyed by x: the point (5 m, 70 m/s) belongs to both sweeps.
            by_x = {float(r[x_key]): r for r in rows
                    if r["case"] == case and float(r[fixed_key]) == fixed}
            sel = [by_x[k] for k in sorted(by_x)]
            x = [float(r[x_key]) for r in sel]
            ax.plot(x, [float(r["cavity_length_m"]) for r in sel], color=colour, marker=marker,
                    ms=4, label=f"slice model, {case}")
            ax.plot(x, [float(r["savchenko_length_m"]) for r in sel], color=colour, ls="--",
                    label=f"Savchenko, {case}")
        ax.set_xlabel(x_label)
        ax.set_ylabel("cavity length (m)")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, dpi=120)
    plt.close(fig)
    return png_path


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(plot_sweep(Path(sys.argv[1]), Path(sys.argv[2])))
