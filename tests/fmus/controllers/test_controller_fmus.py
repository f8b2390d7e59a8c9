"""Controller FMUs give the numbers of the plain controller classes, step for step."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.slave import initialize, open_slave
from fmus.controllers.adrc import AdrcPitch
from fmus.controllers.depth_loop import DepthLoop
from fmus.controllers.pid import PidPitch
from fmus.controllers.roles import role_interface
from fmus.controllers.trim_schedule import SCHEDULE_FILE, TrimSchedule
from fmus.controllers.ventilation import ConstantVentilation, PiVentilation

# steps: (dt, inputs), with a change of step size half way
STEPS_PITCH = [(1e-3 if k < 30 else 2.5e-3,
                {"theta_ref": 0.05 * math.sin(0.2 * k), "theta": 0.01 * k ** 0.5,
                 "omega_z": 0.1 * math.cos(0.3 * k)}) for k in range(60)]
STEPS_DEPTH = [(1e-2, {"depth_ref": 5.0, "depth": 0.05 * k, "depth_rate": 0.5})
               for k in range(60)]
STEPS_VENT = [(1e-2, {"depth": 0.1 * k, "speed": 70.0, "cavity.length": 1.8 - 0.01 * k,
                      "cavity.length_ref": 1.8}) for k in range(60)]
KW = {"cavity.length": "cavity_length", "cavity.length_ref": "cavity_length_ref"}
SCHEDULE = Path(__file__).resolve().parents[3] / "fmus" / "controllers" / "data" / SCHEDULE_FILE


def depth_without_trim(**_: object) -> DepthLoop:
    return DepthLoop()


def depth_with_shipped_trim(**_: object) -> DepthLoop:
    return DepthLoop(trim_pitch=TrimSchedule.load(SCHEDULE).pitch(70.0, 1.8))


CASES = [
    ("PitchADRC", AdrcPitch, {}, STEPS_PITCH, "delta_h", "delta_h"),
    ("PitchADRC", AdrcPitch, {"wo": 80.0, "b0": 400.0}, STEPS_PITCH, "eso.z3", "z3"),
    ("PitchPID", PidPitch, {"kp": 0.5}, STEPS_PITCH, "delta_h", "delta_h"),
    ("DepthLoop", depth_with_shipped_trim, {}, STEPS_DEPTH, "theta_ref", "theta_ref"),
    ("DepthLoop", depth_without_trim, {"trim_feedforward": False}, STEPS_DEPTH, "theta_ref",
     "theta_ref"),
    ("VentilationConstant", ConstantVentilation, {"mass_flow": 0.01}, STEPS_VENT,
     "ventilation.mass_flow", "mass_flow"),
    ("VentilationPI", PiVentilation, {"kp": 0.05}, STEPS_VENT, "ventilation.mass_flow",
     "mass_flow"),
]


@pytest.mark.parametrize(("name", "cls", "params", "steps", "output", "signal"), CASES)
def test_fmu_matches_plain_controller(fmu_dir, name, cls, params, steps, output, signal):
    plain = cls(**params)
    slave = open_slave(fmu_dir / f"{name}.fmu")
    try:
        initialize(slave, values=params)
        t, held = 0.0, steps[0][0]
        for dt, inputs in steps:
            slave.set(inputs)
            slave.fmu.doStep(t, dt)
            t += dt
            # the FMU integrates over the time its previous output was held
            plain.step(held, **{KW.get(k, k): v for k, v in inputs.items()})
            held = dt
            assert slave.get(output) == plain.signals()[signal]
    finally:
        slave.free()


@pytest.mark.parametrize("item", [s for s in CATALOG if s.role in ("pitch", "depth",
                                                                    "ventilation")],
                         ids=lambda s: s.name)
def test_every_fmu_of_a_role_has_its_interface(fmu_dir, item):
    md = read_model_description(str(fmu_dir / f"{item.name}.fmu"))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    role_inputs, role_outputs = role_interface(item.role, optional=True)
    assert inputs == role_inputs
    assert role_outputs <= outputs


def test_a_level_flight_depth_loop_needs_no_turn_rate():
    """A depth controller FMU without the turn-rate input still plays the depth role; the
    turn scenarios, which connect it, need an FMU that has it (connection check)."""
    required, _ = role_interface("depth")
    offered, _ = role_interface("depth", optional=True)
    assert "turn_rate" not in required
    assert offered - required == {"turn_rate"}
