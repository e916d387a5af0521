"""The Fig. 2 Petri net and the Table I modification on synthetic contact sequences."""

import numpy as np
import pytest

from fluidgrip_env.coordination import GraspPetriNet, TrajectoryModifier


def run_net(seq):
    net = GraspPetriNet(2)
    return [tuple(net.step(c, k)) for k, c in enumerate(seq)], net


def test_simultaneous_contact_goes_straight_to_grasp_and_removal():
    seq = [(0, 0), (1, 1), (1, 1), (0, 0), (0, 0)]
    phases, net = run_net(seq)
    assert phases == [(1, 1), (3, 3), (3, 3), (5, 5), (5, 5)]
    assert net.k_sp3 == 1 and net.k_sp5 == 3 and sorted(net.reached) == [1, 3, 5]


def test_early_finger_waits_then_both_grasp_then_early_release_waits():
    seq = [(0, 0), (1, 0), (1, 0), (1, 1), (0, 1), (0, 1), (0, 0)]
    phases, net = run_net(seq)
    assert phases == [(1, 1), (2, 1), (2, 1), (3, 3), (4, 3), (4, 3), (5, 5)]
    assert sorted(net.reached) == [1, 2, 3, 4, 5]


def test_waiting_finger_keeps_waiting_when_its_contact_flickers():
    phases, _ = run_net([(1, 0), (0, 0), (1, 0), (1, 1)])
    assert phases == [(2, 1), (2, 1), (2, 1), (3, 3)]


def test_no_contact_stays_in_preshape_and_reports_phase3_not_reached():
    phases, net = run_net([(0, 0)] * 5)
    assert set(phases) == {(1, 1)} and net.k_sp3 is None and 3 not in net.reached


def test_net_is_one_bounded_under_random_contacts():
    rng = np.random.default_rng(0)
    net = GraspPetriNet(3)
    for k in range(500):
        ph = net.step(rng.integers(0, 2, 3).astype(bool), k)
        assert ph.shape == (3,) and np.all((ph >= 1) & (ph <= 5))
        if np.any(ph >= 3):  # the synchronisation moved every token together into phase 3
            assert np.all(ph >= 3)


def make_mod():
    k_max = 20
    t = np.arange(k_max)
    # one joint per finger; ramp up to k=9, hold, down from k=14 (k_PDE = 14)
    phi = np.interp(t, [0, 9, 13, 19], [0.0, 0.9, 0.9, 0.0])[:, None].repeat(2, axis=1)
    m = np.interp(t, [0, 6, 8, 11, 12], [0, 0, 1.0, 1.0, 0])[:, None].repeat(2, axis=1)
    k_pc = np.array([7, 7])
    k_pde = np.array([14, 14])
    mod = TrajectoryModifier(phi, m, k_pc, k_pde, np.array([0.1, 0.2]), np.array([-0.3, -0.4]),
                             np.array([0, 1]))
    return mod, phi, m


def test_table_I_rows_and_key_times():
    mod, phi, m = make_mod()
    # phase 1: the plan, zero torque
    ps, ms = mod.reference(2, [1, 1])
    assert np.array_equal(ps, phi[2]) and np.array_equal(ms, [0.0, 0.0])
    # finger 0 touches at k=4: phase 2 holds phi_r[k_RC] with M_hold
    ps, ms = mod.reference(4, [2, 1])
    assert mod.k_rc[0] == 4 and ps[0] == phi[4, 0] and ms[0] == 0.1 and ps[1] == phi[4, 1]
    ps, ms = mod.reference(5, [2, 1])
    assert ps[0] == phi[4, 0] and ps[1] == phi[5, 1]
    # both in contact at k=6: k_SP3 = 6; torque replays M_r from k_PC shifted to k_SP3
    ps, ms = mod.reference(6, [3, 3])
    assert mod.k_sp3 == 6 and mod.k_rc[1] == 6
    assert ps[0] == phi[4, 0] and ps[1] == phi[6, 1]
    assert np.array_equal(ms, m[7])
    ps, ms = mod.reference(9, [3, 3])
    assert np.array_equal(ms, m[7 + 9 - 6])
    # past the end of the plan the last planned torque holds (k_PC + k - k_SP3 >= k_max)
    ps, ms = mod.reference(30, [3, 3])
    assert np.array_equal(ms, m[-1])
    # finger 0 loses contact first: phase 4 holds the angle with M_release
    ps, ms = mod.reference(10, [4, 3])
    assert ps[0] == phi[4, 0] and ms[0] == -0.3
    # both lost at k=11: k_SP5 = 11; the opening replays the plan from k_EQ shifted to k_SP5
    ps, ms = mod.reference(11, [5, 5])
    assert mod.k_sp5 == 11
    for q, krc in ((0, 4), (1, 6)):
        keq = mod.k_eq[q]
        assert keq >= 14 and phi[keq, q] <= phi[krc, q] < phi[keq - 1, q]
        assert ps[q] == phi[keq, q] and ms[q] == [-0.3, -0.4][q]
    ps, ms = mod.reference(13, [5, 5])
    assert ps[0] == phi[min(mod.k_eq[0] + 2, 19), 0]
    ps, ms = mod.reference(40, [5, 5])
    assert np.array_equal(ps, phi[-1])


def test_table_I_constants_are_checked():
    mod, phi, m = make_mod()
    with pytest.raises(ValueError, match="m_hold"):
        TrajectoryModifier(phi, m, [7, 7], [14, 14], [0.0, 0.1], [-0.1, -0.1], [0, 1])
    with pytest.raises(ValueError, match="m_release"):
        TrajectoryModifier(phi, m, [7, 7], [14, 14], [0.1, 0.1], [0.1, -0.1], [0, 1])


def test_free_phase_choices_stay_defined():
    """A learned agent may put one finger in phase 3 or 5 alone (phase actions)."""
    mod, phi, m = make_mod()
    ps, ms = mod.reference(3, [3, 1])
    assert mod.k_sp3 is None and ms[0] == m[7, 0] and ps[0] == phi[3, 0]
    ps, ms = mod.reference(5, [3, 1])
    assert ms[0] == m[7 + 2, 0]
    ps, ms = mod.reference(6, [5, 2])
    assert mod.k_sp5 is None and ms[0] == -0.3 and ps[0] == phi[mod.k_eq[0], 0]
