"""The position loop of a finger without detected contact, on its own
(ControllerParams.free_angle_tolerance, free_flow_gain)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env.control.controller import CW_D, CW_DV, NCW, control
from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.params import DEG, ControllerParams, GripperParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.packing import pack
from fluidgrip_env.versions import PARAMS


def _demands(controller: ControllerParams):
    """The position loop's normalised demand and volume per joint, finger 0 touching (detected)
    and finger 1 free, every joint 2° short of its reference, with no torque reference."""
    p = replace(GripperParams(), controller=controller)
    packed = pack(p, np.full(p.n_joints, 0.05))
    N, n = p.n_joints, len(p.fingers)
    cs = np.zeros(CONTROL.size(N, n))
    view = CONTROL.views(cs, N, n)
    view["contact"][:] = (1.0, 0.0)
    view["phim"][:] = 0.3
    view["pam"][:] = 0.0
    cw = np.zeros((NCW, N))
    control(cs, packed.joint, packed.scalar, packed.finger_of, np.full(N, 0.3 + 2.0 * DEG),
            np.zeros(N), np.zeros(N), cw)
    return packed.finger_of, cw[CW_D].copy(), cw[CW_DV].copy()


def test_the_free_loop_acts_only_on_a_finger_without_contact():
    base = ControllerParams(angle_tolerance=2.0 * DEG, position_flow_gain=1.5,
                            position_torque_limit=0.0)
    own = replace(base, free_angle_tolerance=1.0 * DEG, free_flow_gain=0.75)
    finger_of, d0, v0 = _demands(base)
    _, d1, v1 = _demands(own)
    touching, free = finger_of == 0, finger_of == 1
    # the touching finger keeps the contact values, bit for bit
    assert np.array_equal(d1[touching], d0[touching])
    assert np.array_equal(v1[touching], v0[touching])
    # the free finger's demand is the error over its own tolerance, its volume scaled by its own
    # gain (a ratio of two products of the same factors: a few ulps)
    assert np.allclose(d1[free], 2.0 * d0[free], rtol=1e-12)
    assert np.allclose(v1[free], 0.5 * v0[free], rtol=1e-12)


def test_without_its_own_values_the_free_loop_is_the_loop_in_contact():
    for params in (GripperParams(), *PARAMS.values()):
        S = pack(params, np.full(params.n_joints, 0.05)).scalar
        c = params.controller
        assert S[L.S_ETOL_FREE] == c.angle_tolerance
        # v7 gives free motion its own flow gain (the volume model's stroke)
        own = c.free_flow_gain is not None
        assert S[L.S_FLOWGAIN_FREE] == (c.free_flow_gain if own else c.position_flow_gain)
    assert [i for i, p in PARAMS.items() if p.controller.free_flow_gain is not None] == [
        "FluidGrip-v7"]


@pytest.mark.parametrize("field,value", [("free_angle_tolerance", 0.0),
                                         ("free_angle_tolerance", 2.0),
                                         ("free_flow_gain", -1.0), ("free_flow_gain", 11.0)])
def test_a_bad_free_loop_value_is_refused_naming_it(field, value):
    with pytest.raises(ValueError, match=f"ControllerParams.{field} must be finite and in"):
        ControllerParams(**{field: value})
