"""Reinforcement learning of the ventilation controller: the scenarios (episodes.py), the
cavity environment, the DQN training script, the held-out evaluation against the PI rival
and the Eq. 59 robustness scenario (docs/dqn.md).

The environment and the training need the `train` extra (torch, gymnasium); episodes.py,
evaluate.py and eq59.py need numpy only. Nothing under `fmus/` imports this package.
"""
