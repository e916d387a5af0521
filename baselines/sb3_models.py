"""Loading saved stable-baselines3 models as policies, safely and with errors a user can act on.

An SB3 model file is a zip whose `data` member is JSON; some of its entries are cloudpickled
objects (the policy class, the spaces, schedules, buffers). Unpickling runs code from the file, so
this loader never does: it reads the JSON itself, checks the spaces' shapes against the env from
the JSON's plain fields, and hands SB3 every pickled entry as a custom object (the env's spaces,
the algorithm's MlpPolicy, inert schedules). A file with any other pickled entry is refused.

Nothing is built before the file is bounded: member count and sizes (read through once, so a
member that inflates past its declared size or fails its CRC is refused), the declared network
(layer widths, depth, parameter count) and the weights' shapes against that network.
"""

from __future__ import annotations

import os
import re
import warnings
import zipfile
from collections import deque

import numpy as np

from fluidgrip_env.baselines import normalization

REQUIRED_MEMBERS = {"data", "policy.pth"}
MAX_MEMBERS = 32
MAX_DATA_BYTES = 1 << 20          # a saved model's data JSON: 26 KB for the committed ones
MAX_MEMBER_BYTES = 256 << 20      # the weights of MAX_PARAMS float32 with Adam's two moments
# all members unpacked: MAX_PARAMS float32 weights (80 MB) with their optimiser (160 MB), and room
MAX_TOTAL_BYTES = 320 << 20
# what SB3's save_to_zip_file writes (the data, each torch state dict, the versions) and what
# `fluidgrip train` adds (normalization.EMBEDDED_*)
KNOWN_MEMBERS = re.compile(r"data|_stable_baselines3_version|system_info\.txt|"
                           r"pytorch_variables\.pth|(policy|actor|critic)(\.optimizer)?\.pth|"
                           r"ent_coef_optimizer\.pth|fluidgrip/(train|vecnormalize)\.json")
MAX_WIDTH = 4096                  # units of one layer
MAX_DEPTH = 16                    # layers of one network
MAX_PARAMS = 20_000_000           # ~40x SAC's default 256x256 actor-critic
# SB3's default net_arch per algorithm, where the file declares none
DEFAULT_ARCH = {"PPO": [64, 64], "A2C": [64, 64], "SAC": [256, 256], "TD3": [400, 300],
                "DDPG": [400, 300]}


def _one_line(exc: BaseException) -> str:
    """An exception as one line, without torch's advice to unpickle the file."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if "weights_only" in text or "WeightsUnpickler" in text:
        text = "the weights hold objects other than tensors"
    return f"{type(exc).__name__}: {text[:200]}"


def _check_declared(path: str, zf: zipfile.ZipFile) -> None:
    """The members' names and declared sizes, read from the zip's directory alone."""
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ValueError(f"--policy {path!r} has {len(infos)} members; a saved SB3 model has "
                         f"at most {MAX_MEMBERS}")
    unknown = sorted(i.filename for i in infos if not KNOWN_MEMBERS.fullmatch(i.filename))
    if unknown:
        raise ValueError(f"--policy {path!r} holds members that no saved SB3 model has: "
                         f"{str(unknown)[:120]}")
    for info in infos:
        cap = (MAX_DATA_BYTES if info.filename == "data" else
               normalization.MAX_BYTES if info.filename.startswith("fluidgrip/") else
               MAX_MEMBER_BYTES)
        if info.file_size > cap:
            raise ValueError(f"--policy {path!r}: member {info.filename!r} is "
                             f"{info.file_size} bytes, more than the {cap} accepted")
    total = sum(i.file_size for i in infos)
    if total > MAX_TOTAL_BYTES:
        raise ValueError(f"--policy {path!r} unpacks to {total} bytes, more than the "
                         f"{MAX_TOTAL_BYTES} accepted")


def _check_members(path: str, zf: zipfile.ZipFile) -> None:
    """Every member known and within its size, all within the total; then each one's bytes
    as declared and its CRC right."""
    _check_declared(path, zf)
    for info in zf.infolist():
        n = 0
        try:
            with zf.open(info) as fh:
                while chunk := fh.read(1 << 20):
                    n += len(chunk)
                    if n > info.file_size:
                        break
        except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError) as exc:
            raise ValueError(f"--policy {path!r}: member {info.filename!r} is damaged "
                             f"({_one_line(exc)})") from None
        if n != info.file_size:
            raise ValueError(f"--policy {path!r}: member {info.filename!r} holds other than "
                             f"its declared {info.file_size} bytes")


def _widths(net_arch, algo_name: str) -> list[list[int]]:
    """The hidden layers of each network that net_arch declares."""
    if net_arch is None:
        net_arch = DEFAULT_ARCH.get(algo_name, [64, 64])
    nets = list(net_arch.values()) if isinstance(net_arch, dict) else [net_arch]
    if isinstance(net_arch, dict) and not set(net_arch) <= {"pi", "vf", "qf"}:
        raise ValueError(f"net_arch keys must be among pi, vf, qf, got {sorted(net_arch)}")
    out = []
    for widths in nets:
        if not isinstance(widths, list) or len(widths) > MAX_DEPTH or not all(
                isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
                for w in widths):
            raise ValueError(f"net_arch must list at most {MAX_DEPTH} layer widths in "
                             f"1..{MAX_WIDTH}, got {str(widths)[:80]}")
        out.append(widths)
    return out


def _action_outputs(space) -> int:
    """Units of the policy's action head: the Box's size, or the logits of a (Multi)Discrete."""
    from gymnasium import spaces

    if isinstance(space, spaces.MultiDiscrete):
        return int(np.sum(space.nvec))
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    return int(np.prod(space.shape))


def check_architecture(path: str, data: dict, algo_name: str, n_obs: int, n_act: int) -> set:
    """Bound the network the file declares before anything is built; returns the sizes a
    weight may have."""
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"--policy {path!r}: policy_kwargs must be a JSON object")
    try:
        nets = _widths(kwargs.get("net_arch"), algo_name)
    except ValueError as exc:
        raise ValueError(f"--policy {path!r}: {exc}") from None
    n_critics = kwargs.get("n_critics", 2)
    if isinstance(n_critics, bool) or not isinstance(n_critics, int) or not 1 <= n_critics <= 10:
        raise ValueError(f"--policy {path!r}: n_critics must be an integer in 1..10, got "
                         f"{n_critics!r}")
    n_in = n_obs + n_act
    params = 0
    extra = set()
    if _recurrent(data):
        h = kwargs.get("lstm_hidden_size", 256)
        layers = kwargs.get("n_lstm_layers", 1)
        for name, v, hi in (("lstm_hidden_size", h, MAX_LSTM), ("n_lstm_layers", layers, 4)):
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise ValueError(f"--policy {path!r}: {name} must be an integer in 1..{hi}, "
                                 f"got {v!r}")
        # an actor and a critic LSTM: four gates over the input and the hidden state
        params += 2 * layers * 4 * h * (max(n_obs, h) + h + 2)
        extra = {h, 4 * h}
        n_in = max(n_in, h)
    for widths in nets:
        sizes = [n_in, *widths, max(n_act, 1)]
        params += sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    # actor, critics and the target networks of the off-policy algorithms: at most 3 + 2 n
    params *= 3 + 2 * n_critics
    if params > MAX_PARAMS:
        raise ValueError(f"--policy {path!r} declares a network of ~{params} parameters; at "
                         f"most {MAX_PARAMS} are accepted")
    return {n_obs, n_act, n_in, 1, *extra, *(w for widths in nets for w in widths)}


def check_weights(path: str, zf: zipfile.ZipFile, sizes: set) -> None:
    """The weights load as plain tensors (torch's weights_only) whose sizes the declared
    network has."""
    import io

    import torch

    try:
        state = torch.load(io.BytesIO(zf.read("policy.pth")), weights_only=True,
                           map_location="cpu")
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds
        raise ValueError(f"--policy {path!r}: policy.pth is no state dict of tensors "
                         f"({_one_line(exc)})") from None
    if not isinstance(state, dict):
        raise ValueError(f"--policy {path!r}: policy.pth is no state dict")
    total = 0
    for name, t in state.items():
        if not isinstance(t, torch.Tensor):
            raise ValueError(f"--policy {path!r}: policy.pth entry {str(name)[:60]!r} is no "
                             "tensor")
        total += t.numel()
        if t.dim() > 2 or any(d not in sizes for d in t.shape):
            raise ValueError(f"--policy {path!r}: weight {str(name)[:60]!r} of shape "
                             f"{tuple(t.shape)} does not fit the declared network")
    if total > MAX_PARAMS:
        raise ValueError(f"--policy {path!r} holds {total} weights; at most {MAX_PARAMS}")


def sidecar(path: str) -> dict:
    """What `fluidgrip train` wrote about the run of a model: {"train": train.json} from the
    model's folder, or from its parent for a checkpoint (`<run>/checkpoints/`); {} if none."""
    d = os.path.dirname(os.path.abspath(path))
    for folder in (d, os.path.dirname(d)):
        p = os.path.join(folder, "train.json")
        if os.path.isfile(p) and (folder == d or os.path.basename(d) == "checkpoints"):
            meta = normalization.read_json(p)
            if not isinstance(meta, dict):
                raise ValueError(f"{p}: not a JSON object")
            for k in ("env_id", "action_mode"):
                if k in meta and not isinstance(meta[k], str):
                    raise ValueError(f"{p}: {k} must be a string")
            return {"train": meta}
    return {}


def _peek(path: str) -> tuple[dict | None, dict | None]:
    """(the train.json inside the model zip, its `data` JSON), each None where the file has
    none; None, None for what is no readable zip (`load_model` names the fault)."""
    if not (os.path.isfile(path) and zipfile.is_zipfile(path)):
        return None, None
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError):
        return None, None
    with zf:
        _check_declared(path, zf)
        try:
            meta, _ = normalization.embedded(zf)
            data = (normalization.parse_json(zf.read("data"), f"--policy {path!r}: its 'data'")
                    if "data" in zf.namelist() else None)
        except (zipfile.BadZipFile, OSError, EOFError):
            return None, None
        except ValueError as exc:
            raise ValueError(f"--policy {path!r}: {exc}") from None
    return meta, data if isinstance(data, dict) else None


def run_record(path: str, action_mode: str | None = None,
               fallback_mode: str | None = None) -> dict:
    """How the model at `path` was trained (its train.json), as the evaluation rebuilds its env:
    from inside the zip, where `fluidgrip train` puts it, else from beside the model
    (`sidecar`). `action_mode` (the caller's --action-mode) says the mode where no record does,
    and must agree with one that does. With neither, `fallback_mode` (what the model's origin
    implies: an RL Zoo run trains on the env as registered), else the mode read off the model's
    action space; a space that fits more than one mode is refused."""
    from fluidgrip_env.baselines.wrapping import ACTION_MODES

    if not os.path.exists(path) and os.path.exists(path + ".zip"):
        path = path + ".zip"
    meta, data = _peek(path)
    if meta is None:
        meta = sidecar(path).get("train", {})
    recorded = meta.get("action_mode")
    if action_mode is not None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"--action-mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if recorded is not None and recorded != action_mode:
            raise ValueError(f"--action-mode {action_mode}: --policy {path!r} was trained in "
                             f"the {recorded} mode (its train.json)")
        return {**meta, "action_mode": action_mode}
    if recorded is not None or data is None:
        return meta
    if fallback_mode is not None:
        return {**meta, "action_mode": fallback_mode}
    space = data.get("action_space")
    kind = str(space.get(":type:", "")) if isinstance(space, dict) else ""
    if "MultiDiscrete" in kind:
        return {**meta, "action_mode": "phase"}  # only the phase mode's actions are discrete
    if "Box" in kind:
        raise ValueError(f"--policy {path!r}: its Box actions fit the reference and the "
                         "residual mode, and no train.json (inside the zip or beside it) says "
                         "which; pass --action-mode reference or --action-mode residual")
    return meta


def _statistics(path: str, env_id: str | None, inner_norm, vecnormalize: str | None):
    """(statistics, where they came from): the caller's `vecnormalize` file, else the zip's,
    else `normalization.find`'s."""
    if vecnormalize is not None:
        if not os.path.isfile(vecnormalize):
            raise FileNotFoundError(f"--vecnormalize {vecnormalize!r}: no such file")
        norm = (normalization.read_pickle(vecnormalize) if vecnormalize.endswith(".pkl")
                else normalization.read_json(vecnormalize))
        if not isinstance(norm, dict):
            raise ValueError(f"--vecnormalize {vecnormalize!r}: not a JSON object")
        return (None if norm.get("norm_obs", True) is False else norm), vecnormalize
    if inner_norm is not None:
        return inner_norm, f"{path}:{normalization.EMBEDDED_STATS}"
    return normalization.find(path, env_id)


class NormalizedPolicy:
    """An SB3 model behind the observation normalisation it was trained with."""

    def __init__(self, model, norm: dict | None, action_mode: str = "reference"):
        import numpy as np

        self.model = model
        self.action_mode = action_mode
        self.recurrent = type(model).__name__ == "RecurrentPPO"
        self._state = None
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        self._np = np
        if norm is not None:
            self._mean = np.asarray(norm["mean"], dtype=np.float64)
            self._std = np.sqrt(np.asarray(norm["var"], dtype=np.float64) + norm["epsilon"])
            self._clip = float(norm["clip_obs"])
        self._norm = norm is not None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's predict behind the normalisation. A recurrent model keeps its LSTM state here
        between calls where the caller passes none (the evaluation loop passes only
        `episode_start`, which resets it)."""
        obs = observation
        if self._norm:
            np = self._np
            obs = np.clip((np.asarray(obs, dtype=np.float64) - self._mean) / self._std,
                          -self._clip, self._clip).astype(np.float32)
        if not self.recurrent:
            return self.model.predict(obs, state=state, episode_start=episode_start,
                                      deterministic=deterministic)
        keep = state is None
        if keep:
            state = self._state
            if episode_start is None:
                episode_start = self._np.array([state is None])
        action, state = self.model.predict(obs, state=state, episode_start=episode_start,
                                           deterministic=deterministic)
        if keep:
            self._state = state
        return action, state


MAX_LSTM = 1024                   # units of a recurrent policy's LSTM


def _recurrent(data: dict) -> bool:
    """A RecurrentPPO file: its policy class is sb3-contrib's recurrent one (read from the
    JSON's plain `__module__` field, never unpickled)."""
    pc = data.get("policy_class")
    return isinstance(pc, dict) and pc.get("__module__") == "sb3_contrib.common.recurrent.policies"


def _algorithm(data: dict):
    import stable_baselines3 as sb3

    if _recurrent(data):
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError:
            raise ValueError("loading a RecurrentPPO model needs sb3-contrib: "
                             "pip install 'fluidgrip-env[rl]'") from None
        return RecurrentPPO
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


def load_model(path: str, env, *, action_mode: str | None = None,
               vecnormalize: str | None = None):
    """Load a saved SB3 model (.zip) that fits `env`'s spaces; never unpickles the file.
    `action_mode` and `vecnormalize` are the caller's --action-mode and --vecnormalize (see
    `run_record` and `_statistics`)."""
    if not os.path.exists(path) and os.path.exists(path + ".zip"):
        path = path + ".zip"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"--policy {path!r}: no such file (expected 'petri-net', "
                                "'no-coordination' or the path of a saved SB3 model .zip)")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"--policy {path!r} is not a saved SB3 model (not a zip archive)")
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise ValueError("loading a saved model needs stable-baselines3: "
                         "pip install 'fluidgrip-env[rl]'") from None
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"--policy {path!r} is not a readable zip ({_one_line(exc)})") from None
    with zf:
        missing = REQUIRED_MEMBERS - set(zf.namelist())
        if missing:
            raise ValueError(f"--policy {path!r} is a zip archive but not a saved SB3 model "
                             f"(missing {sorted(missing)})")
        _check_members(path, zf)
        data = normalization.parse_json(zf.read("data"), f"--policy {path!r}: its 'data' member")
        if not isinstance(data, dict):
            raise ValueError(f"--policy {path!r}: its 'data' member is not a JSON object")
        algo = _algorithm(data)
        if algo is None:
            raise ValueError(f"--policy {path!r}: not a PPO, RecurrentPPO, SAC, TD3, DDPG or "
                             "A2C model")
        for key, space in (("observation_space", env.observation_space),
                           ("action_space", env.action_space)):
            entry = data.get(key)
            shape = entry.get("_shape") if isinstance(entry, dict) else None
            shape = tuple(shape) if isinstance(shape, list) else ()
            if shape != space.shape:
                raise ValueError(f"--policy {path!r} was trained with {key} of shape {shape}; "
                                 f"this env has {space.shape} (other env version or options)")
        custom = {
            "policy_class": algo.policy_aliases[
                "MlpLstmPolicy" if _recurrent(data) else "MlpPolicy"],
            "observation_space": env.observation_space, "action_space": env.action_space,
            "lr_schedule": lambda _: 0.0, "learning_rate": 0.0, "clip_range": lambda _: 0.0,
            "clip_range_vf": None, "exploration_schedule": lambda _: 0.0,
            "rollout_buffer_class": None, "replay_buffer_class": None, "action_noise": None,
            "_last_obs": None, "_last_original_obs": None, "_last_episode_starts": None,
            "ep_info_buffer": deque(maxlen=100), "ep_success_buffer": deque(maxlen=100),
            # SB3's load hands a stored `env` to gym.make, which imports the module it names
            "env": None,
        }
        if "train_freq" in data:
            from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

            custom["train_freq"] = TrainFreq(1, TrainFrequencyUnit.STEP)
        pickled = sorted(k for k, v in data.items()
                         if isinstance(v, dict) and ":serialized:" in v and k not in custom)
        if pickled:
            raise ValueError(f"--policy {path!r} holds pickled entries {pickled} that would "
                             "run code on loading; refused")
        n_obs = int(np.prod(env.observation_space.shape))
        n_act = _action_outputs(env.action_space)
        sizes = check_architecture(path, data, algo.__name__, n_obs, n_act)
        sizes.add(int(np.prod(env.action_space.shape or (1,))))
        check_weights(path, zf, sizes)
        try:
            _, inner_norm = normalization.embedded(zf)
        except ValueError as exc:
            raise ValueError(f"--policy {path!r}: {exc}") from None
    meta = run_record(path, action_mode)
    u = env.unwrapped
    env_id = u.spec.id if u.spec is not None else None
    trained_on = meta.get("env_id")
    if trained_on is not None and env_id is not None and trained_on != env_id:
        raise ValueError(f"--policy {path!r} was trained on {trained_on}, not {env_id} "
                         "(another env version)")
    norm, source = _statistics(path, env_id, inner_norm, vecnormalize)
    if norm is not None:
        normalization.check(norm, n_obs, source)
    elif source is None:
        d = os.path.dirname(os.path.abspath(path))
        names = ", ".join(os.path.relpath(p, d) for p in normalization.candidates(path, env_id))
        if why := normalization.trained_with(path, meta, env_id):
            raise ValueError(f"--policy {path!r} was trained with observation normalisation "
                             f"({why}) but its statistics are not beside it (looked for "
                             f"{names}); copy them with the model, or pass --vecnormalize PATH")
        warnings.warn(f"--policy {path!r}: no observation-normalisation statistics, neither in "
                      f"the zip nor beside it ({names}): scored on raw observations (pass "
                      "--vecnormalize PATH if it was trained behind VecNormalize)", stacklevel=2)
    try:
        model = algo.load(path, custom_objects=custom, device="cpu")
    except Exception as exc:  # noqa: BLE001 - SB3 raises many kinds; the user needs one message
        raise ValueError(f"--policy {path!r} could not be loaded as {algo.__name__}: "
                         f"{_one_line(exc)}") from None
    return NormalizedPolicy(model, norm, meta.get("action_mode", "reference"))
