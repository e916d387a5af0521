"""Right-hand side of the plant ODE (paper eqs. 13-16), as plain scalar code compiled by numba.

One source serves production and reference: `rhs` is what the fixed-step RK4 of
`plant.integrator` calls, and what `scipy.integrate.solve_ivp` calls in the fidelity tests.

Modelling choices (derivations and sources in docs/model.md):
- the pump line is quasi-static: its time constant C_L / (sum K_v/sqrt(p_cr) + G_P) is ~0.2 ms,
  250x shorter than a sample, so its pressure solves the flow balance
  Q_max nu - G_P p_L = sum_q s_q K_v g(p_L - p_A,q) at every evaluation (safeguarded Newton,
  within 6.2e-3 Pa). The valve flows are Newton's last linearisation, which sums to the pump's
  flow at that p_L: fluid is conserved between pump and chambers to rounding;
- valve openings ramp linearly between their commands over `valve_time`, so a closed valve passes
  exactly nothing and needs no state;
- pad friction is a Dahl element (a pure ODE, bounded by mu_c F_n), table friction Karnopp's
  stick-slip law with a restoring term that brings a stuck object's residual velocity to zero.
"""

from __future__ import annotations

import math

from numba import njit

from fluidgrip_env.jit import NO_RUNTIME
from fluidgrip_env.layout import (
    X_NU,
    X_OMEGA,
    X_OVX,
    X_OVY,
    X_OX,
    X_OY,
    X_PLINE,
    X_PUMPED,
    X_PUSH,
    X_VOLUME,
    X_XI,
    at,
)
from fluidgrip_env.plant.bundles import Orifices
from fluidgrip_env.plant.layout import (
    F_BX,
    F_BY,
    F_MIRROR,
    F_SPLAY,
    J_A0,
    J_CA_INV,
    J_D,
    J_INERTIA,
    J_KE,
    J_LEN,
    J_MASS,
    J_SPAN,
    J_TAPER_RATE,
    J_TAU0,
    J_V0,
    O_C,
    O_K,
    O_M,
    O_MUK,
    O_MUS,
    O_R,
    S_CT,
    S_DSTOP,
    S_FFLOOR,
    S_G,
    S_GP,
    S_KSTOP,
    S_KT,
    S_KV,
    S_MUC,
    S_PCR,
    S_PMIN,
    S_QMAX,
    S_RF,
    S_TAUM_INV,
    S_TAUV,
    S_TRELAX_INV,
    S_TSTICK,
    S_VTOL,
)

# Compile options of the plant kernel. "contract" lets LLVM fuse a*b + c into one FMA, rounded
# once instead of twice (never less accurate, and cheaper). No flag that assumes
# finite values (nnan, ninf): a diverging integration must still show up as NaN or inf. No
# reference counting (fluidgrip_env.jit).
KERNEL = {"cache": True, "error_model": "numpy", "fastmath": {"contract"}, **NO_RUNTIME}
# The hot callees are inlined into their callers in numba's IR: a call passes every array as a
# struct the callee unpacks again, and LLVM cannot optimise across the call (the measured gains
# and the compile time they cost: docs/model.md, section 5). Inlined code is compiled with its
# caller's options, not these: every function that calls an INLINE one is compiled with KERNEL
# too (tests/test_physics.py).
INLINE = {**KERNEL, "inline": "always"}

# rows of the scratch array `sc` (shape (NSC, N)); the last rows hold per-finger values
SC_PA, SC_S, SC_UX, SC_UY, SC_DUX, SC_DUY, SC_JX, SC_JY, SC_THD, SC_TAU, SC_TAUC = range(11)
SC_GX, SC_GY, SC_M, SC_B, SC_FN, SC_Q, SC_DQ, SC_TH0, SC_SN0, SC_CS0 = range(11, 21)
NSC = 21  # SC_M needs N*N entries in a row of N: it holds one finger's m x m matrix (m*m <= N*N)

# |angle - anchor| up to which `rhs` rotates the anchor's sine and cosine: the series below then
# err by < 0.25^13/13! = 2.4e-18 (sine) and 0.25^14/14! = 4.3e-20 (cosine), under half an ulp
ROTATE_MAX = 0.25
# Taylor coefficients of sin d / d - 1 and cos d - 1 in powers of d^2 (numba reads module tuples
# as constants)
SIN_C = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 6))
COS_C = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(1, 7))

# indices of the auxiliary output vector `aux` written by rhs
# A_DMAX: the deepest penetration of a link's pad into the object, m
A_PL, A_FOX, A_FOY, A_NTOUCH, A_QSUM, A_DMAX = range(6)
NA = 6


@njit(**KERNEL)
def displacement(J, q, phi):
    """a(phi) = dV_g/dphi."""
    return J[q, J_A0] * (1.0 - J[q, J_TAPER_RATE] * phi)


@njit(**KERNEL)
def geometric_volume(J, q, phi):
    return J[q, J_V0] + J[q, J_A0] * (phi - 0.5 * J[q, J_TAPER_RATE] * phi * phi)


@njit(**KERNEL)
def chamber_pressure(J, q, phi, volume, pmin):
    return max((volume - geometric_volume(J, q, phi)) * J[q, J_CA_INV], pmin)


@njit(**KERNEL)
def return_torque(J, q, phi):
    return J[q, J_TAU0] + J[q, J_KE] * phi


@njit(**INLINE)
def flow_residual(p, supply, slope, o):
    """f(p) = supply - slope*p - sum_q s_q kv g(p - pa_q) and df/dp over the valves `o`
    (bundles.Orifices), with the regularised square-root law g(dp) = dp / (dp^2 + p_cr^2)^(1/4)
    (odd, smooth, monotone; one sqrt pair and one division per open valve); each open valve's
    flow s_q kv g and its derivative go to o.qv, o.dqv."""
    pa, s, n, kv, pcr, qv, dqv = o
    f = supply - slope * p
    df = -slope
    for q in range(n):
        if s[q] > 0.0:
            d = p - pa[q]
            r2 = d * d + pcr * pcr
            # 1/r2 = (1/r4)^4: one division instead of two, a few ulps apart
            i4 = 1.0 / math.sqrt(math.sqrt(r2))
            i2 = i4 * i4
            qv[q] = s[q] * kv * d * i4
            dqv[q] = s[q] * kv * (0.5 * d * d + pcr * pcr) * (i4 * i2 * i2)
            f -= qv[q]
            df -= dqv[q]
    return f, df


@njit(**INLINE)
def solve_flow(supply, slope, o, p0, lo, hi, widen):
    """Root p of f(p) = supply - slope*p - sum_q s_q kv g(p - pa_q) over the valves `o`
    (bundles.Orifices), which falls with p; returns (p, pe), pe the last iterate where
    flow_residual wrote the valve flows o.qv and their derivatives o.dqv (the flows at p are
    then qv + dqv (p - pe) to O(|p - pe|^2)).

    [lo, hi] must bracket the root unless `widen`, which widens it first. Newton steps, bisection
    whenever Newton would leave the bracket; stops once a Newton step is below 10 Pa. The error
    after a Newton step d is ~|f''/2f'| d^2, and |g''/2g'| <= 0.31 / p_cr for the orifice law
    (each valve's term; the pump's is linear), so the returned iterate is within ~6.2e-3 Pa of
    the root at p_cr = 5 kPa, 1.5e-8 of the 4 bar working range (Radau's rtol in the fidelity
    tests is 1e-8); the flows linearised from pe are within 0.31/p_cr K_v/sqrt(p_cr) d^2 =
    4.6e-13 m^3/s of the orifice law there (tests/test_physics.py).
    """
    if widen:
        step = 1.0e4
        for _ in range(200):
            if flow_residual(lo, supply, slope, o)[0] >= 0.0:
                break
            lo -= step
            step *= 2.0
        step = 1.0e4
        for _ in range(200):
            if flow_residual(hi, supply, slope, o)[0] <= 0.0:
                break
            hi += step
            step *= 2.0
    p = min(max(p0, lo), hi)
    pe = p
    for _ in range(100):
        pe = p
        f, df = flow_residual(p, supply, slope, o)
        newton = df < 0.0
        pn = p - f / df if newton else p
        # a Newton step below 10 Pa leaves < 6.2e-3 Pa (quadratic convergence; docstring).
        # Tested before the bracket: from a start within an ulp of the root the step rounds
        # to nothing, pn == p sits on the bracket's end just moved there, and the safeguard
        # below would bisect away from the root
        if newton and abs(pn - p) < 10.0:
            return pn, pe
        if f > 0.0:
            lo = p
        else:
            hi = p
        if not newton or pn <= lo or pn >= hi:
            pn = 0.5 * (lo + hi)
        # a small bisection step proves nothing, only a small bracket does
        if hi - lo < 1.0e-7:
            return pn, pe
        p = pn
    return p, pe


@njit(**INLINE)
def line_pressure(S, nu, sc, n, p0):
    """Quasi-static pump-line pressure for chamber pressures sc[SC_PA] and openings sc[SC_S],
    floored at the cavitation pressure p_min; returns it with the pressure where the valve flows
    sc[SC_Q] and their derivatives sc[SC_DQ] were evaluated (solve_flow)."""
    qmax, gp, pmin = S[S_QMAX], S[S_GP], S[S_PMIN]
    pa = sc[SC_PA]
    s = sc[SC_S]
    pst = qmax * nu / gp
    lo = pst
    hi = pst
    any_open = False
    for q in range(n):
        if s[q] > 0.0:
            any_open = True
            lo = min(lo, pa[q])
            hi = max(hi, pa[q])
    if not any_open:
        p = max(pst, pmin)
        return p, p
    o = Orifices(pa, s, n, S[S_KV], S[S_PCR], sc[SC_Q], sc[SC_DQ])
    if lo < pmin:
        if flow_residual(pmin, qmax * nu, gp, o)[0] <= 0.0:
            return pmin, pmin  # the pump cavitates: it delivers only what the valves pass there
        lo = pmin
    return solve_flow(qmax * nu, gp, o, p0, lo, hi, False)


@njit(**KERNEL)
def solve_small(sc, m):
    """Solve A x = b in place for one finger's small SPD mass matrix, A = sc[SC_M] (row-major
    m x m) and b = sc[SC_B], which becomes x. Gaussian elimination without pivoting (SPD)."""
    for k in range(m):
        piv = sc[SC_M, k * m + k]
        for i in range(k + 1, m):
            f = sc[SC_M, i * m + k] / piv
            for j in range(k, m):
                sc[SC_M, i * m + j] -= f * sc[SC_M, k * m + j]
            sc[SC_B, i] -= f * sc[SC_B, k]
    for k in range(m - 1, -1, -1):
        acc = sc[SC_B, k]
        for j in range(k + 1, m):
            acc -= sc[SC_M, k * m + j] * sc[SC_B, j]
        sc[SC_B, k] = acc / sc[SC_M, k * m + k]


@njit(**KERNEL)
def finger_accelerations(x, dx, J, sc, N, q0, m):
    """dx of finger q0..q0+m-1's joints: its mass matrix M(phi) and bias from the link geometry in
    `sc` (unit vectors, their derivatives, absolute angular rates), then M domega = tau - bias
    (eq. 13) with the joint torques sc[SC_TAU]."""
    for i in range(m * m):
        sc[SC_M, i] = 0.0
    for i in range(m):
        sc[SC_B, i] = sc[SC_TAU, q0 + i]
    for k in range(m):
        qk = q0 + k
        mk = J[qk, J_MASS]
        # COM Jacobian columns (in gx, gy) and the centripetal acceleration of link k's COM
        sc[SC_GX, qk] = 0.5 * J[qk, J_LEN] * sc[SC_DUX, qk]
        sc[SC_GY, qk] = 0.5 * J[qk, J_LEN] * sc[SC_DUY, qk]
        ax = -0.5 * J[qk, J_LEN] * sc[SC_THD, qk] * sc[SC_THD, qk] * sc[SC_UX, qk]
        ay = -0.5 * J[qk, J_LEN] * sc[SC_THD, qk] * sc[SC_THD, qk] * sc[SC_UY, qk]
        for i in range(k - 1, -1, -1):
            qi = q0 + i
            sc[SC_GX, qi] = sc[SC_GX, qi + 1] + J[qi, J_LEN] * sc[SC_DUX, qi]
            sc[SC_GY, qi] = sc[SC_GY, qi + 1] + J[qi, J_LEN] * sc[SC_DUY, qi]
            ax -= J[qi, J_LEN] * sc[SC_THD, qi] * sc[SC_THD, qi] * sc[SC_UX, qi]
            ay -= J[qi, J_LEN] * sc[SC_THD, qi] * sc[SC_THD, qi] * sc[SC_UY, qi]
        for i in range(k + 1):
            gi_x = sc[SC_GX, q0 + i]
            gi_y = sc[SC_GY, q0 + i]
            sc[SC_B, i] -= mk * (gi_x * ax + gi_y * ay)
            for j in range(k + 1):
                sc[SC_M, i * m + j] += mk * (gi_x * sc[SC_GX, q0 + j]
                                             + gi_y * sc[SC_GY, q0 + j]) + J[qk, J_INERTIA]
    solve_small(sc, m)
    iom = at(X_OMEGA, N, 0)
    for i in range(m):
        dx[q0 + i] = x[iom + q0 + i]
        dx[iom + q0 + i] = sc[SC_B, i]


@njit(**INLINE)
def two_link_accelerations(x, dx, J, sc, N, q0):
    """`finger_accelerations` for m = 2, written out: the generic loops cost a two-link finger
    several times its arithmetic (-16 % per sample). The same mass matrix and bias (the
    symmetric m10 not computed twice), solved by Cramer's rule, so dx differs from the generic
    elimination in the last bits (tests/test_physics.py). Writes no scratch."""
    q1 = q0 + 1
    l0 = J[q0, J_LEN]
    l1 = J[q1, J_LEN]
    # link 0
    mk = J[q0, J_MASS]
    gx0 = 0.5 * l0 * sc[SC_DUX, q0]
    gy0 = 0.5 * l0 * sc[SC_DUY, q0]
    ax = -0.5 * l0 * sc[SC_THD, q0] * sc[SC_THD, q0] * sc[SC_UX, q0]
    ay = -0.5 * l0 * sc[SC_THD, q0] * sc[SC_THD, q0] * sc[SC_UY, q0]
    b0 = sc[SC_TAU, q0]
    b0 -= mk * (gx0 * ax + gy0 * ay)
    m00 = mk * (gx0 * gx0 + gy0 * gy0) + J[q0, J_INERTIA]
    # link 1
    mk = J[q1, J_MASS]
    gx1 = 0.5 * l1 * sc[SC_DUX, q1]
    gy1 = 0.5 * l1 * sc[SC_DUY, q1]
    ax = -0.5 * l1 * sc[SC_THD, q1] * sc[SC_THD, q1] * sc[SC_UX, q1]
    ay = -0.5 * l1 * sc[SC_THD, q1] * sc[SC_THD, q1] * sc[SC_UY, q1]
    gx0 = gx1 + l0 * sc[SC_DUX, q0]
    gy0 = gy1 + l0 * sc[SC_DUY, q0]
    ax -= l0 * sc[SC_THD, q0] * sc[SC_THD, q0] * sc[SC_UX, q0]
    ay -= l0 * sc[SC_THD, q0] * sc[SC_THD, q0] * sc[SC_UY, q0]
    ink = J[q1, J_INERTIA]
    b0 -= mk * (gx0 * ax + gy0 * ay)
    m00 += mk * (gx0 * gx0 + gy0 * gy0) + ink
    m01 = mk * (gx0 * gx1 + gy0 * gy1) + ink  # = m10
    b1 = sc[SC_TAU, q1]
    b1 -= mk * (gx1 * ax + gy1 * ay)
    m11 = mk * (gx1 * gx1 + gy1 * gy1) + ink
    # Cramer's rule: one division instead of elimination's three in a row (their latencies add
    # up); the matrix is SPD with a condition number of ~30, so it loses nothing measurable
    inv = 1.0 / (m00 * m11 - m01 * m01)
    iom = at(X_OMEGA, N, 0)
    dx[q0] = x[iom + q0]
    dx[q1] = x[iom + q1]
    dx[iom + q0] = (m11 * b0 - m01 * b1) * inv
    dx[iom + q1] = (m00 * b1 - m01 * b0) * inv


@njit(**INLINE)
def rhs(t_rel, x, dx, plant, u, sc, aux, rotate=False):
    """dx/dt for the whole plant (bundles.Plant); also fills `aux` and the contact torques
    sc[SC_TAUC].

    t_rel is the time since the start of the current sample (valve ramps), `u` the inputs held
    over it (bundles.Held: the pump command, the valve commands of the previous and current
    sample, eq. 17).

    Each link's sine and cosine: without `rotate`, math.sin and math.cos, kept in sc as the
    anchor (SC_TH0, SC_SN0, SC_CS0); with it, the anchor rotated by the angle's distance d from
    it (the addition theorem, sin d and cos d from their series), where |d| <= ROTATE_MAX, else
    math.sin and math.cos again, which become the anchor. integrate_sample evaluates every
    stage of a sample but its first so: the same values to an ulp or two, at a fraction of the
    cost (sincos took 17 % of the kernel's time). Every anchor is an exact sincos, so the error
    does not grow along the sample, and the first evaluation sets them from the sample's start
    state, so the sample stays a function of that state alone.
    """
    J, F, S, O, first = plant
    up, uv_prev, uv_now = u
    nf = first.shape[0] - 1
    N = first[nf]
    pmin = S[S_PMIN]

    # --- hydraulics (eqs. 14-16)
    ramp = min(t_rel / S[S_TAUV], 1.0)  # the same for every valve: one division, not N
    for q in range(N):
        sc[SC_PA, q] = chamber_pressure(J, q, x[q], x[at(X_VOLUME, N, 0) + q], pmin)
        sc[SC_S, q] = uv_prev[q] + (uv_now[q] - uv_prev[q]) * ramp
    nu = x[at(X_NU, N, 0)]
    pl, pe = line_pressure(S, nu, sc, N, x[at(X_PLINE, N, 0)])
    qsum = 0.0
    for q in range(N):
        qv = 0.0
        if sc[SC_S, q] > 0.0:
            # Newton's last linearisation, from its last iterate pe to pl (< 0.1 Pa apart):
            # no square roots again, and the flows sum to the pump's at pl (pumped volume and
            # chambers agree to rounding); the linearisation's own error is ~g''(pl - pe)^2
            qv = sc[SC_Q, q] + sc[SC_DQ, q] * (pl - pe)
        dx[at(X_VOLUME, N, 0) + q] = qv
        qsum += qv
    dx[at(X_NU, N, 0)] = (up - nu) * S[S_TAUM_INV]
    if pl <= pmin:
        dx[at(X_PUMPED, N, 0)] = qsum
    else:
        dx[at(X_PUMPED, N, 0)] = S[S_QMAX] * nu - S[S_GP] * pl
    dx[at(X_PLINE, N, 0)] = 0.0
    aux[A_PL] = pl
    aux[A_QSUM] = qsum

    # --- kinematics
    for f in range(nf):
        q0 = first[f]
        sgn = F[f, F_MIRROR]
        th = -F[f, F_SPLAY]
        thd = 0.0
        px = F[f, F_BX]
        py = F[f, F_BY]
        for q in range(q0, first[f + 1]):
            th += x[q]
            thd += x[at(X_OMEGA, N, 0) + q]
            if rotate and abs(th - sc[SC_TH0, q]) <= ROTATE_MAX:
                d = th - sc[SC_TH0, q]
                d2 = d * d
                sd = d * (1.0 + d2 * (SIN_C[0] + d2 * (SIN_C[1] + d2 * (SIN_C[2] + d2 * (
                    SIN_C[3] + d2 * SIN_C[4])))))
                cd = 1.0 + d2 * (COS_C[0] + d2 * (COS_C[1] + d2 * (COS_C[2] + d2 * (
                    COS_C[3] + d2 * (COS_C[4] + d2 * COS_C[5])))))
                sn = sc[SC_SN0, q] * cd + sc[SC_CS0, q] * sd
                cs = sc[SC_CS0, q] * cd - sc[SC_SN0, q] * sd
            else:
                sn = math.sin(th)
                cs = math.cos(th)
                sc[SC_TH0, q] = th
                sc[SC_SN0, q] = sn
                sc[SC_CS0, q] = cs
            sc[SC_UX, q] = -sgn * sn
            sc[SC_UY, q] = cs
            sc[SC_DUX, q] = -sgn * cs
            sc[SC_DUY, q] = -sn
            sc[SC_JX, q] = px
            sc[SC_JY, q] = py
            sc[SC_THD, q] = thd
            px += J[q, J_LEN] * sc[SC_UX, q]
            py += J[q, J_LEN] * sc[SC_UY, q]

    # --- contacts: links are capsules of radius r_f, the object a disc
    R = O[O_R]
    ox, oy, ovx, ovy = x[at(X_OX, N, 0)], x[at(X_OY, N, 0)], x[at(X_OVX, N, 0)], x[at(X_OVY, N, 0)]
    rf, mu, kt, ct = S[S_RF], S[S_MUC], S[S_KT], S[S_CT]
    fox = 0.0
    foy = 0.0
    dmax = 0.0
    for q in range(N):
        sc[SC_TAUC, q] = 0.0
    for f in range(nf):
        sc[SC_FN, f] = 0.0
    for f in range(nf):
        q0 = first[f]
        for q in range(q0, first[f + 1]):
            ll = J[q, J_LEN]
            ex = ox - sc[SC_JX, q]
            ey = oy - sc[SC_JY, q]
            ixi = at(X_XI, N, 0) + q
            # the distance to the segment is at least the distance to its line: a link farther
            # than that (1 nm to spare for rounding) is out of contact without the division and
            # square root below, and the outcome is the one they would give
            if abs(ey * sc[SC_UX, q] - ex * sc[SC_UY, q]) > R + rf + 1e-9:
                dx[ixi] = -x[ixi] * S[S_TRELAX_INV]
                continue
            tt = (ex * sc[SC_UX, q] + ey * sc[SC_UY, q]) / ll
            tt = min(max(tt, 0.0), 1.0)
            cx = sc[SC_JX, q] + tt * ll * sc[SC_UX, q] - ox
            cy = sc[SC_JY, q] + tt * ll * sc[SC_UY, q] - oy
            dist = math.sqrt(cx * cx + cy * cy) + 1e-12
            delta = R + rf - dist
            if delta <= 0.0:
                dx[ixi] = -x[ixi] * S[S_TRELAX_INV]
                continue
            dmax = max(dmax, delta)
            nx = cx / dist
            ny = cy / dist
            # material point of link q at the middle of the overlap, in link coordinates
            pxc = ox + (R - 0.5 * delta) * nx
            pyc = oy + (R - 0.5 * delta) * ny
            al = (pxc - sc[SC_JX, q]) * sc[SC_UX, q] + (pyc - sc[SC_JY, q]) * sc[SC_UY, q]
            be = (pxc - sc[SC_JX, q]) * sc[SC_DUX, q] + (pyc - sc[SC_JY, q]) * sc[SC_DUY, q]
            # columns of its Jacobian dp/dphi_i for the joints i = q0..q of this finger
            sc[SC_GX, q] = al * sc[SC_DUX, q] - be * sc[SC_UX, q]
            sc[SC_GY, q] = al * sc[SC_DUY, q] - be * sc[SC_UY, q]
            for i in range(q - 1, q0 - 1, -1):
                sc[SC_GX, i] = sc[SC_GX, i + 1] + J[i, J_LEN] * sc[SC_DUX, i]
                sc[SC_GY, i] = sc[SC_GY, i + 1] + J[i, J_LEN] * sc[SC_DUY, i]
            vpx = 0.0
            vpy = 0.0
            for i in range(q0, q + 1):
                vpx += x[at(X_OMEGA, N, 0) + i] * sc[SC_GX, i]
                vpy += x[at(X_OMEGA, N, 0) + i] * sc[SC_GY, i]
            rvx = vpx - ovx
            rvy = vpy - ovy
            ddelta = -(rvx * nx + rvy * ny)
            fn = O[O_K] * delta + O[O_C] * ddelta
            if fn < 0.0:
                fn = 0.0
            tx = -ny
            ty = nx
            vt = rvx * tx + rvy * ty
            cap = mu * fn
            xi = x[ixi]
            dx[ixi] = vt - abs(vt) * kt * xi / max(cap, S[S_FFLOOR])
            ft = -(kt * xi + ct * vt)
            ft = min(max(ft, -cap), cap)
            fx = fn * nx + ft * tx
            fy = fn * ny + ft * ty
            for i in range(q0, q + 1):
                sc[SC_TAUC, i] += sc[SC_GX, i] * fx + sc[SC_GY, i] * fy
            fox -= fx
            foy -= fy
            sc[SC_FN, f] += fn
    ntouch = 0
    for f in range(nf):
        if sc[SC_FN, f] > 0.0:
            ntouch += 1
    aux[A_FOX] = fox
    aux[A_FOY] = foy
    aux[A_NTOUCH] = ntouch
    aux[A_DMAX] = dmax

    # --- object on the table: Karnopp stick-slip
    mo = O[O_M]
    w = mo * S[S_G]
    speed = math.sqrt(ovx * ovx + ovy * ovy)
    if speed >= S[S_VTOL]:
        frx = -O[O_MUK] * w * ovx / speed
        fry = -O[O_MUK] * w * ovy / speed
    else:
        rx = -fox - mo * ovx / S[S_TSTICK]
        ry = -foy - mo * ovy / S[S_TSTICK]
        rr = math.sqrt(rx * rx + ry * ry)
        if rr <= O[O_MUS] * w:
            frx = rx
            fry = ry
        else:
            # break-away: from mu_s at rest down to mu_k at the band's edge (a Stribeck curve with
            # v_tol as its velocity), so the friction force has no jump where the object starts
            # to slip; classical Karnopp drops to mu_k there, which costs RK4 its order
            mub = O[O_MUS] + (O[O_MUK] - O[O_MUS]) * speed / S[S_VTOL]
            frx = mub * w * rx / rr
            fry = mub * w * ry / rr
    dx[at(X_OX, N, 0)] = ovx
    dx[at(X_OY, N, 0)] = ovy
    dx[at(X_OVX, N, 0)] = (fox + frx) / mo
    dx[at(X_OVY, N, 0)] = (foy + fry) / mo
    # push impulse: contact force on the object while some, not all, fingers touch it
    if 0 < ntouch < nf:
        dx[at(X_PUSH, N, 0)] = math.sqrt(fox * fox + foy * foy)
    else:
        dx[at(X_PUSH, N, 0)] = 0.0

    # --- finger mechanics (eq. 13): M(phi) domega = tau - bias, per finger
    kst, dst = S[S_KSTOP], S[S_DSTOP]
    for q in range(N):
        phi = x[q]
        om = x[at(X_OMEGA, N, 0) + q]
        t = sc[SC_PA, q] * displacement(J, q, phi) - return_torque(J, q, phi) \
            - J[q, J_D] * om + sc[SC_TAUC, q]
        if phi < 0.0:
            t += -kst * phi - dst * om
        elif phi > J[q, J_SPAN]:
            t += kst * (J[q, J_SPAN] - phi) - dst * om
        sc[SC_TAU, q] = t
    for f in range(nf):
        q0 = first[f]
        m = first[f + 1] - q0
        if m == 2:
            two_link_accelerations(x, dx, J, sc, N, q0)
        else:
            finger_accelerations(x, dx, J, sc, N, q0, m)
