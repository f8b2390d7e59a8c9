"""The sensor law: delay, noise, bias, quantisation; reproducible noise; its FMU."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmus.controllers.sensor import BLOCK, Sensor, SensorParams


def _run(params: SensorParams, u: np.ndarray, h: float = 1e-3) -> np.ndarray:
    law = Sensor(params)
    law.reset(u[0])
    return np.array([law.sample(k * h, u[k]) for k in range(len(u))])


def _ramp(n: int = 50, channels: int = 4) -> np.ndarray:
    return np.arange(n, dtype=float)[:, None] * np.arange(1, channels + 1)[None, :]


def test_defaults_pass_the_signals_through() -> None:
    u = np.sin(np.linspace(0, 3, 40))[:, None] * np.ones(4)
    assert np.array_equal(_run(SensorParams(), u), u)


def test_delay_in_whole_samples_per_channel() -> None:
    u = _ramp()
    y = _run(SensorParams(delay=(0.0, 1e-3, 5e-3, 2.5e-3)), u)
    assert np.array_equal(y[:, 0], u[:, 0])
    assert np.array_equal(y[1:, 1], u[:-1, 1]) and y[0, 1] == u[0, 1]
    assert np.array_equal(y[5:, 2], u[:-5, 2]) and np.all(y[:5, 2] == u[0, 2])
    # 2.5 ms at 1 ms sampling: the newest sample at or before t - 2.5 ms, 3 samples back
    assert np.array_equal(y[3:, 3], u[:-3, 3])


def test_bias_and_quantisation() -> None:
    u = np.full((5, 4), 0.26)
    y = _run(SensorParams(bias=(0.1, 0.0, -0.3, 0.0), quantum=(0.0, 0.1, 0.0, 0.25)), u)
    assert np.allclose(y[0], [0.36, 0.3, -0.04, 0.25])


def test_noise_has_its_standard_deviation_and_is_reproducible() -> None:
    n = 3 * BLOCK + 17
    u = np.zeros((n, 4))
    p = SensorParams(noise_std=(0.0, 0.01, 1.0, 2.0), seed=4)
    a, b = _run(p, u), _run(p, u)
    assert np.array_equal(a, b)
    assert np.all(a[:, 0] == 0.0)
    assert np.allclose(a[:, 1:].std(axis=0), [0.01, 1.0, 2.0], rtol=0.05)
    # white: no correlation between successive samples, nor between channels
    assert abs(np.corrcoef(a[1:, 2], a[:-1, 2])[0, 1]) < 0.06
    assert abs(np.corrcoef(a[:, 2], a[:, 3])[0, 1]) < 0.06
    other = _run(SensorParams(noise_std=p.noise_std, seed=5), u)
    assert not np.array_equal(a, other)


def test_state_restores_the_same_continuation() -> None:
    u = _ramp(3000)
    p = SensorParams(delay=(0.0, 3e-3, 0.0, 1e-3), noise_std=(0.1,) * 4, seed=1)
    law = Sensor(p)
    law.reset(u[0])
    for k in range(1500):
        law.sample(k * 1e-3, u[k])
    state = law.get_state()
    rest = [law.sample(k * 1e-3, u[k]).copy() for k in range(1500, 3000)]
    other = Sensor(p)
    other.set_state(state)
    again = [other.sample(k * 1e-3, u[k]).copy() for k in range(1500, 3000)]
    assert np.array_equal(np.array(rest), np.array(again))


@pytest.mark.parametrize("bad", [{"delay": (-1e-3, 0, 0, 0)}, {"noise_std": (0, 0, -1, 0)},
                                 {"quantum": (0, 0, 0, np.nan)}, {"bias": (0.0,) * 3}])
def test_bad_parameters_are_refused(bad: dict) -> None:
    with pytest.raises(ValueError):
        Sensor(SensorParams(**bad))


def test_fmu_delays_and_biases_like_the_law(fmu_dir: Path) -> None:
    from cosim.slave import initialize, open_slave

    slave = open_slave(fmu_dir / "Sensor.fmu")
    try:
        initialize(slave, 0.0, 1.0, {"delay[2]": 2e-3, "bias[3]": 0.5, "seed": 3})
        ys = []
        for k in range(6):
            slave.set({f"u[{c}]": float(k * c) for c in range(1, 5)})
            slave.fmu.doStep(k * 1e-3, 1e-3)
            ys.append([slave.get(f"y[{c}]") for c in range(1, 5)])
        y = np.array(ys)
        assert np.array_equal(y[:, 0], np.arange(6.0))
        assert np.array_equal(y[2:, 1], 2.0 * np.arange(4.0))
        assert np.allclose(y[:, 2], 3.0 * np.arange(6.0) + 0.5)
    finally:
        slave.free()
