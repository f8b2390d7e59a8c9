"""Fig. 10 sweep: the CSV, its trends, agreement with the closed forms, and the plot."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from fmus.cavity import correlations as c
from fmus.cavity import steady
from fmus.cavity.model import CavityParams
from fmus.cavity.sweep import COLUMNS, SWEEP_DT, VENTILATION, run_sweep, steady_run
from fmus.cavity.sweep_plot import plot_sweep


@pytest.fixture(scope="module")
def sweep_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_sweep(tmp_path_factory.mktemp("sweep"))


@pytest.fixture(scope="module")
def rows(sweep_csv: Path) -> list[dict[str, str]]:
    with sweep_csv.open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == COLUMNS
        return list(reader)


def _series(rows, case: str, key: str, fixed_key: str, fixed: float) -> tuple[np.ndarray, ...]:
    sel = {float(r[key]): r for r in rows if r["case"] == case and float(r[fixed_key]) == fixed}
    xs = np.array(sorted(sel))
    get = lambda name: np.array([float(sel[x][name]) for x in xs])  # noqa: E731
    return xs, get("cavity_length_m"), get("sigma"), get("savchenko_length_m")


def test_columns_and_coverage(sweep_csv: Path, rows) -> None:
    assert sweep_csv.name == "cavity_sweep.csv"
    assert COLUMNS[:6] == ("depth_m", "speed_m_s", "cavity_length_m", "cavity_diameter_m",
                           "sigma", "savchenko_length_m")
    assert {r["case"] for r in rows} == {"natural", "ventilated"}
    depths = {float(r["depth_m"]) for r in rows if float(r["speed_m_s"]) == 70.0}
    speeds = {float(r["speed_m_s"]) for r in rows if float(r["depth_m"]) == 5.0}
    assert min(depths) == 0.0 and max(depths) == 20.0 and len(depths) >= 11
    assert min(speeds) == 55.0 and max(speeds) == 85.0 and len(speeds) >= 7


@pytest.mark.parametrize("case", ["natural", "ventilated"])
def test_fig10_trends(rows, case: str) -> None:
    _, by_depth, _, sav_depth = _series(rows, case, "depth_m", "speed_m_s", 70.0)
    _, by_speed, _, sav_speed = _series(rows, case, "speed_m_s", "depth_m", 5.0)
    assert np.all(np.diff(by_depth) < 0) and np.all(np.diff(sav_depth) < 0)
    assert np.all(np.diff(by_speed) > 0) and np.all(np.diff(sav_speed) > 0)


def test_natural_rows_match_vapour_sigma_and_slice_closed_form(rows) -> None:
    depths, lengths, sigmas, savchenko = _series(rows, "natural", "depth_m", "speed_m_s", 70.0)
    sigma_v = (101000 + 9810 * depths - 2450) / (0.5 * 1000 * 70**2)
    np.testing.assert_allclose(sigmas, sigma_v, rtol=1e-5)
    np.testing.assert_allclose(lengths, [c.icsep_length(s) for s in sigma_v], rtol=5e-3)
    np.testing.assert_allclose(savchenko, [c.savchenko_length(s) for s in sigma_v], rtol=1e-5)
    # Slice model vs Savchenko: within 3 % at sigma <= 0.042, up to 23 % at sigma = 0.12.
    ratio = lengths / savchenko
    assert abs(ratio[0] - 1) < 0.03 and ratio.max() < 1.25


def test_ventilated_rows_match_the_steady_relations(rows) -> None:
    params = CavityParams()
    depths, lengths, _, _ = _series(rows, "ventilated", "depth_m", "speed_m_s", 70.0)
    expected = [steady.steady_length_for_mass_flow(VENTILATION, d, 70.0, params) for d in depths]
    np.testing.assert_allclose(lengths, expected, rtol=5e-3)
    five = lengths[list(depths).index(5.0)]
    assert five == pytest.approx(1.8, rel=0.02)  # VENTILATION was chosen to hold ~1.8 m here


@pytest.mark.parametrize("depth,mdot", [(5.0, 0.0), (20.0, VENTILATION)])
def test_coarse_sweep_step_agrees_with_the_default_step(depth: float, mdot: float) -> None:
    fine = steady_run(depth, 70.0, mdot, CavityParams(), rel_tol=1e-4)
    coarse = steady_run(depth, 70.0, mdot, CavityParams(dt=SWEEP_DT), rel_tol=1e-4)
    # dt = 1e-3 puts slices 7 cm apart: the closure interpolation and the sampled maximum
    # section lose up to 0.4 % on the shortest (0.56 m) cavities.
    assert coarse[0] == pytest.approx(fine[0], rel=4e-3)
    assert coarse[1] == pytest.approx(fine[1], rel=4e-3)


def test_plot(sweep_csv: Path, tmp_path: Path) -> None:
    png = plot_sweep(sweep_csv, tmp_path / "fig10.png")
    assert png.exists() and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
