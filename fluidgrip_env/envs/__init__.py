from fluidgrip_env.envs.fluidgrip import FluidGripEnv
from fluidgrip_env.envs.vector import FluidGripVectorEnv

__all__ = ["FluidGripEnv", "FluidGripVectorEnv"]
