"""The info dicts of FluidGripEnv and FluidGripVectorEnv, each entry declared once here.

`step_fields` names the entries of a step's info as views of the arrays the compiled step
writes, for one env or for rows of a batch alike; `one_step_info` gives one env's as the env
returns them (arrays, Python floats), each built when it is read (`StepInfo`). The vector
env batches the same views, and a row of its infos is the single env's info bit for bit
(tests/test_vector.py). The episode's criteria are `task.criteria` / `batch_criteria`, read
from the record the step wrote.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fluidgrip_env.task import (
    CRITERIA,
    E_OBJ_X,
    E_OBJ_Y,
    E_TERMS,
    E_UP,
    EPISODE,
    NE_SCALARS,
    TERMS,
)


def step_fields(ep, flags, phase, N: int) -> dict:
    """The step info's entries as views: `ep`, `flags` and `phase` of one env (the scalars
    are then 0-d views) or of rows (a leading row axis); N joints."""
    return {
        "object_position": ep[..., E_OBJ_X:E_OBJ_Y + 1],  # m, true
        "true_contact": flags[..., 1, :],
        "contact": flags[..., 0, :],  # detected
        "phase": phase,  # the monitor's, per participating finger
        "u_p": ep[..., E_UP],
        "u_v": ep[..., NE_SCALARS:NE_SCALARS + N],
        "reward_terms": {t: ep[..., E_TERMS + j] for j, t in enumerate(TERMS)},  # weighted
    }


class RecordSlices(NamedTuple):
    """Where one env's step info finds its arrays in the episode record (`task.EPISODE`)."""

    u_v: slice
    true_contact: slice
    contact: slice
    phase: slice


def record_slices(N: int, n: int, nf: int) -> RecordSlices:
    """The record's slices for N joints, n fingers and nf participating ones."""
    o = EPISODE.offsets(N, n)  # Python's arithmetic: layout.at would start numba's compiler
    return RecordSlices(*(slice(o[b], o[b] + size) for b, size in (
        ("uv", N), ("touch", n), ("contact", n), ("phase", nf))))


# one env's step entries, in `step_fields`' order, each read from what the step left (the
# record `v`, `ep.tolist()`, at the slices `_at`, RecordSlices) only when asked; then the
# criteria (`task.CRITERIA`, from `v`)
STEP_ENTRIES = {
    "object_position": lambda s: np.array(s._v[E_OBJ_X:E_OBJ_Y + 1]),
    "true_contact": lambda s: np.array(s._v[s._at.true_contact]) > 0.5,
    "contact": lambda s: np.array(s._v[s._at.contact]) > 0.5,
    "phase": lambda s: np.array(s._v[s._at.phase], dtype=np.int64),
    "u_p": lambda s: s._v[E_UP],
    "u_v": lambda s: np.array(s._v[s._at.u_v]),
    # a literal, cheaper than dict(zip(TERMS, ...)); its keys are TERMS, in order
    # (tests/test_episode.py)
    "reward_terms": lambda s: {"deviation": s._v[E_TERMS], "valve": s._v[E_TERMS + 1],
                               "pump": s._v[E_TERMS + 2], "movement": s._v[E_TERMS + 3],
                               "grasp": s._v[E_TERMS + 4], "hold": s._v[E_TERMS + 5],
                               "release": s._v[E_TERMS + 6]},
}


def _criterion(get):
    return lambda s: get(s._v)


ENTRIES = {**STEP_ENTRIES, **{name: _criterion(get) for name, get in CRITERIA.items()}}


class StepInfo(dict):
    """A step's info: a dict of the step's entries (`STEP_ENTRIES`) and the episode's criteria
    so far (`task.CRITERIA`, after them), each read from what the step left only when asked.
    Reading one entry (`info["is_success"]`, `info.get(...)`, `in`) reads that one; anything
    that sees the whole dict (iterating, keys, items, values, len, ==, repr, copy, pickle,
    `dict(info)`, `{**info}`, json) first puts all of them in, and is then a plain dict's. An
    entry the caller set or deleted stays as the caller left it. So a step whose info nobody
    reads builds none of it (tests/test_episode.py)."""

    __slots__ = ("_v", "_at")

    def _fill(self):
        if self._v is not None:
            for name, get in ENTRIES.items():
                if not dict.__contains__(self, name):
                    dict.__setitem__(self, name, get(self))
            self._v = None

    def __missing__(self, key):
        if self._v is None or key not in ENTRIES:
            raise KeyError(key)
        value = ENTRIES[key](self)
        dict.__setitem__(self, key, value)
        return value

    def get(self, key, default=None):
        if dict.__contains__(self, key) or self._v is None or key not in ENTRIES:
            return dict.get(self, key, default)
        return self[key]

    def __contains__(self, key):
        return dict.__contains__(self, key) or (self._v is not None and key in ENTRIES)

    def clear(self):
        self._v = None
        dict.clear(self)

    def __eq__(self, other):
        self._fill()
        if isinstance(other, StepInfo):
            other._fill()
        return dict.__eq__(self, other)

    def __ne__(self, other):
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None

    def __or__(self, other):
        self._fill()
        return dict.__or__(dict.copy(self), other)

    def __ror__(self, other):
        self._fill()
        return dict.__or__(dict(other), dict.copy(self))

    def __reduce_ex__(self, protocol):
        self._fill()
        return (dict, (dict.copy(self),))


def _seen_whole(name: str):
    """dict's method `name`, after StepInfo has put every criterion in."""
    method = getattr(dict, name)

    def whole(self, *args):
        self._fill()
        return method(self, *args)

    whole.__name__ = name
    return whole


# what sees (or changes) the info as a whole: every criterion first
for _name in ("keys", "items", "values", "__iter__", "__reversed__", "__len__", "__repr__",
              "__delitem__", "pop", "popitem", "setdefault", "copy"):
    setattr(StepInfo, _name, _seen_whole(_name))


def one_step_info(v: list, slices: RecordSlices) -> StepInfo:
    """One env's info from what its step left, the record `v` (`ep.tolist()`) with its
    `slices` (`record_slices`); each entry is built when read."""
    info = StepInfo()
    info._v, info._at = v, slices
    return info


def reset_info(plan, part_joints, obj) -> dict:
    """The info of a reset: the plan (w_r for every sample, k_PC, k_PDE, k_max, the
    participating joints) and the object."""
    return {
        "plan": {"t": plan.t.copy(), "phi_r": plan.phi.copy(), "m_r": plan.torque.copy(),
                 "k_pc": plan.k_pc.copy(), "k_pde": plan.k_pde.copy(), "k_max": plan.k_max,
                 "participating_joints": np.array(part_joints)},
        "object": object_info(obj),
    }


def object_info(obj) -> dict:
    """What the infos and the evaluation records say of an object."""
    return {"radius": obj.radius, "position": tuple(obj.position), "mass": obj.mass,
            "stiffness": obj.stiffness, "static_friction": obj.static_friction}
