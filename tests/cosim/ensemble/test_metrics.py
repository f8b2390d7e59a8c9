"""The metrics the ensembles add: windowed planing peak, depth tracking error, STAT(VAR)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("distributed")

from cosim.ensemble.worker import extra_metrics  # noqa: E402
from cosim.results import Result  # noqa: E402


def _result() -> Result:
    t = np.linspace(0.0, 3.0, 301)
    fy = np.where(t < 0.5, 300.0, 40.0) + 10.0 * np.sin(7 * t)
    fz = np.full_like(t, 30.0)
    depth = np.minimum(t, 2.0)
    return Result(time=t, values={"f.y": fy, "f.z": fz, "d": depth, "ref": np.full_like(t, 2.0)},
                  roles={"planing_force": ["f.y", "f.z"], "depth": "d", "depth_ref": "ref"})


def test_planing_peak_after_the_first_second_leaves_the_start_out() -> None:
    r = _result()
    m = extra_metrics(r)
    late = r.time >= 1.0
    want = np.max(np.hypot(r.values["f.y"][late], r.values["f.z"][late]))
    assert m["planing_force_peak_after_1s_N"] == pytest.approx(want)
    assert m["planing_force_peak_after_1s_N"] < 60.0 < r.metrics()["planing_force_peak_N"]


def test_depth_mean_abs_error_and_signal_statistics() -> None:
    r = _result()
    m = extra_metrics(r, ["max(d)", "final(d)", "maxabs(f.y)", "mean(ref)", "max(nothing)"])
    assert m["depth_mean_abs_error_m"] == pytest.approx(np.mean(2.0 - r.values["d"]))
    assert m["max(d)"] == 2.0 and m["final(d)"] == 2.0 and m["mean(ref)"] == 2.0
    assert m["maxabs(f.y)"] == pytest.approx(np.max(np.abs(r.values["f.y"])))
    assert m["max(nothing)"] is None
