"""The valves' pulse width modulation (ControllerParams.valve_min_duty < 1): one pump line
serves every open valve at one pressure, so with the valves open for the whole sample each joint
takes what its orifice passes, whatever it needs; with PWM each valve's duty gives its joint its
own volume."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fluidgrip_env  # noqa: F401
from fluidgrip_env.control.controller import CW_DV, orifice_drop
from fluidgrip_env.layout import STATE
from fluidgrip_env.params import ControllerParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.versions import V6_CHANGES, with_changes

# a reference that asks each joint for a different stroke, no object in reach (S2)
REFERENCE = np.radians([25.0, 8.0, 15.0, 4.0])


def _served(pwm: bool, samples: int = 2, min_duty: float = 0.0, floors: bool = False):
    """Per sample from rest: the duties and, per open valve, the volume its chamber took over
    the sample divided by the volume the controller asked for it (and with `floors` each
    joint's shortest pulse: its packed floor, or the valve's switching time if longer)."""
    p = with_changes({**V6_CHANGES, "controller.valve_min_duty": min_duty if pwm else 1.0})
    env = gym.make("FluidGrip-v6", scenario=2, params=p).unwrapped
    env.reset(seed=0)
    sim, N = env.sim, p.n_joints
    action = env.reference_to_action(REFERENCE, np.zeros(N))
    rows = []
    for _ in range(samples):
        before = STATE.views(sim.x.copy(), N)["volume"]
        env.step(action)
        taken = STATE.views(sim.x.copy(), N)["volume"] - before
        duty = sim.ws.uv_new.copy()
        asked = sim.ws.cw[CW_DV].copy()
        row = (duty, taken[duty > 0] / asked[duty > 0])
        if floors:
            tv = p.hydraulics.valve_time / p.sim.sample_time
            row += (np.maximum(env.packed.joint[:, L.J_MINDUTY], tv),)
        rows.append(row)
    env.close()
    return rows


def test_each_open_valve_serves_its_own_joint_in_proportion():
    for duty, share in _served(True):
        assert (duty > 0).sum() == 4 and duty.max() == 1.0 and duty.min() < 0.5
        # the duties are sized at the chamber pressures of the sample's start; as the chambers
        # fill, their drops across the orifices change, and the shares drift apart by < 25 %
        assert share.max() / share.min() < 1.25
    # with every valve open for the whole sample the distal joints, which need less, take
    # several times their share (the overshoot before contact)
    duty, share = _served(False)[0]
    assert duty.tolist() == [1.0] * 4
    assert share.max() / share.min() > 3.0


@pytest.mark.parametrize("flow", [1e-9, 3e-8, 2e-7, 1e-6, -1e-9, -2e-7])
def test_the_orifice_drop_inverts_the_orifice_law(flow):
    kv, pcr = 5.27e-9, 5e3  # the default valves
    d = orifice_drop(flow, kv, pcr)
    # Newton stops below a 1e-3 Pa step; the flow is then right to that step times the law's
    # largest slope kv / sqrt(p_cr): 7.5e-14 m^3/s, below the smallest flow here
    assert kv * d / (d * d + pcr * pcr) ** 0.25 == pytest.approx(flow, rel=1e-6, abs=7.5e-14)


def test_the_shortest_pulse_bounds_every_duty():
    """Every open valve's duty is at least its joint's shortest pulse: valve_min_duty, cut
    where one such pulse would move the joint by 0.9 of the angle tolerance: at 0.2 of the
    sample every joint's is cut, the distal joints' (half the displacement) to half the
    proximal ones'."""
    for duty, _, floor in _served(True, min_duty=0.2, floors=True):
        open_ = duty > 0
        assert np.all(duty[open_] >= floor[open_] * (1.0 - 1e-12)) and duty.max() == 1.0
        assert np.all(floor < 0.2)
        assert floor[1] == pytest.approx(0.5 * floor[0]) and floor[3] == pytest.approx(
            0.5 * floor[2])


def test_the_shortest_pulse_is_checked():
    with pytest.raises(ValueError, match=r"ControllerParams.valve_min_duty must be finite and "
                                         r"in \[0, 1\], got 1.5"):
        ControllerParams(valve_min_duty=1.5)
