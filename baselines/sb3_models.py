"""Loading saved stable-baselines3 models as policies, with errors a user can act on."""

from __future__ import annotations

import os
import zipfile

ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


def load_model(path: str, env):
    """Load a saved SB3 model (.zip) and check that it fits `env`'s spaces."""
    if not os.path.exists(path) and os.path.exists(path + ".zip"):
        path = path + ".zip"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"--policy {path!r}: no such file (expected 'petri-net', "
                                "'no-coordination' or the path of a saved SB3 model .zip)")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"--policy {path!r} is not a saved SB3 model (not a zip archive)")
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ValueError("loading a saved model needs stable-baselines3: "
                         "pip install 'fluidgrip-env[rl]'") from None
    last = None
    for name in ALGOS:
        try:
            model = getattr(sb3, name).load(path, device="cpu")
            break
        except Exception as exc:  # noqa: BLE001 - try the next algorithm class
            last = exc
    else:
        raise ValueError(f"--policy {path!r} could not be loaded as any of {ALGOS}: {last}")
    u = env.unwrapped
    if model.observation_space.shape != u.observation_space.shape:
        raise ValueError(f"--policy {path!r} was trained on observations of shape "
                         f"{model.observation_space.shape}, this env has "
                         f"{u.observation_space.shape} (other env version or options)")
    if model.action_space.shape != u.action_space.shape:
        raise ValueError(f"--policy {path!r} acts in shape {model.action_space.shape}, this env "
                         f"expects {u.action_space.shape}")
    return model
