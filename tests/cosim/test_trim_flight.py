"""The trim through the FMUs: the Vehicle and the Cavity started at the trim, with rudder,
thrust and injection held at their trim values, stay there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from fmus.vehicle.trim import TrimCondition, solve_trim

SYSTEM = """
name = "trim-hold"
[algorithm]
method = "gauss-seidel"
order = ["ventilation", "cavity", "vehicle"]
[experiment]
start_time = 0.0
stop_time = 1.0
step = {step}
[components.vehicle]
fmu = "Vehicle.fmu"
[components.vehicle.parameters]
thrust_mode = "input"
"initial_position.y" = {y}
"initial_velocity.x" = {u}
"initial_velocity.y" = {v}
"initial_attitude.theta" = {theta}
[components.cavity]
fmu = "Cavity.fmu"
[components.ventilation]
fmu = "VentilationConstant.fmu"
role = "ventilation"
[components.ventilation.parameters]
mass_flow = {mdot}
[signals.rudder]
kind = "constant"
value = {delta_h}
unit = "rad"
targets = "vehicle.delta_h"
[signals.thrust]
kind = "constant"
value = {thrust}
unit = "N"
targets = "vehicle.thrust_input"
[connections]
"vehicle.cavitator.position.*" = "cavity.cavitator.position.*"
"vehicle.cavitator.velocity.*" = "cavity.cavitator.velocity.*"
"vehicle.cavitator.force.*" = "cavity.cavitator.force.*"
"vehicle.attitude.*" = "cavity.attitude.*"
"cavity.station[*].*" = "vehicle.station[*].*"
"cavity.sigma.cavity" = "vehicle.sigma"
"vehicle.depth" = "ventilation.depth"
"vehicle.speed" = "ventilation.speed"
"cavity.cavity.length" = "ventilation.cavity.length"
"ventilation.ventilation.mass_flow" = "cavity.ventilation.mass_flow"
[record]
interval = {step}
variables = ["vehicle.depth", "vehicle.attitude.theta", "vehicle.speed",
             "vehicle.planing.force.y", "cavity.cavity.length"]
"""


@pytest.mark.parametrize("step", [1e-4, 1e-3])
def test_fmus_started_at_trim_stay_there(fmu_dir: Path, tmp_path: Path, step: float) -> None:
    trim = solve_trim(TrimCondition(70.0, 5.0, 1.8))
    path = tmp_path / "trim-hold.toml"
    u, v, _ = trim.body_velocity
    path.write_text(SYSTEM.format(step=step, y=-5.0, u=repr(float(u)), v=repr(float(v)),
                                  theta=repr(trim.theta), mdot=repr(trim.mass_flow),
                                  delta_h=repr(trim.delta_h), thrust=repr(trim.thrust)))
    result = simulate(path, fmu_dir=fmu_dir, progress=False)
    assert result.ok, result.status_line()
    depth = result["vehicle.depth"]
    theta = result["vehicle.attitude.theta"]
    assert np.max(np.abs(depth - 5.0)) < 1e-3
    assert np.max(np.abs(theta - trim.theta)) < 1e-4
    assert np.max(np.abs(result["vehicle.speed"] - 70.0)) < 1e-3
    assert np.max(np.abs(result["cavity.cavity.length"] - 1.8)) < 5e-3
    # held there by a steady planing force, not by a tail-slap cycle
    planing = result["vehicle.planing.force.y"]
    assert np.min(planing) > 0.0
    assert np.ptp(planing) < 0.05 * np.mean(planing)
