"""Reinforcement learning: the turbine inspection environment, its reward and perception, DQN training
and evaluation.

Importing this package registers ``wtkit/TurbineInspection-v0`` with gymnasium (a name and an entry
point only: nothing heavy is imported or built). Without importing it first,
``gymnasium.make("wtkit.rl:wtkit/TurbineInspection-v0")`` imports it (gymnasium's ``module:id``
form). The package also declares :func:`register_envs` as a ``gymnasium.envs`` entry point, which
gymnasium releases before 1.0 call on ``import gymnasium`` (1.0 removed that plugin loading).
"""

from __future__ import annotations

ENV_ID = "wtkit/TurbineInspection-v0"
ENTRY_POINT = "wtkit.rl.env:TurbineInspectionEnv"


def register_envs() -> None:
    """Register :data:`ENV_ID` with gymnasium, once (the environment itself is imported by ``make``).

    Imports only ``gymnasium.envs.registration``: it may run while ``import gymnasium`` is still in
    progress (the plugin loading of gymnasium < 1.0, inside ``namespace("wtkit")``).
    """
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=ENTRY_POINT)


register_envs()

__all__ = ["ENTRY_POINT", "ENV_ID", "register_envs"]
