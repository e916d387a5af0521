"""What a `--policy SPEC` names, resolved before any episode runs.

- `petri-net`, `no-coordination`: the scripted baselines, labelled by their names.
- A `fluidgrip train` run folder: its final `model.zip`, labelled as `run_group` names its
  train.json's run (group) and seed<N> (member).
- A model zip: that model, with the train.json inside the zip or beside it (labelled as a
  run's); where no record says the action mode, `--action-mode` does; else labelled by its name.
- An RL Zoo log folder (`logs/<algo>/<env id>_<n>/`): its final `<env id>.zip` (else
  `best_model.zip`), trained on the env as registered (the reference mode), labelled
  zoo-<algo> and seed<N> from its args.yml (else run<n>).
- `package.module:attr`: `attr(env)` for a class or a factory, as `PetriNetCoordination(env)`
  is built, or `attr` itself where it has SB3's `predict`; labelled by attr's name.

In Python, a policy object, class or factory can be passed itself instead of its SPEC.
"""

from __future__ import annotations

import glob
import importlib
import os
import re
from dataclasses import dataclass, field
from typing import Any

from fluidgrip_env.metrics import LC, NC
from fluidgrip_env.policies.residual import DEFAULT_SCALE

SCRIPTED = (LC, NC)  # the paper's runs with and without the low-level coordination
FORMS = ("petri-net, no-coordination, a `fluidgrip train` run folder, a saved SB3 model .zip, an "
         "RL Zoo log folder or a Python module:attr")
MODULE_ATTR = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")


@dataclass(frozen=True)
class PolicySpec:
    """A resolved policy: `kind` "scripted", "model" (a saved SB3 model at `target`) or
    "python" (`target` the object, class or factory); `record` how a model was trained (its
    train.json, {} where none); `group` and `member` its label in a benchmark."""

    text: str
    kind: str
    target: Any
    group: str
    member: str
    record: dict = field(default_factory=dict)

    def env_for(self, env):
        """The env as this policy sees it: a model's behind the wrappers of its record."""
        if self.kind != "model":
            return env
        from fluidgrip_env.baselines.wrapping import agent_env_for

        return agent_env_for(env, self.record)

    def build(self, env, model: dict | None = None):
        """The policy for `env` (the env as `env_for` gives it); `model`: the options of
        `sb3_models.load_model` (vecnormalize)."""
        if self.kind == "scripted":
            from fluidgrip_env.policies import NoCoordination, PetriNetCoordination

            return (PetriNetCoordination if self.target == "petri-net" else NoCoordination)(env)
        if self.kind == "model":
            from fluidgrip_env.baselines.sb3_models import load_model

            opts = dict(model or {})
            opts["action_mode"] = self.record.get("action_mode", opts.get("action_mode"))
            return load_model(self.target, env, **opts)
        return python_policy(self.text, self.target, env)


def python_policy(text: str, target, env):
    """An object with SB3's `predict`: `target` itself, or what it builds from the env."""
    policy = target
    if not callable(getattr(target, "predict", None)) or isinstance(target, type):
        if not callable(target):
            raise ValueError(f"--policy {text}: neither has SB3's predict nor builds a policy "
                             "from the env")
        try:
            policy = target(env)
        except Exception as exc:  # noqa: BLE001 - the user's code: one line naming it
            raise ValueError(f"--policy {text}: building it from the env raised "
                             f"{type(exc).__name__}: {str(exc)[:160]}") from None
    if not callable(getattr(policy, "predict", None)):
        raise ValueError(f"--policy {text}: what it builds has no predict(obs, ...) method")
    return policy


def resolve(spec, action_mode: str | None = None) -> PolicySpec:
    """The PolicySpec of `spec` (a SPEC string as in the module's table, a PolicySpec, or a
    Python policy object, class or factory); `action_mode`: the caller's --action-mode for a
    model whose records do not say it. ValueError naming the SPEC and the accepted forms."""
    if isinstance(spec, PolicySpec):
        return spec
    if not isinstance(spec, str):
        name = getattr(spec, "__name__", type(spec).__name__)
        return PolicySpec(repr(spec), "python", spec, name, name)
    if spec in SCRIPTED:
        return PolicySpec(spec, "scripted", spec, spec, spec)
    if os.path.isdir(spec):
        return _folder(spec, action_mode)
    if os.path.isfile(spec) or os.path.isfile(spec + ".zip"):
        return _model(spec if os.path.isfile(spec) else spec + ".zip", action_mode)
    if MODULE_ATTR.fullmatch(spec):
        return _python(spec)
    raise ValueError(f"--policy {spec!r}: no such file or folder, nor a scripted name or "
                     f"module:attr; a policy is {FORMS}")


def _python(spec: str) -> PolicySpec:
    module, attr = spec.split(":")
    try:
        obj = importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"--policy {spec}: cannot import {module} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"--policy {spec}: {module} has no attribute {attr}")
        obj = getattr(obj, part)
    name = attr.split(".")[-1]
    return PolicySpec(spec, "python", obj, name, name)


def _folder(path: str, action_mode: str | None) -> PolicySpec:
    """A run folder (model.zip), an RL Zoo log folder (<env id>.zip beside <env id>/), or a
    folder holding a lone zip."""
    run = os.path.join(path, "model.zip")
    if os.path.isfile(run):
        return _model(run, action_mode, spec=path)
    zips = sorted(glob.glob(os.path.join(path, "*.zip")))
    zoo = [z for z in zips if os.path.isdir(z[:-4])] + [
        z for z in zips if os.path.basename(z) == "best_model.zip"]
    if zoo:
        return _zoo(path, zoo[0], action_mode)
    if len(zips) == 1:
        return _model(zips[0], action_mode, spec=path)
    inner = sorted({os.path.dirname(z) for z in glob.glob(os.path.join(path, "*", "*.zip"))})
    hint = f"; it holds runs, name one: {', '.join(inner[:3])}" if inner else ""
    raise ValueError(f"--policy {path}: a folder without model.zip, an RL Zoo model or a lone "
                     f"zip ({len(zips)} zips){hint}")


def checkpoint_steps(path: str) -> int | None:
    """The env-steps of a `fluidgrip train` checkpoint, `<run>/checkpoints/model_<n>_steps.zip`;
    None for any other zip."""
    m = re.fullmatch(r"model_(\d+)_steps\.zip", os.path.basename(path))
    if m is None or os.path.basename(os.path.dirname(os.path.abspath(path))) != "checkpoints":
        return None
    return int(m.group(1))


def _model(path: str, action_mode: str | None, spec: str | None = None,
           label: tuple[str, str] | None = None, fallback_mode: str | None = None
           ) -> PolicySpec:
    """A model zip: labelled as a `fluidgrip train` run where its record is one, else by
    `label` or the zip's name."""
    from fluidgrip_env.baselines.sb3_models import run_record

    record = run_record(path, action_mode, fallback_mode)
    steps = checkpoint_steps(path)
    if steps is not None:  # its run's record, and the env-steps it had at the checkpoint
        record = {**record, "timesteps_run": steps}
    if record.get("algo") and "seed" in record:
        label = (run_group(record), f"seed{record['seed']}")
    elif label is None:
        stem = os.path.splitext(os.path.basename(path))[0]
        label = (stem, stem)
    return PolicySpec(spec or path, "model", path, *label, record)


def _zoo(folder: str, path: str, action_mode: str | None) -> PolicySpec:
    """An RL Zoo experiment folder: the algorithm and seed from its args.yml (else the algo
    from the parent folder's name, logs/<algo>/..., and the run from the folder's _<n>)."""
    from fluidgrip_env.baselines.normalization import zoo_config

    found = sorted(glob.glob(os.path.join(folder, "*", "args.yml")))
    args = zoo_config(found[0]) if found else {}
    algo = args.get("algo")
    algo = algo if isinstance(algo, str) else os.path.basename(
        os.path.dirname(os.path.abspath(folder)))
    run = re.search(r"_(\d+)$", os.path.basename(os.path.abspath(folder)))
    seed = args.get("seed")
    member = (f"seed{seed}" if isinstance(seed, int) and not isinstance(seed, bool)
              else f"run{run.group(1)}" if run else os.path.basename(os.path.abspath(folder)))
    return _model(path, action_mode, spec=folder, label=(f"zoo-{algo}", member),
                  fallback_mode="reference")


def run_group(meta: dict) -> str:
    """A trained run's policy group: its algorithm, its action mode unless 'reference', its
    frame stack, and whether it started as a DAgger clone (as `matrix.run_name`)."""
    mode = meta.get("action_mode", "reference")
    k = meta.get("frame_stack") or 1
    if meta.get("dagger") and meta.get("timesteps") == 0:  # no RL step: the clone alone
        return f"dagger-{mode}" + (f"-fs{k}" if k > 1 else "")
    scale = meta.get("residual_scale")
    return (meta["algo"] + ("" if mode == "reference" else f"-{mode}")
            + (f"-r{scale:g}" if mode == "residual" and scale not in (None, DEFAULT_SCALE)
               else "")
            + (f"-fs{k}" if k > 1 else "") + ("-dagger" if meta.get("dagger") else ""))


def check_labels(specs: list[PolicySpec]) -> None:
    """ValueError where two policies share a label (group and member): the paired test holds
    one member per object and label."""
    seen: dict[tuple, str] = {}
    for s in specs:
        label = (s.group, s.member)
        if label in seen:
            raise ValueError(f"--policy {seen[label]} and {s.text} are both {label[0]} "
                             f"{label[1]}; benchmark them into different --out folders")
        seen[label] = s.text
