"""Reinforcement learning of the ventilation controller: the scenarios (episodes.py), the
cavity environment, the DQN training script, the held-out evaluation against the PI rival
and the Eq. 59 robustness scenario (docs/dqn.md).

The environment and the training need the `train` extra (torch, gymnasium); episodes.py
and evaluate.py need numpy only, eq59.py no extra (it steps the Cavity FMU's slave class
in-process, with pythonfmu and FMPy). Nothing under `fmus/` imports this package.
"""
