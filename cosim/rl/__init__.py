"""Reinforcement learning of the ventilation controller: the cavity environment, the DQN
training script and the Eq. 59 robustness scenario (docs/dqn.md).

Needs the `train` extra (torch, gymnasium); nothing under `fmus/` imports this package.
"""
