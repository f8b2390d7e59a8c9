"""VentilationDQN FMU: the trained DQN cavity-length controller (docs/dqn.md).

The Q-network is read from the FMU's resources (`dqn_policy.npz`, written by
cosim/rl/train_dqn.py) when initialisation ends; a missing or corrupt file is reported by
the base as an initialisation failure naming the file. The first decision is taken at the
first doStep and then every `decision_interval`, on the inputs held at the start of the
step; the chosen mass flow is held in between, as in the training environment.

Before the first decision the outputs are those of "no decision yet": mass flow 0 kg/s,
action -1, q_max 0. They do not depend on the inputs, as the outputs of every other
controller FMU do not (the PI starts at its `flow_initial`): a sampled controller has no
direct feedthrough, at t0 neither. A decision taken in initialisation mode on the inputs
would close an algebraic loop at t0 with the Cavity (whose initial cavity is steady for the
initial flow) through the policy's argmax, which has no fixed point reachable from the
natural cavity (1.61 m -> 0.089 kg/s -> 4.6 m -> 0 kg/s -> 1.61 m at 70 m/s): the initial
state would then depend on how many initial-value iterations a master happens to make
(docs/compliance.md, "The closed loop in libcosim").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pythonfmu.enums import Fmi2Status

from ..common.errors import ModelInputError
from ..common.fmu_base import SupercavSlave
from ..common.variables import Var
from .dqn_policy import DqnPolicy
from .roles import VENTILATION_INPUTS, VENTILATION_OUTPUTS

POLICY_FILE = "dqn_policy.npz"


class VentilationDQN(SupercavSlave):
    MODEL_NAME = "VentilationDQN"
    DESCRIPTION = ("DQN cavity-length controller: one of 6 ventilation levels every decision "
                   "interval from (depth, speed, cavity length)")
    VARIABLES = (
        *VENTILATION_INPUTS,
        *VENTILATION_OUTPUTS,
        Var("decision_interval", "parameter", "s",
            "time between decisions; 0 = the interval the policy was trained with", 0.0,
            min=0.0, max=10.0),
        Var("dqn.action", "output", "1",
            "index of the ventilation level held (0-based; -1 before the first decision)", 0),
        Var("dqn.q_max", "output", "1", "Q-value of the chosen level at the last decision"),
        Var("dqn.decision_interval", "output", "s", "decision interval in use"),
    )

    def create_model(self) -> Any:
        if not self.resources:
            raise ModelInputError(f"no resources folder: cannot read {POLICY_FILE}")
        policy = DqnPolicy.load(Path(self.resources) / POLICY_FILE)
        self._interval = self.value("decision_interval") or policy.decision_interval
        self._vr_in = [self.vr[name] for name in
                       ("depth", "speed", "cavity.length", "cavity.length_ref")]
        self._warned_ref = False
        return policy

    def _inputs(self) -> dict[str, float]:
        depth, speed, length, length_ref = (float(self.real[vr]) for vr in self._vr_in)
        if length_ref > 0.0 and self.model.extrapolating(length_ref) and not self._warned_ref:
            self._warned_ref = True
            self.log(f"{self.modelName}: cavity.length_ref = {length_ref:g} m differs from the "
                     f"{self.model.length_ref:g} m the policy was trained for; the length is "
                     "rescaled, an extrapolation", Fmi2Status.warning)
        return {"depth": depth, "speed": speed, "cavity_length": length,
                "cavity_length_ref": length_ref}

    def _publish(self) -> None:
        policy: DqnPolicy = self.model
        self.real[self.vr["ventilation.mass_flow"]] = policy.mass_flow
        self.real[self.vr["dqn.q_max"]] = policy.q_max
        self.real[self.vr["dqn.decision_interval"]] = self._interval
        self.other[self.vr["dqn.action"]] = int(policy.action)

    def initialize_outputs(self) -> None:
        # no decision yet (see the module doc): the first one is taken at the first doStep
        self._publish()

    def step(self, time: float, dt: float) -> None:
        self.model.step(dt, decision_interval=self._interval, **self._inputs())
        self._publish()

    def get_model_state(self) -> Any:
        return None if self.model is None else self.model.get_state()

    def set_model_state(self, state: Any) -> None:
        if state is not None:
            self.model.set_state(state)
