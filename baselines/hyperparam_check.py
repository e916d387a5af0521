"""A hyperparameter table (RL Zoo's YAML entry for one env id) checked before anything is built:
every key known to the algorithm or to RL Zoo's format, every number of its type and range,
the env's arguments the env's own, the network bounded. One-line ValueErrors name the key."""

from __future__ import annotations

import inspect
import math

# RL Zoo's keys beside the algorithm's arguments (what `train` reads and removes)
ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "env_kwargs", "noise_type",
            "noise_std")
# arguments that `train` sets itself
SET_BY_TRAIN = ("env", "seed", "device", "verbose", "tensorboard_log", "action_noise",
                "_init_setup_model")
POLICIES = {"MlpPolicy", "MlpLstmPolicy"}
# (lowest, highest) of each integer and each real the algorithms take
INTEGERS = {"n_envs": (1, 256), "n_steps": (1, 1 << 20), "batch_size": (1, 1 << 20),
            "n_epochs": (1, 1000), "buffer_size": (1, 10**8), "learning_starts": (0, 10**9),
            "gradient_steps": (-1, 10**6), "policy_delay": (1, 1000),
            "target_update_interval": (1, 10**6), "sde_sample_freq": (-1, 10**6),
            "stats_window_size": (1, 10**6)}
REALS = {"n_timesteps": (1.0, 1e12), "learning_rate": (1e-12, 1.0), "gamma": (0.0, 1.0),
         "gae_lambda": (0.0, 1.0), "clip_range": (1e-12, 10.0), "ent_coef": (0.0, 10.0),
         "vf_coef": (0.0, 10.0), "max_grad_norm": (1e-12, 1e6), "tau": (1e-12, 1.0),
         "target_kl": (1e-12, 10.0), "noise_std": (0.0, 10.0), "target_policy_noise": (0.0, 10.0),
         "target_noise_clip": (0.0, 10.0), "clip_range_vf": (1e-12, 10.0)}
BOOLEANS = ("normalize_advantage", "use_sde", "use_sde_at_warmup", "optimize_memory_usage")
# policy_kwargs that the MLP and LSTM policies take
POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init", "n_critics",
                 "lstm_hidden_size", "n_lstm_layers", "share_features_extractor", "squash_output",
                 "use_expln", "full_std", "normalize_images", "enable_critic_lstm", "shared_lstm",
                 "optimizer_kwargs")
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU",
               "gelu": "GELU", "silu": "SiLU"}


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_hyperparams(algo_cls, table: dict, what: str) -> None:
    """ValueError naming the first bad entry of `table` for `algo_cls`; `what` names the file."""
    accepted = set(inspect.signature(algo_cls.__init__).parameters) - {"self"}
    accepted = (accepted | set(ZOO_KEYS)) - set(SET_BY_TRAIN)
    unknown = sorted(set(table) - accepted)
    if unknown:
        raise ValueError(f"{what}: unknown key {unknown[0]!r} for {algo_cls.__name__}; "
                         f"accepted: {', '.join(sorted(accepted))}")
    for key, value in table.items():
        if key in INTEGERS:
            lo, hi = INTEGERS[key]
            if not (_is_int(value) and lo <= value <= hi):
                raise ValueError(f"{what}: {key} must be an integer in {lo}..{hi}, got {value!r}")
        elif key in REALS:
            lo, hi = REALS[key]
            if key == "ent_coef" and isinstance(value, str) and value.startswith("auto"):
                continue  # SAC's learned coefficient: "auto" or "auto_<initial value>"
            if key in ("target_kl", "clip_range_vf") and value is None:
                continue
            if not (_is_real(value) and lo <= value <= hi):
                raise ValueError(f"{what}: {key} must be a number in [{lo:g}, {hi:g}], got "
                                 f"{value!r}")
        elif key in BOOLEANS and not isinstance(value, bool):
            raise ValueError(f"{what}: {key} must be true or false, got {value!r}")
    if table.get("policy", "MlpPolicy") not in POLICIES:
        raise ValueError(f"{what}: policy must be one of {sorted(POLICIES)}, got "
                         f"{table['policy']!r}")
    if table.get("noise_type") not in (None, "normal"):
        raise ValueError(f"{what}: noise_type must be 'normal' (Gaussian action noise) or "
                         f"absent, got {table['noise_type']!r}")
    tf = table.get("train_freq", 1)
    if not ((_is_int(tf) and tf >= 1) or (
            isinstance(tf, (list, tuple)) and len(tf) == 2 and _is_int(tf[0]) and tf[0] >= 1
            and tf[1] in ("step", "episode"))):
        raise ValueError(f"{what}: train_freq must be an integer >= 1 or [n, 'step' | "
                         f"'episode'], got {tf!r}")
    env_kwargs = table.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{what}: env_kwargs must be a mapping, got {env_kwargs!r}")
    from fluidgrip_env import FluidGripEnv

    env_args = set(inspect.signature(FluidGripEnv.__init__).parameters) - {"self"}
    bad = sorted(set(env_kwargs) - env_args)
    if bad:
        raise ValueError(f"{what}: env_kwargs {bad[0]!r} is no argument of FluidGripEnv; "
                         f"accepted: {', '.join(sorted(env_args))}")


def policy_kwargs_of(kwargs, algo_name: str, what: str) -> dict:
    """policy_kwargs checked (known keys, a bounded net_arch), with activation_fn's name (tanh,
    relu, ..., or torch's class name) made the torch class SB3 takes."""
    from fluidgrip_env.baselines.sb3_models import MAX_PARAMS, _widths

    if kwargs is None:
        return {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{what}: policy_kwargs must be a mapping, got {kwargs!r}")
    bad = sorted(set(kwargs) - set(POLICY_KWARGS))
    if bad:
        raise ValueError(f"{what}: policy_kwargs {bad[0]!r} is unknown; accepted: "
                         f"{', '.join(POLICY_KWARGS)}")
    out = dict(kwargs)
    try:
        nets = _widths(out.get("net_arch"), algo_name)
    except ValueError as exc:
        raise ValueError(f"{what}: policy_kwargs {exc}") from None
    # the hidden layers alone, with an actor, critics and targets: a lower bound of the model
    params = 7 * sum(a * b for widths in nets for a, b in zip(widths[:-1], widths[1:],
                                                              strict=False))
    if params > MAX_PARAMS:
        raise ValueError(f"{what}: policy_kwargs net_arch declares ~{params} weights; at most "
                         f"{MAX_PARAMS}")
    act = out.get("activation_fn")
    if act is not None:
        import torch.nn as nn

        name = str(act).removeprefix("nn.").removeprefix("torch.nn.")
        cls_name = ACTIVATIONS.get(name.lower(), name)
        if cls_name not in ACTIVATIONS.values():
            raise ValueError(f"{what}: policy_kwargs activation_fn must be one of "
                             f"{', '.join(ACTIVATIONS)}, got {act!r}")
        out["activation_fn"] = getattr(nn, cls_name)
    return out
