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


def _mirror(policy, steps, dt, initial_decision=True):
    """What the FMU should output: the policy decided for the reference at t0, then
    stepped on each step's inputs."""
    policy.reset()
    if initial_decision:
        first = steps[0]
        policy.decide(depth=first["depth"], speed=first["speed"],
                      cavity_length=first["cavity.length_ref"],
                      cavity_length_ref=first["cavity.length_ref"])
    out = []
    for inputs in steps:
        flow = policy.step(dt, depth=inputs["depth"], speed=inputs["speed"],
                           cavity_length=inputs["cavity.length"],
                           cavity_length_ref=inputs["cavity.length_ref"])
        out.append((policy.action, flow))
    return out


@pytest.mark.parametrize("initial_decision", [True, False])
def test_fmu_acts_as_the_policy(fmu, initial_decision):
    policy = DqnPolicy.load(PACKAGE_DIR / POLICY)
    slave = open_slave(fmu)
    try:
        initialize(slave, values={**STEPS[0], "initial_decision": initial_decision})
        assert slave.get("dqn.decision_interval") == policy.decision_interval
        expected = _mirror(policy, STEPS[:1], 0.01, initial_decision)
        if initial_decision:
            # decided in initialisation mode, for the cavity at its reference
            index, flow = policy.act(STEPS[0]["depth"], STEPS[0]["speed"], 1.8)
            assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == (index,
                                                                                     flow)
            assert flow > 0.0
        else:
            assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == (-1, 0.0)
        got = _run(slave, STEPS, 0.01)
        assert got == _mirror(policy, STEPS, 0.01, initial_decision)
        assert got[0] == expected[0]
        assert slave.get("dqn.q_max") == pytest.approx(policy.q_max)
    finally:
        slave.free()


def test_initial_decision_does_not_depend_on_the_initial_length(fmu):
    """The initial decision is taken in initialisation mode from depth, speed and the
    reference, for the cavity at the reference: not on the initial cavity.length, which
    would close an algebraic loop with the Cavity at t0 (it builds its initial cavity for
    the initial flow; a short natural cavity asks for much air, whose steady cavity is
    long, which asks for none) that no master's initial-value iteration solves, so that
    our master (8 sweeps) and libcosim (5 rounds) would start from different cavities."""
    policy = DqnPolicy.load(PACKAGE_DIR / POLICY)
    index, flow = policy.act(0.0, 70.0, 1.8)
    for length in (1.607, 1.917, 4.6):
        slave = open_slave(fmu)
        try:
            slave.fmu.setupExperiment(startTime=0.0)
            slave.fmu.enterInitializationMode()
            slave.set({"depth": 0.0, "speed": 70.0, "cavity.length": length})
            in_init = (slave.get("dqn.action"), slave.get("ventilation.mass_flow"))
            slave.fmu.exitInitializationMode()
            assert in_init == (index, flow)
            assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == in_init
            slave.fmu.doStep(0.0, 1e-3)  # held: the next decision is one interval later
            assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == in_init
        finally:
            slave.free()
    # the decision follows depth and speed, set in initialisation mode
    slave = open_slave(fmu)
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.set({"depth": 10.0, "speed": 70.0, "cavity.length": 1.8})
        assert slave.get("ventilation.mass_flow") == policy.act(10.0, 70.0, 1.8)[1]
        slave.fmu.exitInitializationMode()
    finally:
        slave.free()


def test_no_initial_decision_starts_without_air(fmu):
    policy = DqnPolicy.load(PACKAGE_DIR / POLICY)
    slave = open_slave(fmu)
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.set({"depth": 5.0, "speed": 70.0, "cavity.length": 1.08,
                   "initial_decision": False})
        assert (slave.get("ventilation.mass_flow"), slave.get("dqn.action")) == (0.0, -1)
        slave.fmu.exitInitializationMode()
        assert slave.get("dqn.q_max") == 0.0
        slave.fmu.doStep(0.0, 1e-3)
        index, flow = policy.act(5.0, 70.0, 1.08)
        assert (slave.get("dqn.action"), slave.get("ventilation.mass_flow")) == (index, flow)
        assert flow > 0.0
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
    assert {"decision_interval", "initial_decision", "dqn.action", "dqn.q_max"} <= names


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
