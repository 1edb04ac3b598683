"""corobot-env: GNC for the CoroWare Corobot UGV after Singh (2015).

Pipeline, in the order data flows: :mod:`corobot_env.fusion` (logs → NED trajectory and point
cloud), :mod:`corobot_env.terrain` (implicit terrain map), :mod:`corobot_env.worlds` and
:mod:`corobot_env.envs` (the Gymnasium env), :mod:`corobot_env.baselines` (policies) and
:mod:`corobot_env.hardware` (the real robot).

Importing the package registers the Gymnasium env ``Corobot-RHC-v0`` (a string entry point, so
the env module loads only on ``gym.make``; the registered ``TimeLimit`` of
:data:`MAX_EPISODE_STEPS` steps owns truncation) and its native vector env
(``gym.make_vec(..., vectorization_mode="vector_entry_point")``, :mod:`corobot_env.envs.vector`).
"""

from __future__ import annotations

from corobot_env.core.robot import MAX_EPISODE_STEPS

__version__ = "0.1.0"


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if "Corobot-RHC-v0" not in registry:
        register(
            id="Corobot-RHC-v0",
            entry_point="corobot_env.envs.corobot_rhc:CorobotRHCEnv",
            vector_entry_point="corobot_env.envs.vector:make_vector_env",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


_register()

__all__ = ["MAX_EPISODE_STEPS", "__version__"]
