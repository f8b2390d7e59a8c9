"""The torch-free DQN policy: forward pass against torch, file checks, greedy action, hold."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.controllers.dqn_policy import REQUIRED, DqnPolicy

torch = pytest.importorskip("torch")

from cosim.rl.train_dqn import QNetwork, export_policy  # noqa: E402

LEVELS = np.array([0.0, 1e-3, 4.5e-3, 20e-3, 90e-3, 0.4])
OFFSET = np.array([12.5, 70.0, 1.8])
SCALE = np.array([12.5, 15.0, 0.36])


def _export(path, net=None, **kw):
    torch.manual_seed(0)
    net = net or QNetwork(3, len(LEVELS))
    args = dict(obs_offset=OFFSET, obs_scale=SCALE, levels=LEVELS, decision_interval=0.05,
                length_ref=1.8, metadata={"seed": 0})
    args.update(kw)
    return net, export_policy(net, path, **args)


def _rewrite(src, dst, **changes):
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    np.savez(dst, **arrays)
    return dst


@pytest.fixture()
def exported(tmp_path):
    return _export(tmp_path / "policy.npz")


def test_forward_pass_matches_torch(exported):
    net, path = exported
    policy = DqnPolicy.load(path)
    obs = np.random.default_rng(1).normal(size=(500, 3)) * 2.0
    with torch.no_grad():
        expected = net(torch.from_numpy(obs.astype(np.float32))).numpy()
    np.testing.assert_allclose(policy.q_values(obs), expected, rtol=0, atol=1e-6)
    assert policy.q_values(obs[0]).shape == (6,)
    assert policy.metadata == {"seed": 0}


def test_act_takes_the_argmax_of_the_normalised_state(exported):
    net, path = exported
    policy = DqnPolicy.load(path)
    rng = np.random.default_rng(2)
    for depth, speed, length in zip(rng.uniform(0, 25, 50), rng.uniform(55, 85, 50),
                                    rng.uniform(1.0, 2.6, 50), strict=True):
        obs = (np.array([depth, speed, length]) - OFFSET) / SCALE
        with torch.no_grad():
            best = int(net(torch.tensor(obs, dtype=torch.float32)[None]).argmax())
        index, flow = policy.act(depth, speed, length)
        assert index == best and flow == LEVELS[best]


def test_float64_export_is_exact(tmp_path):
    net, path = _export(tmp_path / "p64.npz", dtype=np.float64)
    policy = DqnPolicy.load(path)
    obs = np.random.default_rng(3).normal(size=(20, 3))
    with torch.no_grad():
        expected = net.double()(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(policy.q_values(obs), expected, rtol=1e-12, atol=1e-12)


def test_step_holds_each_decision_for_the_interval(exported):
    policy = DqnPolicy.load(exported[1])
    assert policy.action == -1 and policy.mass_flow == 0.0
    calls = []
    real_decide = policy.decide

    def counting(**kw):
        calls.append(kw)
        return real_decide(**kw)

    policy.decide = counting
    for _ in range(50):  # 0.5 s at 10 ms: decisions at 0, 0.05, ..., 0.45 s
        policy.step(0.01, depth=5.0, speed=70.0, cavity_length=1.8, cavity_length_ref=1.8)
    assert len(calls) == 10
    state = policy.get_state()
    flow = policy.mass_flow
    policy.reset()
    policy.set_state(state)
    assert policy.mass_flow == flow and policy.time_since_decision == pytest.approx(0.05)


def test_other_reference_rescales_the_length(exported):
    policy = DqnPolicy.load(exported[1])
    flow = policy.decide(depth=5.0, speed=70.0, cavity_length=2.0, cavity_length_ref=2.0)
    assert flow == policy.act(5.0, 70.0, 1.8)[1]
    assert policy.extrapolating(2.0) and not policy.extrapolating(1.8)


def test_rates_features_and_feedforward_levels(tmp_path):
    """A 6-feature, feed-forward policy: rates against the previous decision, flows as
    factors on the PI's steady-flow feed-forward, state through get/set_state."""
    from fmus.controllers.ventilation import steady_ventilation_flow

    torch.manual_seed(1)
    factors = np.array([0.0, 0.5, 1.0, 2.0, 8.0])
    net = QNetwork(6, len(factors), hidden=16)
    offset = np.array([12.5, 70.0, 1.8, 0.0, 0.0, 0.0])
    scale = np.array([12.5, 15.0, 0.36, 1.0, 5.0, 10.0])
    path = export_policy(net, tmp_path / "ff.npz", obs_offset=offset, obs_scale=scale,
                         levels=factors, decision_interval=0.05, length_ref=1.8,
                         features="state_rates", level_mode="feedforward")
    policy = DqnPolicy.load(path)
    assert policy.n_obs == 6 and policy.level_mode == "feedforward"
    flow = policy.decide(depth=5.0, speed=70.0, cavity_length=1.5, cavity_length_ref=1.8)
    first = policy.normalise(5.0, 70.0, 1.5)
    np.testing.assert_array_equal(first[3:], 0.0)
    with torch.no_grad():
        best = int(net(torch.tensor(first, dtype=torch.float32)[None]).argmax())
    assert policy.action == best
    assert flow == pytest.approx(factors[best] * steady_ventilation_flow(5.0, 70.0, 1.8))
    for _ in range(5):
        policy.step(0.01, depth=5.2, speed=71.0, cavity_length=1.6, cavity_length_ref=1.8)
    # the second decision (at the first step, since none was due yet: the first step holds)
    state = policy.get_state()
    policy.step(0.01, depth=5.4, speed=72.0, cavity_length=1.7, cavity_length_ref=1.8)
    obs = policy.normalise(5.4, 72.0, 1.7, (5.0, 70.0, 1.5), 0.05)
    np.testing.assert_allclose(obs[3:], [(0.2 / 0.05) / 1.0, (0.4 / 0.05) / 5.0,
                                         (2.0 / 0.05) / 10.0])
    with torch.no_grad():
        best = int(net(torch.tensor(obs, dtype=torch.float32)[None]).argmax())
    assert policy.action == best
    after = policy.get_state()
    policy.reset()
    policy.set_state(state)
    policy.step(0.01, depth=5.4, speed=72.0, cavity_length=1.7, cavity_length_ref=1.8)
    for key, value in policy.get_state().items():
        np.testing.assert_array_equal(value, after[key])
    # an extreme rate is clipped in the observation
    assert policy.normalise(5.0, 70.0, 1.8, (5.0, 20.0, 1.8), 0.05)[5] == 10.0


def test_unknown_feature_set_is_reported(exported, tmp_path):
    path = _rewrite(exported[1], tmp_path / "f.npz", features=np.array("velocity"))
    with pytest.raises(ModelValidityError, match="features = 'velocity' is not one of"):
        DqnPolicy.load(path)


def test_missing_file_names_it(tmp_path):
    with pytest.raises(ModelInputError, match="nowhere.npz does not exist"):
        DqnPolicy.load(tmp_path / "nowhere.npz")


def test_corrupt_file_is_reported(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip archive")
    with pytest.raises(ModelValidityError, match="bad.npz is not a readable .npz"):
        DqnPolicy.load(bad)


@pytest.mark.parametrize("name", REQUIRED)
def test_missing_array_is_named(exported, tmp_path, name):
    path = _rewrite(exported[1], tmp_path / "cut.npz", **{name: None})
    with pytest.raises(ModelValidityError, match=f"lacks the array\\(s\\) {name}"):
        DqnPolicy.load(path)


@pytest.mark.parametrize(("name", "value", "message"), [
    ("W2", np.zeros((256, 128)), "W2 has shape \\(256, 128\\), expected \\(256, 256\\)"),
    ("b3", np.zeros(5), "b3 has shape \\(5,\\), expected \\(6,\\)"),
    ("W1", np.zeros(3), "W1 has shape \\(3,\\), expected 2 dimension"),
    ("obs_scale", np.array([1.0, 0.0, 1.0]), "obs_scale .* must be > 0"),
    ("levels", -LEVELS, "levels .* must be >= 0"),
    ("decision_interval", np.array(0.0), "decision_interval = 0.0 must be > 0"),
    ("W1", np.array(["a"] * 3), "W1 has dtype"),
])
def test_malformed_arrays_are_reported(exported, tmp_path, name, value, message):
    path = _rewrite(exported[1], tmp_path / "bad.npz", **{name: value})
    with pytest.raises(ModelValidityError, match=message):
        DqnPolicy.load(path)


def test_non_finite_weights_are_reported(exported, tmp_path):
    with np.load(exported[1]) as data:
        w = data["W2"].copy()
    w[3, 4] = np.nan
    path = _rewrite(exported[1], tmp_path / "nan.npz", W2=w)
    with pytest.raises(ModelValidityError, match="W2 has 1 non-finite value"):
        DqnPolicy.load(path)


def test_non_finite_state_is_an_input_error(exported):
    policy = DqnPolicy.load(exported[1])
    with pytest.raises(ModelInputError, match="not finite"):
        policy.act(float("nan"), 70.0, 1.8)
