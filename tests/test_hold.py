"""The hold of a touching finger, joint by joint (PlanParams.hold): a posture joint keeps its
angle under sensor noise while the torque joints press; two torque joints leave the posture
free."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env  # noqa: F401
from fluidgrip_env.params import GripperParams, PlanParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.packing import pack

NOISE_SEEDS = range(6)
HOLD_FROM = 20  # samples: contact is made and the grasp torque reached by then (1 s)


def _params(hold):
    return replace(GripperParams(), plan=replace(PlanParams(), hold=hold))


def _held_deviation(hold, seed):
    """The largest |phi - phi_s| per joint (rad) over a hold at the planned contact posture with
    the grasp torques, the planned object touching both fingers, under the documented noise."""
    env = gym.make("FluidGrip-v4", scenario=1, params=_params(hold), sensor_noise=True).unwrapped
    env.reset(seed=seed)
    phi_s = env.plan.phi_contact[env.part_joints]
    action = env.reference_to_action(phi_s, env.plan.grasp_torque[env.part_joints])
    for _ in range(60):
        env.step(action)
    h = env.history()
    assert h["true_contact"][HOLD_FROM:].all(), "the fingers must touch through the hold"
    return np.abs(h["phi"][HOLD_FROM:] - phi_s).max(axis=0)


def test_a_posture_joint_keeps_its_angle_while_the_finger_presses():
    p = _params(("torque", "posture"))
    # a valve opens at a demand of 1 (one angle tolerance); one sample of the shared pump's flow,
    # set for the whole group, may carry an open joint about two tolerances further
    bound = 3.0 * p.controller.angle_tolerance
    free = []
    for seed in NOISE_SEEDS:
        held = _held_deviation(("torque", "posture"), seed)
        free.append(_held_deviation(("torque", "torque"), seed)[1::2])
        assert np.all(held <= bound), (seed, np.degrees(held))
    # with both joints in torque control the distal angle settles wherever the contact rolls it
    assert np.all(np.asarray(free) > bound), np.degrees(free)


def test_the_hold_is_packed_per_joint_position():
    p = _params(("torque", "posture"))
    packed = pack(p, np.full(p.n_joints, 0.05))
    assert packed.joint[:, L.J_HOLDS_TORQUE].tolist() == [1.0, 0.0, 1.0, 0.0]
    assert pack(GripperParams(), np.full(4, 0.05)).joint[:, L.J_HOLDS_TORQUE].tolist() == [1.0] * 4


@pytest.mark.parametrize("hold,match", [
    (("torque", "grip"), "PlanParams.hold must be a non-empty tuple of torque or posture"),
    ("torque", "PlanParams.hold must be a non-empty tuple"),
    ((), "PlanParams.hold must be a non-empty tuple"),
    (("posture", "posture"), "PlanParams.hold needs a 'torque' joint"),
])
def test_a_bad_hold_is_refused_naming_the_parameter(hold, match):
    with pytest.raises(ValueError, match=match):
        PlanParams(hold=hold)


def test_every_joint_position_needs_a_hold():
    with pytest.raises(ValueError, match=r"PlanParams.hold needs one value per joint position"):
        replace(GripperParams(), plan=replace(PlanParams(), hold=("torque",)))


def test_a_posture_joint_that_released_holds_its_posture_when_its_finger_presses_again():
    """After a release (M_s < 0, torque control) the finger presses again (M_s > 0): the
    posture joint returns to position control, the torque joint stays in torque control."""
    from fluidgrip_env.control.controller import NCW, control
    from fluidgrip_env.control.layout import CONTROL

    p = replace(GripperParams(), plan=replace(PlanParams(), hold=("torque", "posture")))
    packed = pack(p, np.full(p.n_joints, 0.05))
    N, n = p.n_joints, len(p.fingers)
    cs = np.zeros(CONTROL.size(N, n))
    view = CONTROL.views(cs, N, n)
    view["contact"][:] = 1.0  # both fingers touch
    phi_s = np.full(N, 0.3)
    uv, cw = np.zeros(N), np.zeros((NCW, N))
    for m_s, torque_mode in ((-0.01, [1, 1, 1, 1]), (0.01, [1, 0, 1, 0])):
        control(cs, packed.joint, packed.scalar, packed.finger_of, phi_s, np.full(N, m_s), uv,
                cw)
        assert view["tmode"].tolist() == torque_mode
