"""The env as a trained agent sees it: one builder for training and for evaluation.

A run's train.json records how its env was wrapped (`action_mode`, `residual_scale`,
`frame_stack`); `fluidgrip train` builds its envs with `agent_env`, and the evaluation path
(`evaluate`, `benchmark`, `sweep`) rebuilds the same wrappers from the record with
`agent_env_for`, so a model always meets the observation and action spaces it was trained on.
"""

from __future__ import annotations

ACTION_MODES = ("reference", "phase", "residual")
MAX_FRAME_STACK = 16


def agent_env(env, action_mode: str = "reference", residual_scale: float | None = None,
              frame_stack: int = 1):
    """`env` with the action interface of `action_mode` and, for frame_stack > 1, the last
    `frame_stack` observations side by side (Gymnasium's FrameStackObservation, flattened; at
    a reset the first observation fills the stack)."""
    from fluidgrip_env.params import check_integer

    if action_mode not in ACTION_MODES:
        raise ValueError(f"--action-mode must be one of {ACTION_MODES}, got {action_mode!r}")
    k = check_integer("--frame-stack", frame_stack, 1, MAX_FRAME_STACK)
    if action_mode == "phase":
        from fluidgrip_env.policies.phase import PhaseActionWrapper

        env = PhaseActionWrapper(env)
    elif action_mode == "residual":
        from fluidgrip_env.policies.residual import DEFAULT_SCALE, ResidualActionWrapper

        env = ResidualActionWrapper(env, DEFAULT_SCALE if residual_scale is None
                                    else residual_scale)
    if k > 1:
        from gymnasium.wrappers import FlattenObservation, FrameStackObservation

        env = FlattenObservation(FrameStackObservation(env, k))
    return env


def agent_env_for(env, meta: dict):
    """`agent_env` as the run recorded in `meta` (its train.json) was trained."""
    return agent_env(env, meta.get("action_mode", "reference"), meta.get("residual_scale"),
                     meta.get("frame_stack") or 1)
