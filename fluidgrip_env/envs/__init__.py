from fluidgrip_env.envs.fluidgrip import FluidGripEnv

__all__ = ["FluidGripEnv"]
