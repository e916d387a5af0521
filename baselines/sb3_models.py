"""Loading saved stable-baselines3 models as policies, safely and with errors a user can act on.

An SB3 model file is a zip whose `data` member is JSON; some of its entries are cloudpickled
objects (the policy class, the spaces, schedules, buffers). Unpickling runs code from the file, so
this loader never does: it reads the JSON itself, checks the spaces' shapes against the env from
the JSON's plain fields, and hands SB3 every pickled entry as a custom object (the env's spaces,
the algorithm's MlpPolicy, inert schedules). A file with any other pickled entry is refused.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections import deque

REQUIRED_MEMBERS = {"data", "policy.pth"}


def sidecar(path: str) -> dict:
    """What `fluidgrip train` wrote beside a model: train.json and vecnormalize.json (JSON)."""
    d = os.path.dirname(os.path.abspath(path))
    out = {}
    for name, key in (("train.json", "train"), ("vecnormalize.json", "normalize")):
        p = os.path.join(d, name)
        if os.path.isfile(p):
            with open(p) as fh:
                try:
                    out[key] = json.load(fh)
                except ValueError as exc:
                    raise ValueError(f"{p}: not JSON ({exc})") from None
    return out


class NormalizedPolicy:
    """An SB3 model behind the observation normalisation it was trained with."""

    def __init__(self, model, norm: dict | None, action_mode: str = "reference"):
        import numpy as np

        self.model = model
        self.action_mode = action_mode
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        self._np = np
        if norm is not None:
            self._mean = np.asarray(norm["mean"], dtype=np.float64)
            self._std = np.sqrt(np.asarray(norm["var"], dtype=np.float64) + norm["epsilon"])
            self._clip = float(norm["clip_obs"])
        self._norm = norm is not None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = observation
        if self._norm:
            np = self._np
            obs = np.clip((np.asarray(obs, dtype=np.float64) - self._mean) / self._std,
                          -self._clip, self._clip).astype(np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic)


def _algorithm(data: dict):
    import stable_baselines3 as sb3

    if "target_entropy" in data:
        return sb3.SAC
    if "policy_delay" in data:
        return sb3.DDPG if data.get("policy_delay") == 1 and \
            data.get("target_policy_noise") == 0.0 else sb3.TD3
    if "clip_range" in data and "n_epochs" in data:
        return sb3.PPO
    if "gae_lambda" in data:
        return sb3.A2C
    return None


def load_model(path: str, env):
    """Load a saved SB3 model (.zip) that fits `env`'s spaces; never unpickles the file."""
    if not os.path.exists(path) and os.path.exists(path + ".zip"):
        path = path + ".zip"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"--policy {path!r}: no such file (expected 'petri-net', "
                                "'no-coordination' or the path of a saved SB3 model .zip)")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"--policy {path!r} is not a saved SB3 model (not a zip archive)")
    with zipfile.ZipFile(path) as zf:
        missing = REQUIRED_MEMBERS - set(zf.namelist())
        if missing:
            raise ValueError(f"--policy {path!r} is a zip archive but not a saved SB3 model "
                             f"(missing {sorted(missing)})")
        try:
            data = json.loads(zf.read("data"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"--policy {path!r}: its 'data' member is not JSON ({exc})") from None
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise ValueError("loading a saved model needs stable-baselines3: "
                         "pip install 'fluidgrip-env[rl]'") from None
    algo = _algorithm(data)
    if algo is None:
        raise ValueError(f"--policy {path!r}: not a PPO, SAC, TD3, DDPG or A2C model")
    u = env.unwrapped
    for key, space in (("observation_space", env.observation_space),
                       ("action_space", env.action_space)):
        shape = tuple(data.get(key, {}).get("_shape") or ())
        if shape != space.shape:
            raise ValueError(f"--policy {path!r} was trained with {key} of shape {shape}; this "
                             f"env has {space.shape} (other env version or options)")
    custom = {
        "policy_class": algo.policy_aliases["MlpPolicy"],
        "observation_space": env.observation_space, "action_space": env.action_space,
        "lr_schedule": lambda _: 0.0, "learning_rate": 0.0, "clip_range": lambda _: 0.0,
        "clip_range_vf": None, "exploration_schedule": lambda _: 0.0,
        "rollout_buffer_class": None, "replay_buffer_class": None, "action_noise": None,
        "_last_obs": None, "_last_original_obs": None, "_last_episode_starts": None,
        "ep_info_buffer": deque(maxlen=100), "ep_success_buffer": deque(maxlen=100),
    }
    if "train_freq" in data:
        from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

        custom["train_freq"] = TrainFreq(1, TrainFrequencyUnit.STEP)
    pickled = sorted(k for k, v in data.items()
                     if isinstance(v, dict) and ":serialized:" in v and k not in custom)
    if pickled:
        raise ValueError(f"--policy {path!r} holds pickled entries {pickled} that would run code "
                         "on loading; refused")
    try:
        model = algo.load(path, custom_objects=custom, device="cpu")
    except Exception as exc:  # noqa: BLE001 - SB3 raises many kinds; the user needs one message
        raise ValueError(f"--policy {path!r} could not be loaded as {algo.__name__} with an "
                         f"MlpPolicy: {type(exc).__name__}: {exc}") from None
    side = sidecar(path)
    meta = side.get("train", {})
    trained_on = meta.get("env_id")
    if trained_on is not None and u.spec is not None and trained_on != u.spec.id:
        raise ValueError(f"--policy {path!r} was trained on {trained_on}, not {u.spec.id} "
                         "(another env version)")
    return NormalizedPolicy(model, side.get("normalize"), meta.get("action_mode", "reference"))
