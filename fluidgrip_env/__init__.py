"""fluidgrip_env: a Gymnasium environment for coordination policies of a compliant gripper with
flexible fluidic actuators (the paper's elastic two-finger grasp, Section III).

Importing the package registers the env ids in `ENV_IDS`; registration is idempotent, and
`gym.make("fluidgrip_env:FluidGrip-v6")` imports it first (for spawned workers).
"""

from __future__ import annotations

import gymnasium as gym

__version__ = "0.25.1"

from fluidgrip_env.versions import ENV_IDS, LATEST, PARAMS, episode_steps  # noqa: E402

# FluidGrip-v0 (package <= 0.8.0), v1 (0.9.0), v2 (0.10.0) and v3 (0.11.0) are retired: their
# results differ (CHANGELOG.md). Left unregistered, gym.make of any raises Gymnasium's
# DeprecatedEnv naming the latest id.


def register_envs() -> None:
    """Register the env ids with Gymnasium (a no-op where they are registered already); each id
    passes its parameters (`versions.PARAMS`) unless they are the defaults (FluidGrip-v4)."""
    from fluidgrip_env.params import GripperParams

    for env_id in ENV_IDS:
        if env_id not in gym.registry:
            p = PARAMS[env_id]
            kwargs = {} if p == GripperParams() else {"params": p}
            gym.register(id=env_id, entry_point="fluidgrip_env.envs.fluidgrip:FluidGripEnv",
                         vector_entry_point="fluidgrip_env.envs.vector:FluidGripVectorEnv",
                         max_episode_steps=episode_steps(p),
                         # the env passes check_env (tests/test_api.py); Gymnasium's passive
                         # checker breaks every later step of an env whose first reset raised
                         disable_env_checker=True, kwargs=kwargs)


register_envs()

from fluidgrip_env.compiled.cache import ensure_fresh  # noqa: E402

ensure_fresh()  # before any compiled kernel is loaded from numba's cache

from fluidgrip_env.envs import FluidGripEnv, FluidGripVectorEnv  # noqa: E402
from fluidgrip_env.envs.fluidgrip import set_state  # noqa: E402
from fluidgrip_env.params import GripperParams, ObjectParams  # noqa: E402

__all__ = ["ENV_IDS", "LATEST", "PARAMS", "FluidGripEnv", "FluidGripVectorEnv", "GripperParams",
           "ObjectParams", "register_envs", "set_state", "__version__"]
