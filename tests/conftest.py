import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_runs():
    """Both scripted baselines on the six Table II scenarios, with histories (run once)."""
    from fluidgrip_env.baselines.evaluate import evaluate

    records = evaluate(["petri-net", "no-coordination"], [1, 2, 3, 4, 5, 6], seed=0,
                       keep_history=True)
    return {(r["policy"], r["scenario"]): r for r in records}


@pytest.fixture(scope="session")
def three_joint_hand():
    """Forefinger with three joints (proximal, middle, distal) beside a two-joint thumb."""
    from dataclasses import replace

    from fluidgrip_env.params import (
        DISTAL,
        ControllerParams,
        DetectionParams,
        FingerParams,
        GripperParams,
        JointParams,
        PlanParams,
        SimParams,
    )

    mid = replace(DISTAL, link_length=0.02)
    tip = replace(DISTAL, link_length=0.015, link_mass=0.006)
    fingers = (FingerParams("thumb", (-0.03, 0.0), -1),
               FingerParams("forefinger", (0.03, 0.0), 1, joints=(JointParams(), mid, tip)))
    return GripperParams(
        fingers=fingers,
        controller=replace(ControllerParams(), torque_tolerance=(0.0012, 0.0004, 0.0004),
                           torque_volume=(1.5e-6, 3.1e-6, 3.1e-6)),
        detection=DetectionParams(on_torque=(0.003, 0.001, 0.001),
                                  off_torque=(0.0015, 0.0005, 0.0005)),
        plan=replace(PlanParams(), coupling=(1.0, 0.6, 0.5)),
        # the 6 g tip resting on its stop is a ~8e3 rad/s mode: explicit RK4 needs h = 0.125 ms
        # (at 1 ms the env ends the episode with info["failure"], as documented)
        sim=SimParams(substeps=400))


def _bitwise_equal(a, b) -> bool:
    """Nested dicts, tuples, lists and arrays equal bit for bit: arrays in dtype and every
    value, scalars in value and type."""
    if isinstance(a, dict):
        return (isinstance(b, dict) and a.keys() == b.keys()
                and all(_bitwise_equal(a[k], b[k]) for k in a))
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_bitwise_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return a == b and type(a) is type(b)


@pytest.fixture(scope="session")
def bitwise_equal():
    """The comparison of two runs that must agree bit for bit."""
    return _bitwise_equal
