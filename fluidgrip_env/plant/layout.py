"""Column indices of the packed parameter arrays (the state vector's layout: `layout.STATE`)."""

# per-joint columns
# J_TAPER_RATE is the displacement taper over the span (1/rad), J_CA_INV the chamber's stiffness
# 1 / C_A (Pa/m^3): the right-hand side multiplies where it would divide
J_LEN, J_MASS, J_INERTIA, J_A0, J_TAPER_RATE, J_SPAN, J_V0, J_CA, J_TAU0, J_KE, J_D = range(11)
# J_KR: the weight K_R of the torque deviation in Q_e (eq. 19), 1/(N m)
J_ETOL_M, J_VOL_M, J_M_ON, J_M_OFF, J_MGRASP, J_KPOS, J_CA_INV, J_KR = range(11, 19)
# J_HOLDS_TORQUE: 1 where the joint switches to torque control in contact, 0 where it holds its
# posture (PlanParams.hold)
J_HOLDS_TORQUE = 19
# J_MINDUTY: the joint's shortest valve pulse, a fraction of the sample (pulse width modulation):
# ControllerParams.valve_min_duty, cut where one pulse would move the joint by a tolerance
# (packing.shortest_pulse)
J_MINDUTY = 20
NJ = J_MINDUTY + 1  # each table's width: its last column + 1

# per-finger columns
F_BX, F_BY, F_MIRROR, F_SPLAY = range(4)
NF = F_SPLAY + 1

# scalar columns
# S_TAUM_INV and S_TRELAX_INV are 1/tau_m and 1/t_relax (the right-hand side multiplies)
(S_KV, S_PCR, S_QMAX, S_GP, S_TAUM_INV, S_TAUV, S_PMIN, S_RF, S_MUC, S_KT, S_CT, S_FFLOOR,
 S_TRELAX_INV, S_KSTOP, S_DSTOP, S_G, S_VTOL, S_TSTICK, S_TA, S_NSUB, S_ETOL_PHI, S_KEEP,
 S_WTORQUE, S_REVERSE, S_FLOWGAIN, S_KI, S_PGUARD, S_OFFN, S_QE_GUARD, S_ETOL_REL, S_TDEAD,
 S_SYMM, S_NCLEAR, S_STOPMARGIN, S_REST, S_FLOWGAIN_POS, S_KEEP_POS, S_PLIMIT) = range(38)
# the RK4 step's limit h * lambda on the contact's fastest rate, and the physical bounds past
# which a state counts as diverged (SimParams)
S_HLAMBDA, S_PBOUND, S_WBOUND, S_VBOUND, S_DBOUND = range(38, 43)
# S_BLANK_OPEN: 1 where the detection does not read a pressing joint's open valve as contact
# loss (DetectionParams); S_KI_POS: the position loop's integral gain (ControllerParams)
S_BLANK_OPEN, S_KI_POS = 43, 44
# S_MINDUTY: the valves' shortest pulse, a fraction of the sample; 1: no pulse width modulation
# (ControllerParams.valve_min_duty)
S_MINDUTY = 45
# S_ETOL_FREE, S_FLOWGAIN_FREE: the position loop's angle tolerance and flow gain of a finger
# without detected contact (ControllerParams.free_angle_tolerance, free_flow_gain)
S_ETOL_FREE, S_FLOWGAIN_FREE = 46, 47
# S_BUMPLESS: 1 where a posture joint's target is taken from its measured angle at its finger's
# detected contact and the hold only fills (ControllerParams.bumpless_hold); S_RELEASE_BAND: a
# torque reference within this fraction of the joint's M_grasp counts as zero
# (ControllerParams.release_band)
S_BUMPLESS, S_RELEASE_BAND = 48, 49
NS = S_RELEASE_BAND + 1

# absolute tolerances of the state's groups, ~1e-6 of each group's working scale: the Radau
# reference's (plant.reference.atol_vector), and the scale of the rest test
# (plant.integrator.at_rest)
ATOL_PHI = 1e-9      # rad
ATOL_OMEGA = 1e-7    # rad/s
ATOL_VOLUME = 1e-16  # m^3 (strokes ~1e-7)
ATOL_XI = 1e-12      # m, pad elements
ATOL_NU = 1e-10      # pump speed
ATOL_POS = 1e-11     # m, object position
ATOL_VEL = 1e-9      # m/s, object velocity
ATOL_PUMPED = 1e-16  # m^3
ATOL_PUSH = 1e-12    # N s

# object columns
# O_SUBSTEPS: the multiple of SimParams' step counts this object's contact needs
# (simulation.sample.substep_factor, filled once per object by the env; object_array puts 1)
O_R, O_X, O_Y, O_M, O_K, O_C, O_MUS, O_MUK, O_SUBSTEPS = range(9)
NO = O_SUBSTEPS + 1
