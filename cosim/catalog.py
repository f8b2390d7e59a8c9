"""Every FMU the project builds: its model identifier, slave class, role and resources."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: `module` is the slave's module inside the `fmus` package."""

    name: str
    module: str
    role: str
    summary: str
    resources: tuple[str, ...] = field(default=())
    testing: bool = False
    kernels: tuple[tuple[str, str], ...] = field(default=())
    """compiled kernels built into the bundle: (name, C source folder inside `fmus`)"""

    @property
    def class_name(self) -> str:
        return self.name


CATALOG: tuple[FmuSpec, ...] = (
    FmuSpec("Cavity", "cavity.cavity_fmu", "cavity", "unsteady ventilated cavity",
            kernels=(("cavity", "cavity/csrc"),)),
    FmuSpec("Vehicle", "vehicle.vehicle_fmu", "vehicle", "6-DOF vehicle with planing",
            kernels=(("vehicle", "vehicle/csrc"),)),
    FmuSpec("PitchADRC", "controllers.pitch_adrc_fmu", "pitch", "ADRC pitch controller"),
    FmuSpec("PitchPID", "controllers.pitch_pid_fmu", "pitch", "PID pitch controller"),
    FmuSpec("DepthLoop", "controllers.depth_loop_fmu", "depth", "outer depth loop",
            resources=("controllers/data/trim_schedule.json",)),
    FmuSpec("SpeedHold", "controllers.speed_hold_fmu", "speed",
            "propulsion holding the commanded speed"),
    FmuSpec("HeadingADRC", "controllers.heading_adrc_fmu", "heading",
            "ADRC heading (yaw) controller"),
    FmuSpec("HeadingPID", "controllers.heading_pid_fmu", "heading", "PID heading controller"),
    FmuSpec("HeadingGuidance", "controllers.heading_guidance_fmu", "guidance",
            "heading command to a flyable heading reference"),
    FmuSpec("VentilationConstant", "controllers.ventilation_constant_fmu", "ventilation",
            "constant ventilation mass flow (baseline)"),
    FmuSpec("VentilationPI", "controllers.ventilation_pi_fmu", "ventilation",
            "PI cavity-length controller (baseline)"),
    FmuSpec("VentilationDQN", "controllers.ventilation_dqn_fmu", "ventilation",
            "DQN cavity-length controller (the trained policy in resources/)",
            resources=("controllers/data/dqn_policy.npz",)),
    FmuSpec("Sensor", "controllers.sensor_fmu", "sensor",
            "measurement delay, noise, bias and quantisation on 4 signals"),
    FmuSpec("TestSource", "testing.source_fmu", "test", "sine source", testing=True),
    FmuSpec("TestGain", "testing.gain_fmu", "test", "static gain", testing=True),
    FmuSpec("TestIntegrator", "testing.integrator_fmu", "test", "integrator", testing=True),
)


def spec(name: str) -> FmuSpec:
    for item in CATALOG:
        if item.name == name:
            return item
    raise KeyError(f"no FMU named {name!r}; known: {', '.join(s.name for s in CATALOG)}")
