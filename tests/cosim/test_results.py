"""Result files: FMPy's CSV, the units sidecar, metrics.json, plots."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.master import simulate
from cosim.plots import guess_roles, plan_figures
from cosim.results import Result, read_results
from cosim.system import load_system


@pytest.fixture
def result(chain, fmu_dir) -> Result:
    return simulate(load_system(chain(), fmu_dir=fmu_dir))


def test_csv_is_read_by_fmpy(result, tmp_path):
    path = result.to_csv(tmp_path / "results.csv")
    data = read_csv(str(path))
    assert data.dtype.names == ("time", "source.y", "gain.u", "gain.y", "integ.x")
    np.testing.assert_array_equal(data["time"], result.time)
    for name in result.names:
        np.testing.assert_array_equal(data[name], result[name])  # repr round-trips
    assert path.read_text().splitlines()[0] == '"time","source.y","gain.u","gain.y","integ.x"'
    units = json.loads((tmp_path / "results.units.json").read_text())
    assert units["time"] == "s" and set(units) == {"time", *result.names}
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_fmpy_plot_result_takes_it(result, tmp_path):
    pytest.importorskip("plotly")
    from fmpy.util import plot_result

    data = read_csv(str(result.to_csv(tmp_path / "results.csv")))
    plot_result(data, filename=str(tmp_path / "fmpy.html"))


def test_read_results_round_trip(result, tmp_path):
    back = read_results(result.to_csv(tmp_path / "r.csv"))
    assert back.names == result.names and back.units == result.units
    np.testing.assert_array_equal(back["integ.x"], result["integ.x"])


def test_header_only_csv_of_a_run_without_samples(tmp_path):
    empty = Result(time=np.zeros(0), values={"a.y": np.zeros(0)}, status="error at t=0")
    back = read_results(empty.to_csv(tmp_path / "r.csv"))
    assert back.names == ["a.y"] and len(back) == 0


def test_to_dict_and_structured(result):
    d = result.to_dict()
    assert d["status"] == "ok" and d["time"][:2] == [0.0, 0.01]
    assert json.loads(json.dumps(d))["values"]["gain.y"] == result["gain.y"].tolist()
    assert result.to_structured()["integ.x"][-1] == result["integ.x"][-1]


def test_to_pandas_needs_pandas(result):
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pandas"):
            result.to_pandas()
    else:
        assert list(result.to_pandas().columns) == result.names


def test_write_outputs(result, tmp_path):
    written = result.write_outputs(tmp_path / "out")
    assert {"csv", "units", "metrics", "signals"} <= set(written)
    assert json.loads(written["metrics"].read_text()) == {"status": "ok"}
    assert written["signals"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_panels_follow_the_roles():
    names = ["vehicle.depth", "depth.depth_ref", "vehicle.attitude.theta", "pitch.theta_ref",
             "cavity.cavity.length", "vehicle.planing.force.y", "vehicle.planing.force.z",
             "other.x"]
    roles = guess_roles(names)
    assert roles["depth"] == "vehicle.depth" and roles["pitch_ref"] == "pitch.theta_ref"
    assert roles["planing_force"] == ["vehicle.planing.force.y", "vehicle.planing.force.z"]
    roles["cavity_length_ref"] = 1.8
    figures = plan_figures(names, roles, {"vehicle.attitude.theta": "rad"})
    assert [f.filename for f in figures] == ["depth.png", "attitude.png", "cavity.png",
                                             "planing.png"]
    attitude = figures[1].panels
    assert len(attitude) == 1 and attitude[0].ylabel == "pitch angle [deg]"
    assert attitude[0].scale == pytest.approx(180 / np.pi)
    cavity = figures[2].panels[0]
    assert [line.constant for line in cavity.lines] == [None, 1.8]
    assert len(figures[3].panels[0].lines) == 2  # the force's two components


def test_unknown_columns_get_one_subplot_each():
    figures = plan_figures([f"c.v{i}" for i in range(10)], {})
    assert [f.filename for f in figures] == ["signals.png", "signals_2.png"]
    assert [len(f.panels) for f in figures] == [8, 2]


def test_role_plots_are_written(tmp_path):
    t = np.linspace(0, 1, 11)
    r = Result(time=t, values={"vehicle.depth": t, "depth.depth_ref": np.ones(11),
                               "cavity.cavity.length": 1.8 + 0 * t},
               units={"vehicle.depth": "m"}, name="demo", roles={"cavity_length_ref": 1.8})
    paths = r.plot(tmp_path)
    assert sorted(p.name for p in paths) == ["cavity.png", "depth.png"]
    single = r.plot(tmp_path / "all.png")
    assert single == [tmp_path / "all.png"] and single[0].stat().st_size > 1000


def test_moving_average_reads_the_mean_through_chatter():
    from cosim.plots import CHATTER_WINDOW_S, contact_onsets, moving_average

    k = np.arange(2000)
    t = k * 1e-3
    # 20 Hz impacts, 150 N for a fifth of each 50-sample cycle: mean 30 N
    force = np.where(k % 50 < 10, 150.0, 0.0)
    smooth = moving_average(t, force, CHATTER_WINDOW_S)
    inner = slice(100, -100)
    np.testing.assert_allclose(smooth[inner], 30.0, rtol=1e-12)
    assert contact_onsets(t, force).size == 39  # every cycle but the one starting at t = 0


def test_panel_titles_and_depth_direction_follow_what_the_run_has():
    figures = plan_figures(["vehicle.depth", "vehicle.attitude.theta"],
                           guess_roles(["vehicle.depth", "vehicle.attitude.theta"]))
    depth, attitude = figures[0].panels[0], figures[1].panels[0]
    assert depth.title == "Depth" and depth.invert_y
    assert attitude.title == "Pitch angle"
    with_command = plan_figures(["vehicle.depth", "depth.depth_ref"],
                                guess_roles(["vehicle.depth", "depth.depth_ref"]))
    assert with_command[0].panels[0].title == "Depth vs command"


def test_planing_panel_smooths_names_and_drops_a_flat_component(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from cosim.plots import draw_panel

    names = ["vehicle.planing.force.y", "vehicle.planing.force.z"]
    panel = plan_figures(names, guess_roles(names))[0].panels[0]
    assert [line.label for line in panel.lines] == ["planing force (body y)",
                                                    "planing force (body z)"]
    assert all(line.smooth > 0 for line in panel.lines)
    t = np.arange(0.0, 1.0, 1e-3)
    data = {names[0]: np.where((t * 20.0) % 1.0 < 0.2, 150.0, 0.0), names[1]: 0.0 * t}
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    draw_panel(ax, panel, t, data.__getitem__)
    assert "planing force (body z) zero throughout" in ax.get_title()
    labels = ax.get_legend_handles_labels()[1]
    assert labels[0] == "planing force (body y) (50 ms mean)"
    assert labels[1].startswith("contact starts")
