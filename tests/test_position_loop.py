"""The position loop's integral (ControllerParams.position_integral_gain): a dead band alone
leaves a joint anywhere inside its tolerance; the integral of the error closes that gap."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np

import fluidgrip_env  # noqa: F401
from fluidgrip_env.params import DEG, ControllerParams, GripperParams

TOLERANCE = 3.3 * DEG  # a wide dead band, so that what it leaves is well above the noise-free
REFERENCE = np.radians([20.0, 12.0, 17.0, 9.0])  # fixed, inside the stroke, free of the object


def _residual(integral_gain):
    """|phi - phi_s| per joint after 3 s at a fixed reference, no object in reach (S2)."""
    p = replace(GripperParams(), controller=replace(
        ControllerParams(), angle_tolerance=TOLERANCE, position_integral_gain=integral_gain))
    env = gym.make("FluidGrip-v4", scenario=2, params=p).unwrapped
    env.reset(seed=0)
    action = env.reference_to_action(REFERENCE, np.zeros(4))
    for _ in range(60):
        env.step(action)
    return np.abs(env.history()["phi"][-1] - REFERENCE)


def test_the_integral_closes_what_the_dead_band_leaves():
    # the dead band stops a joint as soon as it is within the tolerance
    assert _residual(0.0).max() > TOLERANCE / 4
    # with the integral every joint ends within a quarter of it
    assert _residual(2.0).max() <= TOLERANCE / 4


def test_the_integral_gain_is_checked():
    import pytest

    with pytest.raises(ValueError, match=r"ControllerParams.position_integral_gain must be "
                                         r"finite and in \[0, 100\]"):
        ControllerParams(position_integral_gain=-1.0)
