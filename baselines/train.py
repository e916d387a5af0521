"""Training stable-baselines3 agents on a FluidGrip id (`fluidgrip train`).

The training envs are the native vector env behind SB3's VecEnv (`native_vec`), or with
`--vec dummy` (and for frame-stacked observations) SB3's DummyVecEnv of single envs: the same
trajectories, bit for bit. With `--dagger R` the policy is first cloned from the Petri net
(`dagger`), and `--timesteps 0` keeps the clone alone.

Hyperparameters come from `baselines/hyperparams/<algo>.yml` (RL Zoo's format, keyed by env id,
read with a safe YAML loader). Observations are normalised with VecNormalize; its statistics are
saved beside the model and beside every checkpoint as plain JSON (`vecnormalize.json`,
`model_vecnormalize_<N>_steps.json`: what `fluidgrip evaluate --policy` reads first) and as SB3's
pickles for SB3 tools. train.json is written at the start and again at the end. The evaluation
callback scores held-out random objects (env seeds far from the training seeds) and logs SB3's
success rate from `info["is_success"]`.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import shutil
import time
from importlib import resources

import gymnasium as gym
import numpy as np
import yaml

import fluidgrip_env
from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines.dagger import check_dagger, dagger, expert_for
from fluidgrip_env.baselines.hyperparam_check import check_hyperparams, policy_kwargs_of
from fluidgrip_env.baselines.normalization import embed, statistics
from fluidgrip_env.baselines.wrapping import ACTION_MODES, agent_env
from fluidgrip_env.params import check_integer
from fluidgrip_env.policies.residual import DEFAULT_SCALE
from fluidgrip_env.versions import with_time_limit

ALGOS = ("ppo", "sac", "td3", "rppo")  # rppo: sb3-contrib's RecurrentPPO (an LSTM policy)
DISCRETE = ("ppo", "rppo")  # the algorithms that take the phase mode's discrete actions
MAX_DAGGER_ROUNDS, MAX_DAGGER_EPISODES = 20, 10_000
VECS = ("auto", "native", "dummy")  # the training envs: see train()
HELDOUT_SEED = 1_000_000  # evaluation/benchmark objects are drawn from env seeds from here on


# what a run writes into its --out (`--overwrite` removes these, and only these)
RUN_OUTPUTS = ("model.zip", "train.json", "vecnormalize.json", "vecnormalize.pkl",
               "checkpoints", "eval", "tb")


def hyperparams_text(algo: str, path: str | None = None, action_mode: str = "reference") -> str:
    """The YAML text of `path`, or of the packaged file: `<algo>.yml`, or
    `<algo>_<action_mode>.yml` where the package has one (ppo_residual.yml)."""
    if algo not in ALGOS:
        raise ValueError(f"--algo must be one of {ALGOS}, got {algo!r}")
    if path is None:
        hp_dir = resources.files("fluidgrip_env.baselines.hyperparams")
        own = hp_dir.joinpath(f"{algo}_{action_mode}.yml")
        return (own if own.is_file() else hp_dir.joinpath(f"{algo}.yml")).read_text()
    with open(path) as fh:
        return fh.read()


def hyperparams_digest(algo: str, path: str | None = None,
                       action_mode: str = "reference") -> str:
    """SHA-1 of the hyperparameter file a run uses: train.json records it, and the training
    matrix refuses to call a run trained with another file finished."""
    return hashlib.sha1(hyperparams_text(algo, path, action_mode).encode()).hexdigest()


def check_out(out: str, overwrite: bool, remove: bool = False) -> None:
    """ValueError where `out` holds a run and `overwrite` was not asked; with it and `remove`,
    the run's outputs (RUN_OUTPUTS) are removed, nothing else in the folder."""
    held = [f for f in RUN_OUTPUTS if os.path.exists(os.path.join(out, f))]
    if held and not overwrite:
        raise ValueError(f"--out {out} holds a run trained before ({', '.join(held)}); train "
                         "into another --out, or pass --overwrite to replace it (a single run "
                         "is not resumed; `fluidgrip train-matrix` resumes a matrix's runs)")
    for f in held if remove else ():
        p = os.path.join(out, f)
        shutil.rmtree(p) if os.path.isdir(p) else os.unlink(p)


def load_hyperparams(algo: str, env_id: str = LATEST, path: str | None = None,
                     action_mode: str = "reference") -> dict:
    """The RL Zoo hyperparameters of `algo` for `env_id` (`hyperparams_text`'s file)."""
    text = hyperparams_text(algo, path, action_mode)
    try:
        table = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"hyperparameter file for {algo}: not valid YAML ({exc})") from None
    if not isinstance(table, dict) or env_id not in table:
        raise ValueError(f"hyperparameter file for {algo} has no entry {env_id!r}")
    return dict(table[env_id])


def make_env(env_kwargs: dict, action_mode: str, residual_scale: float = DEFAULT_SCALE,
             frame_stack: int = 1, env_id: str = LATEST):
    return agent_env(gym.make(env_id, **with_time_limit(env_kwargs)), action_mode, residual_scale,
                     frame_stack)


def algorithm_class(algo: str):
    if algo == "rppo":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError:
            raise ValueError("--algo rppo needs sb3-contrib: pip install 'fluidgrip-env[rl]'"
                             ) from None
        return RecurrentPPO
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")


def _normalize_kwargs(value, what: str = "hyperparameter file") -> dict | None:
    """VecNormalize's arguments of RL Zoo's `normalize` entry (a bool, a mapping or its
    Python literal); ValueError naming the entry otherwise."""
    if value is None or value is False:
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": False}
    try:
        out = ast.literal_eval(value) if isinstance(value, str) else value
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        out = None
    if not isinstance(out, dict) or not set(out) <= set(NORMALIZE_KEYS):
        raise ValueError(f"{what}: normalize must be true, false or a mapping of "
                         f"{', '.join(NORMALIZE_KEYS)}, got {value!r}")
    return dict(out)


def train(algo: str, timesteps: int, seed: int, out: str, *, scenario="random",
          action_mode: str = "reference", progress: bool = True, eval_freq: int | None = None,
          eval_episodes: int = 5, hyperparams: str | None = None, n_envs: int | None = None,
          threads: int = 1, residual_scale: float = DEFAULT_SCALE,
          frame_stack: int = 1, overwrite: bool = False, verbose: int = 0,
          env_id: str = LATEST, dagger_rounds: int = 0, dagger_episodes: int = 50,
          vec: str = "auto", trained_agent: str | None = None) -> dict:
    """Train `algo` on `env_id` into `out`; a folder that holds a run is refused unless
    `overwrite`. `verbose` 1 prints SB3's log table. With `dagger_rounds` > 0 the policy is
    first fitted to the Petri net by DAgger (`baselines.dagger`: `dagger_episodes` a round on
    the training envs), then trained by `algo` for `timesteps` more env-steps (0: the clone
    alone, which `algo`'s policy class holds). `vec`: the training envs as the native vector
    env (`native_vec`; the same trajectories, bit for bit, at one compiled step for all rows)
    or SB3's DummyVecEnv of single envs ("dummy"); "auto" takes the native one unless the
    observations are frame-stacked. `trained_agent` (a run folder or its model zip, RL Zoo's
    `--trained-agent`): training goes on from that run's weights and observation statistics for
    `timesteps` more env-steps, under this run's hyperparameters (a curriculum: another reward
    or budget); it must have been trained with the same algorithm, action mode, env and
    spaces."""
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecNormalize

    if action_mode not in ACTION_MODES:
        raise ValueError(f"--action-mode must be one of {ACTION_MODES}, got {action_mode!r}")
    if action_mode == "phase" and algo not in DISCRETE:
        raise ValueError(f"--action-mode phase needs discrete actions: use --algo ppo or "
                         f"rppo, not {algo}")
    # 0 only with --dagger: the clone alone
    check_integer("--timesteps", timesteps, 0 if dagger_rounds else 1, 10**10)
    if env_id not in ENV_IDS:
        raise ValueError(f"--env must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    if vec not in VECS:
        raise ValueError(f"--vec must be one of {VECS}, got {vec!r}")
    if vec == "native" and frame_stack > 1:
        raise ValueError(f"--vec native needs --frame-stack 1 (the stack is Gymnasium's "
                         f"wrapper of single envs), got {frame_stack}; use --vec dummy")
    vec = vec if vec != "auto" else ("native" if frame_stack == 1 else "dummy")
    check_integer("--dagger", dagger_rounds, 0, MAX_DAGGER_ROUNDS)
    check_integer("--dagger-episodes", dagger_episodes, 1, MAX_DAGGER_EPISODES)
    if dagger_rounds:
        check_dagger(action_mode, frame_stack)
    start = _trained_agent(trained_agent, algo, action_mode, env_id, residual_scale,
                           frame_stack) if trained_agent is not None else None
    if start is not None and dagger_rounds:
        raise ValueError("--trained-agent and --dagger both set the start of training; "
                         "give one")
    check_out(out, overwrite, remove=False)  # before anything is built
    torch.set_num_threads(threads)
    hp = load_hyperparams(algo, env_id, path=hyperparams, action_mode=action_mode)
    what = f"--hyperparams {hyperparams}" if hyperparams else f"hyperparameter file for {algo}"
    cls = algorithm_class(algo)
    check_hyperparams(cls, hp, what)
    hp.pop("n_timesteps", None)
    n_envs = int(n_envs or hp.pop("n_envs", 1))
    hp.pop("n_envs", None)
    norm = _normalize_kwargs(hp.pop("normalize", None), what)
    if isinstance(hp.get("policy_kwargs"), str):  # RL Zoo writes them as a Python literal
        try:
            hp["policy_kwargs"] = dict(ast.literal_eval(hp["policy_kwargs"]))
        except (ValueError, SyntaxError, TypeError):
            raise ValueError(f"{what}: policy_kwargs must be a dict literal such as "
                             f"\"{{'log_std_init': -2.0}}\", got {hp['policy_kwargs']!r}") from None
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = policy_kwargs_of(hp["policy_kwargs"], cls.__name__, what)
    policy = hp.pop("policy", "MlpPolicy")
    env_kwargs = dict(hp.pop("env_kwargs", {}) or {})
    env_kwargs["scenario"] = scenario
    noise_type = hp.pop("noise_type", None)
    noise_std = hp.pop("noise_std", 0.1)
    # the scale and the stack depth are checked before anything is built or removed
    make_env({}, action_mode, residual_scale, frame_stack, env_id).close()
    check_out(out, overwrite, remove=True)
    os.makedirs(out, exist_ok=True)
    # the evaluation env is built as the training env (SB3 syncs their normalisation along
    # the two wrapper chains)
    eval_kwargs = {**env_kwargs, "scenario": "random"}
    if vec == "native":
        from fluidgrip_env.baselines.native_vec import native_vec_env

        venv = native_vec_env(env_id, n_envs, seed, action_mode, residual_scale, **env_kwargs)
        eval_env = native_vec_env(env_id, 1, HELDOUT_SEED + seed, action_mode, residual_scale,
                                  **eval_kwargs)
    else:
        venv = make_vec_env(lambda: make_env(env_kwargs, action_mode, residual_scale,
                                             frame_stack, env_id), n_envs=n_envs, seed=seed)
        eval_env = make_vec_env(lambda: make_env(eval_kwargs, action_mode, residual_scale,
                                                 frame_stack, env_id),
                                n_envs=1, seed=HELDOUT_SEED + seed)
    if norm:
        venv = VecNormalize(venv, **norm)
        eval_env = VecNormalize(eval_env, training=False, **norm)
    if noise_type == "normal":
        n = venv.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), noise_std * np.ones(n))
    if algo in DISCRETE:
        hp["n_steps"] = min(int(hp.get("n_steps", 2048)), max(8, timesteps // n_envs))
        hp["batch_size"] = min(int(hp.get("batch_size", 64)), hp["n_steps"] * n_envs)
    if "learning_starts" in hp:
        hp["learning_starts"] = min(int(hp["learning_starts"]), max(1, timesteps // 2))
    model = cls(policy, venv, seed=seed, device="cpu", verbose=verbose,
                tensorboard_log=os.path.join(out, "tb"), **hp)
    if start is not None:
        _start_from(model, venv if norm else None, start)
    eval_freq = eval_freq or max(timesteps // (10 * n_envs), 1)
    meta = {"algo": algo, "seed": seed, "timesteps": timesteps, "wall_s": None,
            "action_mode": action_mode, "scenario": scenario, "env_id": env_id,
            "residual_scale": residual_scale if action_mode == "residual" else None,
            "frame_stack": frame_stack, "dagger": None, "vec": vec,
            "trained_agent": None if start is None else {
                "path": start["path"], "timesteps": start["record"].get(
                    "timesteps_run", start["record"].get("timesteps"))},
            "fluidgrip_env": fluidgrip_env.__version__, "n_envs": n_envs,
            "normalize": norm, "hyperparams": {k: _json_value(v) for k, v in hp.items()},
            "hyperparams_sha1": hyperparams_digest(algo, hyperparams, action_mode),
            # the env's arguments beyond the scenario (reward weights, sensor noise, ...)
            "env_kwargs": {k: _json_value(v) for k, v in env_kwargs.items() if k != "scenario"}}
    # written now too, so that a checkpoint of a run still going (or killed) says how it was
    # trained, normalisation included
    _write_json(os.path.join(out, "train.json"), meta)
    callbacks = [
        checkpoint_callback(meta, save_freq=max(timesteps // (4 * n_envs), 1),
                            save_path=os.path.join(out, "checkpoints"), name_prefix="model",
                            save_vecnormalize=bool(norm)),
        timed_eval_callback(eval_env, n_eval_episodes=eval_episodes, eval_freq=eval_freq,
                            log_path=os.path.join(out, "eval"), deterministic=True,
                            verbose=1 if verbose else 0),
    ]
    if dagger_rounds:
        expert = expert_for(make_env({**env_kwargs}, "reference", env_id=env_id).unwrapped,
                            action_mode)
        meta["dagger"] = dagger(model, venv, expert, dagger_rounds, dagger_episodes, seed)
        _write_json(os.path.join(out, "train.json"), meta)
        # the clone before any RL step, as the checkpoint of step 0 (eval_checkpoints scores it)
        save_checkpoint(model, venv if norm else None, meta, os.path.join(out, "checkpoints"), 0)
    t0 = time.perf_counter()
    if timesteps:
        model.learn(timesteps, callback=callbacks, progress_bar=progress)
    wall = time.perf_counter() - t0
    meta["wall_s"] = wall
    # what ran: SB3 finishes the rollout it is in, so an on-policy run takes whole rollouts
    # (n_steps x n_envs env-steps each) and may run past the budget asked
    meta["timesteps_run"] = int(model.num_timesteps) if timesteps else 0
    model.save(os.path.join(out, "model.zip"))
    stats = statistics(venv) if norm else None
    embed(os.path.join(out, "model.zip"), meta, stats)
    if norm:
        venv.save(os.path.join(out, "vecnormalize.pkl"))
        _write_json(os.path.join(out, "vecnormalize.json"), stats)
    _write_json(os.path.join(out, "train.json"), meta)
    return meta


def _trained_agent(path: str, algo: str, action_mode: str, env_id: str,
                   residual_scale: float, frame_stack: int) -> dict:
    """The model zip and record of a `fluidgrip train` run to go on from, checked against this
    run's settings (one-line errors)."""
    from fluidgrip_env.baselines.sb3_models import run_record

    zip_path = os.path.join(path, "model.zip") if os.path.isdir(path) else path
    if not os.path.isfile(zip_path):
        raise FileNotFoundError(f"--trained-agent {path!r}: no model.zip of a finished run")
    record = run_record(zip_path)
    theirs = {"algo": record.get("algo"), "action mode": record.get("action_mode"),
              "env": record.get("env_id"), "frame stack": record.get("frame_stack") or 1}
    mine = {"algo": algo, "action mode": action_mode, "env": env_id, "frame stack": frame_stack}
    if action_mode == "residual":
        theirs["residual scale"] = record.get("residual_scale")
        mine["residual scale"] = residual_scale
    for key, v in mine.items():
        if theirs[key] != v:
            raise ValueError(f"--trained-agent {path!r} was trained with {key} {theirs[key]!r}, "
                             f"this run asks {v!r}")
    return {"path": zip_path, "record": record}


def _start_from(model, venv, start: dict) -> None:
    """`model` takes the trained agent's weights (SB3's set_parameters: tensors only, nothing
    unpickled), and `venv` (a VecNormalize, or None) its observation statistics, counted as the
    env-steps they were gathered over."""
    import zipfile

    from fluidgrip_env.baselines import normalization
    from fluidgrip_env.baselines.sb3_models import _statistics

    try:
        model.set_parameters(start["path"], exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as exc:  # another network than this run's
        first = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"--trained-agent {start['path']!r}: its network does not fit this "
                         f"run's policy ({first})") from None
    if venv is None:
        return
    with zipfile.ZipFile(start["path"]) as zf:
        inner = normalization.embedded(zf)[1]
    # where the evaluation finds them: the zip's (the run's final ones), else a file beside it
    norm, _ = _statistics(start["path"], start["record"].get("env_id"), inner, None)
    if norm is None:
        raise ValueError(f"--trained-agent {start['path']!r}: no observation statistics, "
                         "but this run normalises its observations")
    mean, var = np.asarray(norm["mean"], float), np.asarray(norm["var"], float)
    if mean.shape != venv.obs_rms.mean.shape:
        raise ValueError(f"--trained-agent {start['path']!r}: its observations have "
                         f"{mean.size} entries, this run's {venv.obs_rms.mean.size}")
    venv.obs_rms.mean, venv.obs_rms.var = mean, var
    steps = start["record"].get("timesteps_run") or start["record"].get("timesteps") or 1
    venv.obs_rms.count = float(steps)


def _json_value(v):
    """A hyperparameter as JSON: numbers, strings, bools, lists and dicts as they are, anything
    else (an action-noise object) as its repr."""
    try:
        json.dumps(v, allow_nan=False)
        return v
    except (TypeError, ValueError):
        return repr(v)


def _write_json(path: str, obj) -> None:
    from fluidgrip_env.baselines.results_store import atomic_write

    atomic_write(path, json.dumps(obj, indent=2) + "\n")


def timed_eval_callback(eval_env, **kwargs):
    """SB3's EvalCallback that also records the wall time since training began at every
    evaluation (`eval/wall_s.npy`, beside its evaluations.npz): learning curves against
    wall-clock as well as env-steps."""
    from stable_baselines3.common.callbacks import EvalCallback

    class TimedEval(EvalCallback):
        def _on_training_start(self) -> None:
            super()._on_training_start()
            self._t0 = time.perf_counter()
            self._walls: list[float] = []

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            go_on = super()._on_step()
            if due and self.log_path is not None:
                self._walls.append(time.perf_counter() - self._t0)
                np.save(os.path.join(os.path.dirname(self.log_path), "wall_s.npy"),
                        np.array(self._walls))
            return go_on

    return TimedEval(eval_env, **kwargs)


def save_checkpoint(model, vecnormalize, meta: dict, folder: str, steps: int) -> None:
    """A checkpoint as `checkpoint_callback` writes it (model_<steps>_steps.zip with train.json
    and the statistics inside, the statistics beside it as JSON), outside SB3's callbacks."""
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"model_{steps}_steps.zip")
    model.save(path)
    stats = statistics(vecnormalize) if vecnormalize is not None else None
    embed(path, meta, stats)
    if stats is not None:
        _write_json(os.path.join(folder, f"model_vecnormalize_{steps}_steps.json"), stats)


def checkpoint_callback(meta: dict, **kwargs):
    """SB3's CheckpointCallback; every checkpoint zip also holds the run's train.json and the
    normalisation statistics (`normalization.embed`), and beside each VecNormalize pickle the
    same statistics lie as JSON (`<prefix>_vecnormalize_<N>_steps.json`)."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    class Checkpoints(CheckpointCallback):
        def _on_step(self) -> bool:
            go_on = super()._on_step()
            if self.n_calls % self.save_freq == 0:
                venv = self.model.get_vec_normalize_env()
                stats = statistics(venv) if venv is not None else None
                embed(self._checkpoint_path(extension="zip"), meta, stats)
                if stats is not None:
                    _write_json(self._checkpoint_path("vecnormalize_", extension="json"), stats)
            return go_on

    return Checkpoints(**kwargs)
