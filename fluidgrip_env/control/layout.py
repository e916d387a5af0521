"""The controller/detection state vector `cs` (float64) for N joints and n fingers, declared
once (`layout.Layout`): blocks of N entries (the last valve commands, torque-mode flags, joint
contact flags, off-counters of the detection, torque estimates M_hat, measured angles, measured
chamber pressures, velocity estimates, the position loop's integrals, the posture hold's
offset of its target from phi_s and whether it is set), then the scalars (last
non-zero pump direction, integral of the pump PI, last pump command, measured line pressure),
then one contact flag per finger.
"""

from fluidgrip_env.layout import Layout

CONTROL = Layout("cs", (("valve", "N"), ("tmode", "N"), ("cj", "N"), ("off", "N"),
                        ("mhat", "N"), ("phim", "N"), ("pam", "N"), ("omm", "N"), ("pint", "N"),
                        ("poff", "N"), ("pset", "N"), ("sig", 1), ("integ", 1), ("up", 1),
                        ("plm", 1), ("contact", "n")))
# the kernels' offsets: cs[at(CS_VALVE, N, 0) + q] (every block up to the fingers' is sized in
# N or fixed, so n is 0 at every use)
(CS_VALVE, CS_TMODE, CS_CJ, CS_OFF, CS_MHAT, CS_PHIM, CS_PAM, CS_OMM, CS_PINT, CS_POFF, CS_PSET,
 CS_SIG, CS_INTEG, CS_UP, CS_PLM, CS_CONTACT) = (CONTROL.coef(b) for b, _ in CONTROL.blocks)
