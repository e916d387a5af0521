"""Observation-normalisation statistics of a saved model: found where `fluidgrip train`, SB3's
CheckpointCallback and RL Zoo put them, read without running anything from the files.

A model trained behind VecNormalize acts on normalised observations; evaluated on raw ones it
gives other actions without a warning. So the loader takes the statistics from the first of:
- the model file itself: `fluidgrip train` adds `fluidgrip/train.json` and
  `fluidgrip/vecnormalize.json` to every model and checkpoint zip it saves (SB3 ignores members
  it does not know), so a copied model keeps them;
- `vecnormalize.json` beside `model.zip` (what `fluidgrip train` writes, plain JSON);
- `<prefix>_vecnormalize_<N>_steps.json` or `.pkl` beside a checkpoint `<prefix>_<N>_steps.zip`;
- `vecnormalize.pkl` beside the model, or in the folder RL Zoo names after the env or the model.
SB3's `.pkl` is a pickle of the VecNormalize wrapper: it is read by an unpickler that builds
numpy arrays and plain records only, and refuses any other global the file names. A model whose
run says it was trained with normalisation (its embedded or adjacent `train.json`, RL Zoo's
`config.yml`) and that has none of these is refused.
"""

from __future__ import annotations

import functools
import glob
import io
import json
import math
import os
import pickle
import re

# what a run's records can hold: train.json's options and hyperparameters (about 1 KB), and an
# observation's mean and variance (63 numbers each, about 3 KB as JSON)
MAX_BYTES = 1 << 20
MAX_ARRAY_BYTES = 1 << 16         # one pickled array: 8000 doubles, ~60 observations' worth
# what an SB3 vecnormalize.pkl refers to: numpy's array rebuilding, and classes whose fields we
# read (built as plain records, never as the real classes)
_NUMPY = {("numpy", "dtype"), ("numpy", "ndarray"), ("numpy._core.multiarray", "_reconstruct"),
          ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "scalar"),
          ("numpy.core.multiarray", "scalar")}
_RECORDS = {("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
            ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
            ("gymnasium.spaces.box", "Box"), ("gymnasium.spaces.dict", "Dict"),
            ("numpy.random._pcg64", "PCG64"), ("numpy.random.bit_generator", "SeedSequence"),
            ("collections", "OrderedDict")}
_CTORS = {("numpy.random._pickle", "__generator_ctor"),
          ("numpy.random._pickle", "__bit_generator_ctor"),
          ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence")}


class _Record:
    """A pickled object's fields, nothing else."""

    def __setstate__(self, state):
        if isinstance(state, dict):
            self.__dict__.update(state)


def _record(*args, **kwargs):
    return _Record()


def _bounded(shape, dtype, what: str) -> None:
    """Refuse an array larger than MAX_ARRAY_BYTES before numpy allocates it."""
    import numpy as np

    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    if not all(isinstance(n, (int, np.integer)) and n >= 0 for n in shape):
        raise pickle.UnpicklingError(f"{what} of shape {shape!r}")
    size = math.prod(int(n) for n in shape) * np.dtype(dtype).itemsize
    if size > MAX_ARRAY_BYTES:
        raise pickle.UnpicklingError(f"{what} of {size} bytes, more than the "
                                     f"{MAX_ARRAY_BYTES} accepted")


@functools.cache
def _checked_array_class():
    import numpy as np

    class Checked(np.ndarray):
        """An ndarray whose pickled state is bounded before its buffer is allocated."""

        def __setstate__(self, state):
            if not (isinstance(state, tuple) and len(state) in (4, 5)):
                raise pickle.UnpicklingError("an array with a malformed state")
            _bounded(state[-4], state[-3], "an array")
            super().__setstate__(state)

    return Checked


def _reconstruct(cls, shape, dtype):
    try:
        from numpy._core.multiarray import _reconstruct as real
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _reconstruct as real

    _bounded(shape, dtype, "an array")
    return real(_checked_array_class(), shape, dtype)


def _ndarray(shape, dtype=float, *args, **kwargs):
    import numpy as np

    _bounded(shape, dtype, "an array")
    return np.ndarray(shape, dtype, *args, **kwargs)


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if (module, name) in _NUMPY and name == "_reconstruct":
            return _reconstruct
        if (module, name) == ("numpy", "ndarray"):
            return _ndarray
        if (module, name) in _NUMPY:
            return super().find_class(module, name)
        if (module, name) in _RECORDS:
            return _Record
        if (module, name) in _CTORS:
            return _record
        raise pickle.UnpicklingError(f"it refers to {module}.{name}")


def read_pickle(path: str) -> dict:
    """The statistics of SB3's VecNormalize pickle, as vecnormalize.json holds them."""
    if os.path.getsize(path) > MAX_BYTES:
        raise ValueError(f"{path}: larger than {MAX_BYTES} bytes")
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        obj = _SafeUnpickler(io.BytesIO(raw)).load()
        rms = obj.obs_rms
        out = {"mean": rms.mean.tolist(), "var": rms.var.tolist(),
               "clip_obs": float(obj.clip_obs), "epsilon": float(obj.epsilon),
               "norm_obs": bool(getattr(obj, "norm_obs", True))}
    except (pickle.UnpicklingError, AttributeError, TypeError, ValueError, EOFError,
            RecursionError, MemoryError, IndexError, KeyError) as exc:
        raise ValueError(f"{path}: not a VecNormalize file that can be read safely "
                         f"({type(exc).__name__}: {str(exc)[:120]})") from None
    return out


def parse_json(raw: bytes, what: str):
    """JSON from bytes, or a one-line ValueError naming `what` (deep nesting included)."""
    try:
        return json.loads(raw)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        text = str(exc).splitlines()[0][:120] if str(exc) else ""
        raise ValueError(f"{what} is not JSON ({type(exc).__name__}: {text})") from None


def read_json(path: str):
    if os.path.getsize(path) > MAX_BYTES:
        raise ValueError(f"{path}: larger than {MAX_BYTES} bytes")
    with open(path, "rb") as fh:
        return parse_json(fh.read(), path)


EMBEDDED_TRAIN = "fluidgrip/train.json"
EMBEDDED_STATS = "fluidgrip/vecnormalize.json"


def embed(path: str, meta: dict, stats: dict | None) -> None:
    """Add the run's train.json (and the statistics) to a saved model zip."""
    import zipfile

    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(EMBEDDED_TRAIN, json.dumps(meta))
        if stats is not None:
            zf.writestr(EMBEDDED_STATS, json.dumps(stats))


def embedded(zf) -> tuple[dict | None, dict | None]:
    """(train.json, statistics) that `embed` added to an open model zip, else None each."""
    out = []
    names = set(zf.namelist())
    for member in (EMBEDDED_TRAIN, EMBEDDED_STATS):
        if member not in names:
            out.append(None)
            continue
        value = parse_json(zf.read(member), f"member {member!r}")
        if not isinstance(value, dict):
            raise ValueError(f"member {member!r} is not a JSON object")
        out.append(value)
    return out[0], out[1]


def candidates(path: str, env_id: str | None = None) -> list[str]:
    """Where the statistics of the model at `path` may lie, in the order they are tried."""
    d = os.path.dirname(os.path.abspath(path))
    stem = os.path.basename(path)[:-4] if path.endswith(".zip") else os.path.basename(path)
    out = [os.path.join(d, "vecnormalize.json")]
    m = re.fullmatch(r"(.*)_(\d+)_steps", stem)
    if m:
        for ext in ("json", "pkl"):
            out.append(os.path.join(d, f"{m.group(1)}_vecnormalize_{m.group(2)}_steps.{ext}"))
    out.append(os.path.join(d, "vecnormalize.pkl"))
    for sub in dict.fromkeys(s for s in (env_id, stem) if s):
        out.append(os.path.join(d, sub, "vecnormalize.pkl"))
    return out


def find(path: str, env_id: str | None = None) -> tuple[dict | None, str | None]:
    """(statistics, the file they came from), or (None, None)."""
    for p in candidates(path, env_id):
        if os.path.isfile(p):
            norm = read_pickle(p) if p.endswith(".pkl") else read_json(p)
            if not isinstance(norm, dict):
                raise ValueError(f"{p}: not a JSON object")
            if norm.get("norm_obs", True) is False:
                return None, p  # a VecNormalize of the rewards only: observations are raw
            return norm, p
    return None, None


def zoo_config(path: str) -> dict:
    """An RL Zoo config.yml or args.yml (an OrderedDict dumped as YAML) as a dict, read with a
    safe loader that knows only that one tag; {} where the file is missing, too large or no
    such document."""
    import yaml

    if not os.path.isfile(path) or os.path.getsize(path) > MAX_BYTES:
        return {}

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           lambda loader, node: loader.construct_sequence(node, deep=True))
    with open(path, errors="replace") as fh:
        try:
            doc = yaml.load(fh, Loader=Loader)  # noqa: S506 - a SafeLoader with one more tag
        except yaml.YAMLError:
            return {}
    pairs = doc[0] if isinstance(doc, list) and doc and isinstance(doc[0], list) else doc
    if isinstance(pairs, dict):
        return {k: v for k, v in pairs.items() if isinstance(k, str)}
    return {p[0]: p[1] for p in pairs or [] if isinstance(p, list) and len(p) == 2
            and isinstance(p[0], str)}


def _zoo_normalize(cfg: str):
    """The `normalize` entry of an RL Zoo config.yml, or None."""
    import ast

    value = zoo_config(cfg).get("normalize")
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return None
    return value


def trained_with(path: str, meta: dict | None, env_id: str | None = None) -> str | None:
    """Where the run says the model was trained with observation normalisation, else None."""
    if meta and meta.get("normalize"):
        norm = meta["normalize"]
        if not isinstance(norm, dict) or norm.get("norm_obs", True):
            return "train.json"
    d = os.path.dirname(os.path.abspath(path))
    for cfg in sorted(glob.glob(os.path.join(d, "*", "config.yml"))):  # RL Zoo: <run>/<env_id>/
        if os.path.getsize(cfg) > MAX_BYTES:
            continue
        norm = _zoo_normalize(cfg)
        if norm is True or (isinstance(norm, dict) and norm.get("norm_obs", True)):
            return os.path.relpath(cfg, d)
    return None


def check(norm: dict, n_obs: int, where: str) -> None:
    """mean and var of the observation's size, epsilon and clip_obs > 0."""
    for k in ("mean", "var", "epsilon", "clip_obs"):
        if k not in norm:
            raise ValueError(f"{where}: needs the key {k!r}")
    for k in ("mean", "var"):
        v = norm[k]
        if (not isinstance(v, list) or len(v) != n_obs
                or not all(isinstance(e, (int, float)) and not isinstance(e, bool)
                           and math.isfinite(e) for e in v)):
            raise ValueError(f"{where}: {k} must be a list of {n_obs} finite numbers")
    if min(norm["var"]) < 0:
        raise ValueError(f"{where}: var must be >= 0")
    for k in ("epsilon", "clip_obs"):
        v = norm[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise ValueError(f"{where}: {k} must be a finite number > 0, got {v!r}")


def statistics(venv) -> dict:
    """What vecnormalize.json holds, from a VecNormalize."""
    rms = venv.obs_rms
    return {"mean": rms.mean.tolist(), "var": rms.var.tolist(), "clip_obs": venv.clip_obs,
            "epsilon": venv.epsilon, "norm_obs": bool(venv.norm_obs)}
