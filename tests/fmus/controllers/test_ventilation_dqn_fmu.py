"""The VentilationDQN FMU acts as the numpy policy it ships, and reports a missing policy."""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from cosim.build import PACKAGE_DIR, build_fmu
from cosim.catalog import FmuSpec
from cosim.slave import initialize, open_slave
from fmus.controllers.dqn_policy import DqnPolicy
from fmus.controllers.roles import role_interface

POLICY = "controllers/data/dqn_policy.npz"
SPEC = FmuSpec("VentilationDQN", "controllers.ventilation_dqn_fmu", "ventilation",
               "DQN cavity-length controller", resources=(POLICY,))

# 0.3 s at 10 ms steps: a dive with a cavity drifting short, then long
STEPS = [{"depth": 2.0 + 0.4 * k, "speed": 70.0 + 0.1 * k,
          "cavity.length": 1.8 + 0.3 * math.sin(0.2 * k), "cavity.length_ref": 1.8}
         for k in range(30)]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return build_fmu(SPEC, tmp_path_factory.mktemp("dqn_fmu")).path


def _run(slave, steps, dt, t0=0.0):
    out, t = [], t0
    for inputs in steps:
        slave.set(inputs)
        slave.fmu.doStep(t, dt)
        t += dt
        out.append((slave.get("dqn.action"), slave.get("ventilation.mass_flow")))
    return out


def test_fmu_acts_as_the_policy(fmu):
    policy = DqnPolicy.load(PACKAGE_DIR / POLICY)
    slave = open_slave(fmu)
    try:
        initialize(slave, values=STEPS[0])
        assert slave.get("dqn.decision_interval") == policy.decision_interval
        # no decision before the first doStep (no feedthrough at t0): see the next test
        assert slave.get("ventilation.mass_flow") == 0.0
        assert slave.get("dqn.action") == -1
        got = _run(slave, STEPS, 0.01)
        expected = []
        for inputs in STEPS:
            flow = policy.step(0.01, depth=inputs["depth"], speed=inputs["speed"],
                               cavity_length=inputs["cavity.length"], cavity_length_ref=1.8)
            expected.append((policy.action, flow))
        assert got == expected
        # decisions at 0, 0.05, 0.10, ... s: each action agrees with act() on its inputs
        for k in range(0, len(STEPS), 5):
            index, flow = policy.act(STEPS[k]["depth"], STEPS[k]["speed"],
                                     STEPS[k]["cavity.length"])
            assert got[k] == (index, flow)
        assert slave.get("dqn.q_max") == pytest.approx(policy.q_max)
    finally:
        slave.free()


def test_initial_outputs_do_not_depend_on_the_inputs(fmu):
    """Regression: the initial decision used to be taken on the inputs in initialization
    mode, which closed an algebraic loop with the Cavity at t0 (1.61 m -> 0.089 kg/s ->
    4.6 m -> 0 kg/s -> 1.61 m) that no master's initial-value iteration solves, so that
    our master (8 sweeps) and libcosim (5 rounds) started the closed loop from different
    cavities. Now the outputs before the first doStep are those of "no decision yet",
    whatever the inputs, and the first decision is taken at the first doStep on the
    inputs at t0."""
    policy = DqnPolicy.load(PACKAGE_DIR / POLICY)
    for length in (1.607, 1.917, 4.6):
        slave = open_slave(fmu)
        try:
            slave.fmu.setupExperiment(startTime=0.0)
            slave.fmu.enterInitializationMode()
            slave.set({"depth": 0.0, "speed": 70.0, "cavity.length": length})
            in_init = (slave.get("ventilation.mass_flow"), slave.get("dqn.action"))
            slave.fmu.exitInitializationMode()
            assert in_init == (0.0, -1)
            assert (slave.get("ventilation.mass_flow"), slave.get("dqn.action")) == (0.0, -1)
            assert slave.get("dqn.q_max") == 0.0
            slave.fmu.doStep(0.0, 1e-3)
            index, flow = policy.act(0.0, 70.0, length)
            assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == (index,
                                                                                     flow)
        finally:
            slave.free()


def test_fmu_state_restores_the_held_decision(fmu):
    slave = open_slave(fmu)
    try:
        initialize(slave, values=STEPS[0])
        _run(slave, STEPS[:12], 0.01)
        state = slave.fmu.getFMUstate()
        first = _run(slave, STEPS[12:], 0.01, t0=0.12)
        slave.fmu.setFMUstate(state)
        assert _run(slave, STEPS[12:], 0.01, t0=0.12) == first
    finally:
        slave.free()


def test_fmu_has_the_ventilation_interface(fmu):
    from fmpy import read_model_description

    names = {v.name for v in read_model_description(str(fmu)).modelVariables}
    inputs, outputs = role_interface("ventilation")
    assert inputs | outputs <= names
    assert {"decision_interval", "dqn.action", "dqn.q_max"} <= names


def test_missing_policy_is_reported(tmp_path):
    bare = build_fmu(FmuSpec("VentilationDQN", SPEC.module, "ventilation", "no policy"),
                     tmp_path).path
    slave = open_slave(bare)
    try:
        initialize(slave, values=STEPS[0])
        with pytest.raises(FMICallException):
            slave.fmu.doStep(0.0, 0.01)
        assert any("dqn_policy.npz does not exist" in text for _, text in slave.messages)
    finally:
        slave.free()
