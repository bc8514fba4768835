"""Reinforcement learning: the turbine inspection environment, its reward and perception, DQN training
and evaluation.

Importing this package registers ``wtkit/TurbineInspection-v0`` with gymnasium (a name and an entry
point only: nothing heavy is imported or built).
"""

from __future__ import annotations

import gymnasium

ENV_ID = "wtkit/TurbineInspection-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="wtkit.rl.env:TurbineInspectionEnv")

__all__ = ["ENV_ID"]
