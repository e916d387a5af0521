"""Model-based contact detection with the valve commands (DetectionParams.blank_open_valve): a
pressing joint's open valve is not read as contact loss; a closed valve, or a release, is."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fluidgrip_env.control.detection import detect
from fluidgrip_env.control.layout import CONTROL
from fluidgrip_env.params import DetectionParams, GripperParams
from fluidgrip_env.plant import layout as L
from fluidgrip_env.plant.packing import pack


def _samples_in_contact(blank, valve_open, m_s):
    """How many samples joint 0 stays in contact while its torque estimate reads zero load."""
    p = replace(GripperParams(), detection=replace(DetectionParams(), blank_open_valve=blank))
    packed = pack(p, np.full(p.n_joints, 0.05))
    N, n = p.n_joints, len(p.fingers)
    cs = np.zeros(CONTROL.size(N, n))
    view = CONTROL.views(cs, N, n)
    view["cj"][0] = 1.0
    phi = np.zeros(N)
    # the chamber pressure that balances the elastic return alone: M_hat = 0 < M_off
    pa = packed.joint[:, L.J_TAU0] / packed.joint[:, L.J_A0]
    for k in range(10):
        view["valve"][0] = 1.0 if valve_open else 0.0
        detect(cs, packed.joint, packed.scalar, packed.finger_of, phi, pa,
               np.full(N, m_s), False, np.zeros(n))
        if view["cj"][0] < 0.5:
            return k
    return 10


def test_a_pressing_joint_with_its_valve_open_keeps_its_contact():
    assert _samples_in_contact(True, True, 0.01) == 10


@pytest.mark.parametrize("valve_open,m_s", [(False, 0.01), (True, -0.01)])
def test_a_closed_valve_or_a_release_still_loses_the_contact(valve_open, m_s):
    # off after DetectionParams.off_samples (2) samples below M_off: the second call
    assert _samples_in_contact(True, valve_open, m_s) == 1


def test_without_blanking_an_open_valve_loses_the_contact_too():
    assert _samples_in_contact(False, True, 0.01) == 1


def test_the_option_is_a_bool():
    with pytest.raises(ValueError, match="DetectionParams.blank_open_valve must be True or False"):
        DetectionParams(blank_open_valve=1)
