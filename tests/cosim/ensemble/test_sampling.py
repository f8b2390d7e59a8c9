"""Specs and case draws: checked fields, reproducible and prefix-stable draws."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.ensemble.results import pareto_front, wilson_interval
from cosim.ensemble.sampling import draw_values, make_cases
from cosim.ensemble.spec import Parameter, SpecError, load_spec, study_names

from .conftest import write_chain_spec

NOMINAL = {"chain": {"gain.k": 3.0}}


def test_cases_are_reproducible_and_prefix_stable(chain_spec: Path) -> None:
    spec = load_spec(chain_spec)
    a = make_cases(spec, 50, nominal=NOMINAL)
    b = make_cases(spec, 50, nominal=NOMINAL)
    short = make_cases(spec, 7, nominal=NOMINAL)
    assert [c.overrides for c in a] == [c.overrides for c in b]
    assert [c.overrides for c in short] == [c.overrides for c in a[:7]]
    other = make_cases(spec, 50, seed=12, nominal=NOMINAL)
    assert [c.overrides for c in other] != [c.overrides for c in a]


def test_distributions_respect_their_bounds(chain_spec: Path) -> None:
    cases = make_cases(load_spec(chain_spec), 400, nominal=NOMINAL)
    k = np.array([c.overrides["gain.k"] for c in cases])
    assert 0.8 * 3.0 <= k.min() and k.max() <= 1.2 * 3.0
    assert np.isclose(k.mean(), 3.0, atol=0.05)
    assert {c.overrides["source.amplitude"] for c in cases} == {1.0, 2.0, 4.0}
    offset = np.array([c.values["offset"] for c in cases])
    assert offset.min() >= 0.0 and offset.max() <= 2.0
    assert np.isclose(np.median(offset), 1.0, atol=0.1)


def test_normal_and_weighted_choice() -> None:
    u = np.random.default_rng(0).random(20000)
    x = np.array(draw_values(Parameter("x", ("a.b",), "normal", {"mean": 2.0, "std": 0.5}), u))
    assert abs(x.mean() - 2.0) < 0.02 and abs(x.std() - 0.5) < 0.02
    c = draw_values(Parameter("c", ("a.b",), "choice",
                              {"values": ["p", "q"], "weights": [3, 1]}), u)
    assert abs(c.count("p") / len(c) - 0.75) < 0.02


def test_grid_and_systems_enumerate_draw_by_draw(tmp_path: Path) -> None:
    spec_path = write_chain_spec(tmp_path)
    text = spec_path.read_text().replace(
        'source = "chain.toml"\n',
        'source = "chain.toml"\n[system.grid]\n"integ.x0" = [0.0, 1.0]\n', 1)
    text += '\n[[system]]\nlabel = "twin"\nsource = "chain.toml"\n'
    spec_path.write_text(text)
    spec = load_spec(spec_path)
    cases = make_cases(spec, 7, nominal={"chain": {"gain.k": 3.0}, "twin": {"gain.k": 3.0}})
    assert [(c.draw, c.system) for c in cases] == [
        (0, "chain"), (0, "chain"), (0, "twin"), (1, "chain"), (1, "chain"), (1, "twin"),
        (2, "chain")]
    assert [c.values.get("integ.x0") for c in cases[:3]] == [0.0, 1.0, None]
    # the systems of one draw see the same perturbation
    assert cases[0].overrides["gain.k"] == cases[2].overrides["gain.k"]


def test_bad_specs_are_refused_with_every_problem(tmp_path: Path) -> None:
    spec_path = write_chain_spec(tmp_path, extra='\n[parameters.bad]\ndistribution = "beta"\n'
                                 '[parameters.worse]\ndistribution = "uniform"\nlow = 2\n'
                                 'high = 1\ntargets = ["source.offset"]\n')
    with pytest.raises(SpecError) as err:
        load_spec(spec_path)
    assert "beta" in str(err.value) and "low must be below high" in str(err.value)
    text = spec_path.read_text().replace('label = "chain"', 'label = "chain"\ngrdi = 1', 1)
    spec_path.write_text(text.replace("seed = 11", "seed = 11\nstoptime = 2", 1))
    with pytest.raises(SpecError) as err:
        load_spec(spec_path)
    assert "unknown key 'grdi'" in str(err.value) and "stoptime: unknown key" in str(err.value)
    with pytest.raises(SpecError, match="no such ensemble spec"):
        load_spec("no-such-study")


def test_builtin_studies_load() -> None:
    assert {"robustness", "pitch-controllers"} <= set(study_names())
    for name in study_names():
        spec = load_spec(name)
        assert spec.systems and spec.metrics


def test_wilson_interval_and_pareto_front() -> None:
    lo, hi = wilson_interval(8, 10)
    assert 0.49 < lo < 0.50 and 0.94 < hi < 0.95  # the textbook 0.490-0.943
    assert wilson_interval(0, 0) == (0.0, 1.0)
    points = [(1.0, 5.0, 0), (2.0, 3.0, 1), (3.0, 4.0, 2), (4.0, 1.0, 3), (2.5, 3.0, 4)]
    assert pareto_front(points) == [0, 1, 3]
