"""The kernels' tables: every column declared once, every value where its declaration says."""

import dataclasses

import numpy as np
import pytest

from fluidgrip_env.layout import STATE
from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant import packing


@pytest.mark.parametrize("sources,size", [
    (packing.JOINT_SOURCES, L.NJ), (packing.FINGER_SOURCES, L.NF),
    (packing.SCALAR_SOURCES, L.NS), (packing.OBJECT_SOURCES, L.NO),
])
def test_every_column_has_one_source(sources, size):
    # a dict has each key once; its keys must be exactly the table's columns
    assert sorted(sources) == list(range(size))


def test_a_changed_parameter_lands_in_its_column_only():
    p = GripperParams()
    mg = np.full(p.n_joints, 0.02)
    base = packing.pack(p, mg).scalar
    changed = dataclasses.replace(p, hydraulics=dataclasses.replace(p.hydraulics,
                                                                    pump_lag=0.5))
    S = packing.pack(changed, mg).scalar
    assert np.flatnonzero(S != base).tolist() == [L.S_TAUM_INV] and S[L.S_TAUM_INV] == 2.0
    o = packing.object_array(ObjectParams(radius=0.02, position=(0.001, 0.05)))
    assert (o[L.O_R], o[L.O_X], o[L.O_Y], o[L.O_SUBSTEPS]) == (0.02, 0.001, 0.05, 1.0)


def test_state_offsets_are_the_kernels_convention():
    # the state's four joint blocks, then its scalars (layout.STATE, which the kernels read
    # through layout.at)
    N = 4
    o = STATE.offsets(N)
    assert [o[k] for k in ("phi", "omega", "volume", "xi")] == [0, N, 2 * N, 3 * N]
    assert [o[k] - 4 * N for k in ("nu", "ox", "oy", "ovx", "ovy", "pumped", "push",
                                   "p_line")] == list(range(8))
    assert STATE.size(N) == 4 * N + 8


@pytest.mark.parametrize("N, n", [(4, 2), (6, 3), (1, 1)])
def test_a_layout_gives_the_kernels_and_python_the_same_offsets(N, n):
    """layout.at (compiled, from the block's constant) and Layout.offsets (Python) agree, and
    the named views tile the array in order."""
    from fluidgrip_env.layout import Layout, at

    spec = Layout("t", (("a", "N"), ("b", 2), ("c", "n"), ("d", 1), ("e", "N")))
    o = spec.offsets(N, n)
    assert all(at(spec.coef(k), N, n) == o[k] for k in o)
    assert spec.size(N, n) == 2 * N + n + 3
    a = np.arange(float(spec.size(N, n)))
    views = spec.views(a, N, n)
    assert np.array_equal(np.concatenate(list(views.values())), a)
    assert views["d"].tolist() == [o["d"]] and views["e"][0] == N + 2 + n + 1
    with pytest.raises(ValueError, match="needs"):
        spec.views(a[:-1], N, n)
