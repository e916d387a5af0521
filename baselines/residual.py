"""The residual wrapper's old import path; it lives in `fluidgrip_env.policies.residual`."""

from fluidgrip_env.policies.residual import DEFAULT_SCALE, ResidualActionWrapper

__all__ = ["DEFAULT_SCALE", "ResidualActionWrapper"]
