"""A saved model on many random objects at once: the native vector env's rows, one predict a
sample for all of them.

Row i of a batch is the object `FluidGripEnv(scenario="random")` draws at `reset(seed=s)`, so a
held-out set of env seeds s0, s0 + 1, ... is the benchmark's (`benchmark.heldout_objects`); the
env steps each row exactly as the single env (`NativeVecEnv`, tested bit for bit). Every batch
has `BATCH` rows (the last one padded with the next objects, whose episodes are dropped), so an
object's record does not depend on how many objects are asked for. The network's batched float32
matmul rounds differently from its one-row predict (by up to ~1e-7 of the action range), so an
episode here equals `evaluate`'s of the same model to that rounding, not bit for bit
(tests/test_policies.py; benchmarks/policy_eval.md counts the objects where it matters).
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.baselines.evaluate import RECORD_KEYS
from fluidgrip_env.envs.info import object_info

BATCH = 64  # rows a batch: the per-sample predict and step of 64 rows cost about one row's


def batchable(spec) -> bool:
    """Saved models trained without a frame stack (Gymnasium's wrapper has no vector twin)."""
    return spec.kind == "model" and (spec.record.get("frame_stack") or 1) == 1


def batched_records(spec, n: int, seed: int, env_id: str, model: dict | None = None,
                    progress=None) -> list[dict]:
    """Records, as `evaluate.run_episode` gives them, of the model of `spec` (a batchable
    `specs.PolicySpec`) on the n random objects of env seeds seed..seed + n - 1.
    `progress(k)` is called with the episodes finished so far."""
    import gymnasium as gym

    from fluidgrip_env.baselines.native_vec import (
        NativeVecEnv,
        VecPhaseActions,
        VecResidualActions,
    )
    from fluidgrip_env.policies.residual import DEFAULT_SCALE

    if not batchable(spec):
        raise ValueError(f"--policy {spec.text}: only a saved model without a frame stack is "
                         "evaluated in batches")
    single = gym.make(env_id, scenario="random")
    policy = spec.build(spec.env_for(single), model)
    single.close()
    raw = NativeVecEnv(env_id, BATCH, scenario="random")
    mode = spec.record.get("action_mode", "reference")
    venv = (VecPhaseActions(raw) if mode == "phase" else
            VecResidualActions(raw, spec.record.get("residual_scale") or DEFAULT_SCALE)
            if mode == "residual" else raw)
    records: list[dict] = []
    try:
        for first in range(0, n, BATCH):
            raw.seed(seed + first)
            obs = venv.reset()
            objects = [object_info(o) for o in raw.venv.row_objects]
            start = np.ones(BATCH, bool)
            done: list[dict | None] = [None] * BATCH
            while any(d is None for d in done):
                actions, _ = policy.predict(obs, episode_start=start, deterministic=True)
                obs, _, start, infos = venv.step(actions)
                for i in np.flatnonzero(start):
                    if done[i] is None:  # a row's first episode; autoreset starts another
                        done[i] = {"policy": spec.text, "scenario": "custom",
                                   **_record(infos[i], objects[i])}
            records += done[:min(BATCH, n - first)]
            if progress is not None:
                progress(len(records))
    finally:
        venv.close()
    return records


def _record(info: dict, obj: dict) -> dict:
    """An episode's record from the vector env's info at its end, in Python types."""
    rec = {k: _plain(info[k]) for k in RECORD_KEYS}
    rec["object"] = obj
    if "failure" in info:
        rec["failure"] = str(info["failure"])
    return rec


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    return v
