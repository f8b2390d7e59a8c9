"""Reused FMU instances run bit for bit like fresh ones; the study's sensor wiring."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.ensemble.pool import InstancePool
from cosim.ensemble.spec import BUILTIN_STUDIES, merge
from cosim.master import simulate
from cosim.system import load_system, read_toml, resolve_source

STOP = 0.3
STEP = 1e-3
"""the depth scenarios at the 1 ms step (a tenth of the default's macro steps): what is
checked here, the reuse of instances and the sensor's wiring, does not depend on it"""


def _same(a, b) -> list[str]:
    return [n for n in a.values if not np.array_equal(a.values[n], b.values[n],
                                                      equal_nan=True)]


def test_reused_instances_match_fresh_ones_after_other_parameters(fmu_dir: Path) -> None:
    kw = {"fmu_dir": fmu_dir, "stop_time": STOP, "step": STEP}
    fresh = simulate(load_system("depth-dqn-adrc", **kw), progress=False)
    with InstancePool() as pool:
        changed = simulate(load_system("depth-dqn-adrc", overrides={
            "vehicle.mass": 8.0, "pitch.wo": 60.0, "cavity.leakage_gamma": 0.02}, **kw),
            progress=False, instances=pool)
        again = simulate(load_system("depth-dqn-adrc", **kw), progress=False, instances=pool)
        assert pool.instantiated == 6 and pool.reused == 6
    assert fresh.ok and changed.ok and again.ok
    assert _same(fresh, changed)  # the changed case really differs
    assert _same(fresh, again) == []


def test_a_failed_run_frees_its_instances(fmu_dir: Path) -> None:
    kw = {"fmu_dir": fmu_dir, "stop_time": STOP, "step": STEP}
    with InstancePool() as pool:
        bad = simulate(load_system("depth-dqn-adrc", overrides={"vehicle.mass": 0.0}, **kw),
                       progress=False, instances=pool)
        assert not bad.ok
        good = simulate(load_system("depth-dqn-adrc", **kw), progress=False, instances=pool)
        assert good.ok and pool.instantiated == 12 and pool.reused == 0


def test_sensor_at_its_defaults_changes_nothing(fmu_dir: Path) -> None:
    base = read_toml(resolve_source("depth-dqn-adrc"))
    with_sensor = merge(base, read_toml(BUILTIN_STUDIES / "systems" / "sensor.toml"))
    kw = {"fmu_dir": fmu_dir, "stop_time": STOP, "step": STEP}
    direct = simulate(load_system(base, **kw), progress=False)
    sensed = simulate(load_system(with_sensor, **kw), progress=False)
    assert direct.ok and sensed.ok
    assert _same(direct, sensed) == []
    delayed = simulate(load_system(with_sensor, overrides={
        "sensor.delay[3]": 0.005, "sensor.delay[4]": 0.005}, **kw), progress=False)
    assert "vehicle.delta_h" in _same(direct, delayed)
