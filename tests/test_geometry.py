"""Table II geometry along the plan: who touches first, kinematically and in closed loop."""

import numpy as np
import pytest

from fluidgrip_env.params import GripperParams
from fluidgrip_env.plan import make_plan
from fluidgrip_env.plant.kinematics import finger_clearance
from fluidgrip_env.scenarios import PLANNED_OBJECT, SCENARIOS


def kinematic_first_contact(s, resolution=2000):
    """Per finger: first time along the planned ramps at which it touches the object."""
    p = GripperParams()
    plan = make_plan(p, PLANNED_OBJECT)
    obj = SCENARIOS[s]
    ts = np.linspace(0, plan.t[-1], resolution)
    phi = np.stack([np.interp(ts, plan.t, plan.phi[:, q]) for q in range(4)], axis=1)
    first = [None, None]
    for t, ph in zip(ts, phi, strict=True):
        gaps = finger_clearance(p, ph, obj.position, obj.radius)
        for i in range(2):
            if first[i] is None and gaps[i] <= 0:
                first[i] = t
    return first


def test_kinematic_contact_order_matches_table_II():
    t = {s: kinematic_first_contact(s) for s in range(1, 7)}
    assert t[2] == [None, None]
    # 1, 3, 4 are symmetric: both fingers touch together (one grid step, 1.75 ms)
    for s in (1, 3, 4):
        assert abs(t[s][0] - t[s][1]) < 2e-3
    assert t[3][0] < t[1][0] - 0.3 and t[4][0] > t[1][0] + 0.1
    assert t[1][0] == pytest.approx(1.25, abs=0.02)  # the planned contact
    assert t[5][0] < t[5][1] - 0.15  # thumb first by about 3 samples or more
    assert t[6][1] < t[6][0] - 0.15  # forefinger first


def test_closed_loop_contact_order(paper_runs):
    def first(rec, i):
        c = rec["_history"]["true_contact"][:, i]
        return int(np.argmax(c)) if c.any() else None

    for pol in ("petri-net", "no-coordination"):
        r = {s: paper_runs[(pol, s)] for s in range(1, 7)}
        assert first(r[2], 0) is None and first(r[2], 1) is None
        assert first(r[3], 0) < first(r[1], 0)
        # the plan's M_r presses from the planned contact on, and the guarded move (v7) then
        # closes a finger without contact one tolerance ahead: the late object of S4, and the
        # late finger of S5, reach their contact no later than the planned one
        late = (lambda a, b: a < b) if pol == "petri-net" else (lambda a, b: a <= b)
        assert late(first(r[1], 0), first(r[4], 0))
        assert late(first(r[5], 0), first(r[5], 1))
        assert first(r[6], 1) < first(r[6], 0)


def test_coarse_contact_search_finds_the_full_scans_point():
    from fluidgrip_env.params import GripperParams
    from fluidgrip_env.plan import contact_angles
    from fluidgrip_env.scenarios import PLANNED_OBJECT, SCENARIOS

    p = GripperParams()
    for obj in [PLANNED_OBJECT] + [SCENARIOS[s] for s in (1, 3, 4, 5, 6)]:
        assert np.array_equal(contact_angles(p, obj), contact_angles(p, obj, stride=1))
    for stride in (1, 64):  # scenario 2 is out of the thumb's reach either way
        with pytest.raises(ValueError, match="out of reach of finger 'thumb'"):
            contact_angles(p, SCENARIOS[2], stride=stride)
