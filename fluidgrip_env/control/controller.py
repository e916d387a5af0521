"""Low-level controller: hybrid position/torque joint controllers sharing one pump.

Per sample (ZOH, eq. 17), from the measured outputs, the contact information of the detection and
the modified references w_s = (phi_s, M_s):
1. mode per joint: torque control once its finger is in contact and M_s != 0, kept while the
   contact lasts (a torque reference of zero then relaxes the finger); position control otherwise.
   A torque reference within ControllerParams.release_band of M_grasp counts as zero
   (`torque_reference`). A joint whose plan holds a posture (PlanParams.hold) stays in position
   control while its finger presses (M_s > 0), bounded by its own M_s, and switches to torque to
   release. With ControllerParams.bumpless_hold its target is phi_s plus the offset by which
   its finger had closed past phi_s at its first detected contact, and while the finger presses
   the loop only fills (one-sided: it never pulls the finger off the object); a joint asked to
   press (M_s > 0) without a detected contact seeks it one tolerance past phi_s (a guarded
   move).
   In torque mode the reference torque is relaxed by K_c * (phi - phi_s - dead band) where the
   joint has closed beyond its angle reference by more than the dead band (hybrid force-position
   control with a compliance). In position mode with the finger's contact detected, the joint
   presses with at most `position_torque_limit` * M_grasp (the force limit of hybrid control);
2. demand per joint, normalised by its tolerance, and the fluid volume that would remove it,
   times the flow gain of the joint's mode (a position-controlled joint of a finger without
   detected contact: the free-motion tolerance and gain, ControllerParams.free_*); in position
   mode with ControllerParams.position_integral_gain, the demand also grows with the integral of
   the normalised error inside the tolerance since the joint's valve last opened;
3. group: joints with |demand| >= 1, and open valves down to the keep-open level of their mode
   (hysteresis);
4. pump direction by a weighted vote (torque joints first), reversed only when the opposite demand
   is `reverse_ratio` times larger: this is what keeps n_uP small;
5. valves open for the group members whose demand has the pump's direction;
6. nonlinear PI pulse width: the model (square-root orifice law and pump slip) is inverted for the
   pulse width whose line pressure delivers the group's gained volume error within one sample
   (proportional part); the integral of the largest normalised demand of the open valves
   scales that flow up while an error persists (integral part). With pulse width modulated
   valves (ControllerParams.valve_min_duty < 1) the line pressure is the one the most
   demanding valve needs fully open, and each other valve's duty passes its own joint's flow.
"""

from __future__ import annotations

from numba import njit

from fluidgrip_env.control.layout import (
    CS_CONTACT,
    CS_INTEG,
    CS_MHAT,
    CS_PAM,
    CS_PHIM,
    CS_PINT,
    CS_POFF,
    CS_PSET,
    CS_SIG,
    CS_TMODE,
    CS_VALVE,
)
from fluidgrip_env.layout import at
from fluidgrip_env.plant.bundles import Orifices
from fluidgrip_env.plant.dynamics import KERNEL, displacement, solve_flow
from fluidgrip_env.plant.layout import (
    J_CA,
    J_ETOL_M,
    J_HOLDS_TORQUE,
    J_KE,
    J_KPOS,
    J_MGRASP,
    J_MINDUTY,
    J_VOL_M,
    S_BUMPLESS,
    S_ETOL_FREE,
    S_ETOL_PHI,
    S_ETOL_REL,
    S_FLOWGAIN,
    S_FLOWGAIN_FREE,
    S_FLOWGAIN_POS,
    S_GP,
    S_KEEP,
    S_KEEP_POS,
    S_KI,
    S_KI_POS,
    S_KV,
    S_MINDUTY,
    S_PCR,
    S_PGUARD,
    S_PLIMIT,
    S_QMAX,
    S_RELEASE_BAND,
    S_REVERSE,
    S_SYMM,
    S_TA,
    S_TAUV,
    S_TDEAD,
    S_WTORQUE,
)

# rows of the controller's scratch array `cw` (shape (NCW, N))
CW_D, CW_DV, CW_CAND, CW_PA, CW_OPEN, CW_Q, CW_DQ = range(7)
NCW = 7


@njit(**KERNEL)
def orifice_drop(y, kv, pcr):
    """The pressure drop d at which one open valve passes the flow y: kv g(d) = y for the
    regularised orifice law g(d) = d / (d^2 + p_cr^2)^(1/4) (dynamics.flow_residual). g is odd
    and concave for d > 0, so Newton from the lower bound max(z^2, z sqrt(p_cr)), z = |y|/kv,
    climbs to the root monotonically; it stops once a step is below 1e-3 Pa."""
    z = abs(y) / kv
    d = max(z * z, z * pcr ** 0.5)
    for _ in range(50):
        r2 = d * d + pcr * pcr
        i4 = 1.0 / r2 ** 0.25
        g = d * i4
        dg = (0.5 * d * d + pcr * pcr) * i4 / r2
        step = (z - g) / dg
        d += step
        if abs(step) < 1.0e-3:
            break
    return d if y >= 0.0 else -d


@njit(**KERNEL)
def torque_reference(J, S, q, m):
    """The torque reference M_s of joint q as the controller and the detection read it: within
    the release band of its M_grasp it counts as zero (ControllerParams.release_band)."""
    return 0.0 if abs(m) < S[S_RELEASE_BAND] * J[q, J_MGRASP] else m


# KERNEL: solve_flow is inlined here and compiled with these options (dynamics.INLINE)
@njit(**KERNEL)
def control(cs, J, S, finger_of, phi_s, m_s, uv_new, cw):
    """Compute the valve commands (into uv_new) and return the pump command u_P in [-1, 1]."""
    N = phi_s.shape[0]
    ncf = at(CS_CONTACT, N, 0)
    etol = S[S_ETOL_PHI]
    bumpless = S[S_BUMPLESS] > 0.0
    wp = 0.0
    wn = 0.0
    for q in range(N):
        f = finger_of[q]
        posture = J[q, J_HOLDS_TORQUE] < 0.5
        ms = torque_reference(J, S, q, m_s[q])
        touching = cs[ncf + f] > 0.5
        phim = cs[at(CS_PHIM, N, 0) + q]
        if bumpless and posture:
            # the transfer to the hold: where the finger has closed past phi_s at its first
            # detected contact, the target keeps that offset, so it does not drain back (off
            # the object); where it lags, the target is phi_s, a press within the force limit
            if not touching:
                cs[at(CS_PSET, N, 0) + q] = 0.0
            elif cs[at(CS_PSET, N, 0) + q] < 0.5:
                cs[at(CS_POFF, N, 0) + q] = max(phim - phi_s[q], 0.0)
                cs[at(CS_PSET, N, 0) + q] = 1.0
        if not touching:
            cs[at(CS_TMODE, N, 0) + q] = 0.0
        elif ms < 0.0:
            cs[at(CS_TMODE, N, 0) + q] = 1.0
        elif ms > 0.0:
            # a posture joint holds its angle while the finger presses; it releases by torque
            cs[at(CS_TMODE, N, 0) + q] = 0.0 if posture else 1.0
        if cs[at(CS_TMODE, N, 0) + q] > 0.5:
            target = ms
            if target > 0.0:
                over = phim - phi_s[q]
                if over > S[S_TDEAD]:
                    target -= J[q, J_KPOS] * (over - S[S_TDEAD])
                elif over < -S[S_TDEAD] and S[S_SYMM] > 0.0:
                    # a compliance trims the reference: it may raise it by a fraction at most
                    target = min(target - J[q, J_KPOS] * (over + S[S_TDEAD]),
                                 target * (1.0 + S[S_SYMM]))
                target = max(target, 0.0)
            e = target - cs[at(CS_MHAT, N, 0) + q]
            d = e / max(J[q, J_ETOL_M], S[S_ETOL_REL] * abs(target))
            dv = e * J[q, J_VOL_M] * S[S_FLOWGAIN]
            w = S[S_WTORQUE]
            keep = S[S_KEEP]
        else:
            # a finger without detected contact moves free: the free-motion tolerance and gain
            free = not touching
            e = phi_s[q] - phim
            if bumpless and posture and touching:
                e += cs[at(CS_POFF, N, 0) + q]
                if ms > 0.0:
                    e = max(e, 0.0)  # pressing: the hold fills, never drains off the object
            elif bumpless and free and ms > 0.0:
                # a guarded move: asked to press without a detected contact, the joint seeks
                # it one tolerance past phi_s, so it cannot rest short of the object inside
                # the dead band
                e += S[S_ETOL_FREE]
            d = e / (S[S_ETOL_FREE] if free else etol)
            if S[S_KI_POS] > 0.0:
                # integral of the normalised error inside the tolerance since the valve last
                # opened (reset below): it closes the dead band's rest, and outside the band the
                # proportional pulse acts alone (conditional integration, no wind-up on ramps)
                ipos = cs[at(CS_PINT, N, 0) + q]
                if abs(d) < 1.0:
                    ipos += S[S_TA] * d
                cs[at(CS_PINT, N, 0) + q] = ipos
                d += S[S_KI_POS] * ipos
            a = displacement(J, q, phim)
            # stroke volume plus the chamber compression for the changed elastic return torque
            dv = (a * e + J[q, J_CA] * J[q, J_KE] * e / a) * (S[S_FLOWGAIN_FREE] if free
                                                              else S[S_FLOWGAIN_POS])
            w = 1.0
            keep = S[S_KEEP_POS]
            if touching and S[S_PLIMIT] > 0.0:
                # force limit of hybrid control: in contact, press with at most the bound; a
                # posture joint's follows its torque reference (M_hold waiting, M_r grasping)
                ref = ms if posture and ms > 0.0 else J[q, J_MGRASP]
                bound = S[S_PLIMIT] * ref
                em = bound - cs[at(CS_MHAT, N, 0) + q]
                dm = em / max(J[q, J_ETOL_M], S[S_ETOL_REL] * bound)
                if dm < d:
                    d = dm
                    dv = em * J[q, J_VOL_M] * S[S_FLOWGAIN]
                    w = S[S_WTORQUE]
                    keep = S[S_KEEP]
        cw[CW_D, q] = d
        cw[CW_DV, q] = dv
        ad = abs(d)
        cand = ad >= 1.0 or (cs[at(CS_VALVE, N, 0) + q] > 0.0 and ad >= keep)
        cw[CW_CAND, q] = 1.0 if cand else 0.0
        if cand:
            if d > 0.0:
                wp += w * d
            else:
                wn -= w * d
    sig_prev = cs[at(CS_SIG, N, 0)]
    if wp == 0.0 and wn == 0.0:
        sig = 0.0
    elif sig_prev > 0.0:
        sig = -1.0 if wn > S[S_REVERSE] * wp else 1.0
    elif sig_prev < 0.0:
        sig = 1.0 if wp > S[S_REVERSE] * wn else -1.0
    else:
        sig = 1.0 if wp >= wn else -1.0
    nopen = 0
    vol = 0.0
    dmax = 0.0
    for q in range(N):
        cw[CW_PA, q] = cs[at(CS_PAM, N, 0) + q]
        op = cw[CW_CAND, q] > 0.5 and cw[CW_D, q] * sig > 0.0
        uv_new[q] = 1.0 if op else 0.0
        if op or cs[at(CS_TMODE, N, 0) + q] > 0.5:
            cs[at(CS_PINT, N, 0) + q] = 0.0
        cw[CW_OPEN, q] = uv_new[q]
        if op:
            nopen += 1
            vol += abs(cw[CW_DV, q])
            dmax = max(dmax, abs(cw[CW_D, q]))
    integ = cs[at(CS_INTEG, N, 0)]
    if nopen == 0:
        cs[at(CS_INTEG, N, 0)] = 0.0
        return 0.0
    if sig != sig_prev:
        integ = 0.0
    integ += S[S_TA] * dmax
    # the integral part scales the demanded flow: added to the duty directly it would overshoot
    # small demands, since the pump acts as a stiff pressure source (~6e4 Pa per unit duty)
    qd = sig * vol / S[S_TA] * (1.0 + S[S_KI] * integ)
    if S[S_MINDUTY] < 1.0:
        # pulse width modulation: the line pressure at which the most demanding valve passes its
        # own joint's flow fully open; every other open valve's duty passes its own at that
        # pressure (at least the shortest pulse, and the valve's switching time)
        kv, pcr = S[S_KV], S[S_PCR]
        scale = (1.0 + S[S_KI] * integ) / S[S_TA]
        pt = -1.0e300 if sig > 0.0 else 1.0e300
        qset = -1  # the valve that sets the pressure: open for the whole sample
        for q in range(N):
            if cw[CW_OPEN, q] > 0.5:
                pq = cw[CW_PA, q] + orifice_drop(sig * abs(cw[CW_DV, q]) * scale, kv, pcr)
                if (pq > pt) if sig > 0.0 else (pq < pt):
                    pt = pq
                    qset = q
        if pt < S[S_PGUARD]:
            pt = S[S_PGUARD]
            qset = -1
        tv = S[S_TAUV] / S[S_TA]
        qd = 0.0
        for q in range(N):
            if cw[CW_OPEN, q] > 0.5:
                dp = pt - cw[CW_PA, q]
                full = kv * dp / (dp * dp + pcr * pcr) ** 0.25
                duty = 1.0
                if full * sig <= 0.0:
                    duty = 0.0  # the guard's pressure would serve it the wrong way: it waits
                elif q != qset:
                    # each joint's shortest pulse moves it by at most 0.9 of the angle
                    # tolerance (J_MINDUTY), and no valve switches faster than its switching
                    # time
                    dmin = min(max(J[q, J_MINDUTY], tv), 1.0)
                    duty = min(max(abs(cw[CW_DV, q]) * scale / abs(full), dmin), 1.0)
                uv_new[q] = duty
                qd += duty * full
    else:
        # line pressure at which the open valves pass the demanded total flow (slope 0: no pump
        # term)
        p0 = 0.0
        lo = 1.0e300
        hi = -1.0e300
        for q in range(N):
            if cw[CW_OPEN, q] > 0.5:
                p0 += cw[CW_PA, q] / nopen
                lo = min(lo, cw[CW_PA, q])
                hi = max(hi, cw[CW_PA, q])
        valves = Orifices(cw[CW_PA], cw[CW_OPEN], N, S[S_KV], S[S_PCR], cw[CW_Q], cw[CW_DQ])
        pt = solve_flow(qd, 0.0, valves, p0, lo, hi, True)[0]
        if pt < S[S_PGUARD]:
            pt = S[S_PGUARD]
    # pump law inverted for that pressure and flow (quasi-static line), then the integral part
    up = (S[S_GP] * pt + qd) / S[S_QMAX]
    if up * sig < 0.0:
        up = 0.0
    up = min(max(up, -1.0), 1.0)
    cs[at(CS_INTEG, N, 0)] = integ
    cs[at(CS_SIG, N, 0)] = sig
    return up
