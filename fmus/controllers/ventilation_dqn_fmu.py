"""VentilationDQN FMU: the trained DQN cavity-length controller (docs/dqn.md).

The Q-network is read from the FMU's resources (`dqn_policy.npz`, written by
cosim/rl/train_dqn.py) whenever the outputs are computed in initialisation mode and when
initialisation ends; a missing or corrupt file is reported by the base as an
initialisation failure naming the file. Decisions are taken every `decision_interval`, on
the inputs held at the start of the step; the chosen mass flow is held in between, as in
the training environment.

The first decision (`initial_decision` true, the default) is taken in initialisation mode
from the inputs depth, speed and cavity.length_ref, for the cavity at its reference: the
initial output is already the policy's choice, and the next decision comes one interval
after the start. The initial cavity.length is not used for it. The Cavity builds its
initial cavity steady for the flow it is given at t0, so a first decision on the length
would close an algebraic loop at t0 through the policy's argmax that has no solution to
converge to (a short natural cavity asks for much air, whose steady cavity is long, which
asks for none: docs/compliance.md, "The closed loop in libcosim"); the state at t0 would
then depend on how many initial-value iterations a master makes. Deciding for the
reference instead has no loop; the shipped policy then picks 0.5-1.25 times the steady flow
of the reference, on which the Cavity builds a cavity inside +-10 % of it (docs/dqn.md).

With `initial_decision` false the outputs before the first doStep are those of "no
decision yet" (mass flow 0 kg/s, action -1, q_max 0): the Cavity then starts from the
natural cavity, and the first decision is taken at the first doStep on it (the
`cavity-hold-dqn` scenario).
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
    DESCRIPTION = ("DQN cavity-length controller: one ventilation action every decision "
                   "interval from depth, speed, cavity length and their rates")
    VARIABLES = (
        *VENTILATION_INPUTS,
        *VENTILATION_OUTPUTS,
        Var("decision_interval", "parameter", "s",
            "time between decisions; 0 = the interval the policy was trained with", 0.0,
            min=0.0, max=10.0),
        Var("initial_decision", "parameter", "1",
            "take the first decision in initialisation mode, for the cavity at its "
            "reference (false: no air until the first doStep, a natural-cavity start)", True),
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
        # see the module doc: the first decision is for the cavity at its reference, so that
        # the initial output does not depend on the initial cavity length (no loop at t0)
        if self.value("initial_decision"):
            inputs = self._inputs()
            ref = inputs["cavity_length_ref"]
            inputs["cavity_length"] = ref if ref > 0.0 else self.model.length_ref
            self.model.decide(**inputs)
        self._publish()

    def step(self, time: float, dt: float) -> None:
        self.model.step(dt, decision_interval=self._interval, **self._inputs())
        self._publish()

    def get_model_state(self) -> Any:
        return None if self.model is None else self.model.get_state()

    def set_model_state(self, state: Any) -> None:
        if state is not None:
            self.model.set_state(state)
