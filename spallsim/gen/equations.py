"""Equations of motion of the bearing model (docs/model.md; the paper's eqs. 1, 4-10, 16, corrected), with defects
of any profile on the outer race, the inner race and the balls.

Everything here works on a *group* of independent bearings ("lanes") at once: arrays are laid out
``[row, lane]`` so that the innermost loops run over lanes, with no branches, and compile to SIMD
instructions. One right-hand side serves the integrator, the static-equilibrium solver and the
post-hoc contact-force traces.

State rows for a bearing with ``nb`` balls (``nv = 3 + nb`` positions):

====================  ==============================================================
``0, 1``              inner-race centre x_in, y_in [m]
``2``                 resonator relative displacement z = y_r - y_in [m]; kept relative
                      because it is ~1e-10 m on a ~1e-5 m offset
``3 .. 3+nb``         ball radial displacement u_j = rho_j - (r_o - r_b) [m]
``nv .. 2 nv``        the velocities of the above [m/s]
``2 nv, 2 nv + 1``    cage phasor (cos, sin) of the cage angle; integrated as
                      c' = -omega_c s, s' = omega_c c so that no stage needs trigonometry
``2 nv + 2``          time tau [s] (tau' = 1), so that the right-hand side can read the speed profile
``2 nv + 3``          speed phase Phi [s], Phi' = omega(tau) / omega_nominal: every angle that turns
                      with the speed (cage, shaft, ball spin) is its nominal rate times Phi
====================  ==============================================================

Defect geometry (``GE``, ``GV``). A defect is a polyline in the frame of the body it is cut into (the
outer race, the inner race, a ball): vertices at (angle, radius) about the body's centre; between two
vertices of equal radius the surface is an arc about that centre, otherwise a straight chord. The
smooth partner is a circle: the ball (radius r_b) for a race defect, a race (r_o, concave; r_i,
convex) for a ball defect. Contacts sit at the local extrema of the distance between the circle's
centre and the polyline: a face touches where the centre projects onto its interior, a vertex where
both neighbouring faces' extrema clamp to it (sphere-against-polygon contact). A rectangular profile
gives the paper's defect exactly: the bottom arc r_o + Delta under the ball centre (eq. 4) and the
two rim corners as disc-against-point contacts.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

#: Bearings integrated side by side. The lane loops run over this compile-time constant, so LLVM
#: knows the trip count and vectorises each loop whole (measured 1.5x over a run-time count).
LANES = 8
# numpy error model: no branchy zero-division checks; nogil: corpus workers run kernels in threads.
# No fastmath: numba links a copy of every callee into each caller's module, and which copy runs depends on
# whether the kernels were just compiled or loaded from the cache. Under contraction, reassociation and
# no-signed-zeros together the copies were optimised differently and ran last-bit apart (a ball-defect window
# then lost a pass 40 ms on). Without them each operation is IEEE-rounded as written, so every copy, every
# SIMD width and FMA or not give the same bits (README, "Reproducibility").
JIT = dict(error_model="numpy", cache=True, nogil=True)

# Parameter rows of P[row, lane] (SI). Masses are stored inverted: the right-hand side multiplies.
IM_IN, K_S, C_S, IM_R, K_R, C_R, IM_B, C_ROL = 0, 1, 2, 3, 4, 5, 6, 7
K_IN, K_OUT, R_B, R_I, R_O, RHO_NOM, LOAD_Y, GRAV, OMEGA = 8, 9, 10, 11, 12, 13, 14, 15, 16
DEPTH, RIP_S, RIP_C, LOAD_X, SPD_INV_DT = 17, 18, 19, 20, 21
N_PAR = 22
# Rows BALL_DR .. BALL_DR + nb of P (after the rows above): ball j's radius minus r_b [m], the scatter of ball
# diameters within a grade (zero: equal balls). A bigger ball is compressed more by both races at once.
BALL_DR = N_PAR
N_EXTRA = 4  # state rows after the velocities: cage phasor, tau, Phi

# Defect entries GE[entry, field, lane]. A ball defect is two entries, one per race it strikes.
KIND_NONE, KIND_OUTER, KIND_INNER, KIND_BALL_OUT, KIND_BALL_IN = 0, 1, 2, 3, 4
# GE_SLOT0 and GE_NSLOT: the entry's slots (see spallsim.gen.integrate.update_slots).
# GE_E0C .. GE_E1S: directions of the first and last vertex in the body frame (for the fixed outer
# race: in space), for a quick test of whether a contact direction lies inside the span.
GE_KIND, GE_BALL, GE_C0, GE_S0, GE_PHI0, GE_RATE, GE_SIGN, GE_NV, GE_K, GE_RQ, GE_DEFECT, GE_SLOT0, GE_NSLOT = range(13)
# GE_REL: the fastest angular speed [rad/s] of a contact direction over the defect (bounds a step's motion).
GE_E0C, GE_E0S, GE_E1C, GE_E1S, GE_REL = 13, 14, 15, 16, 17
N_GE = 18
# Vertices GV[entry, vertex, field, lane]: direction (cos, sin) and radius in the body frame, the
# vertex's role, and whether the face to the next vertex is an arc, and that face's role.
V_C, V_S, V_R, V_ROLE, F_ARC, F_ROLE = range(6)
N_GV = 6
ROLE_ENTRY, ROLE_BOTTOM, ROLE_EXIT = 0, 1, 2

# Contact diagnostics per slot, diag[slot, row, lane]: the two cross products whose signs say whether
# the contact direction is inside the defect's span; the largest signed deflection [m] among the
# entry-side, bottom and exit-side features and among all contacts of the ball; the Hertz force sums
# [N] of the three roles.
X_EN, X_EX, D_EN, D_BOT, D_EX, D_ANY, Q_EN, Q_BOT, Q_EX = range(9)
N_DIAG = 9
OUTSIDE = -1.0  # deflection reported for a contact that cannot exist (outside the defect)

# Work rows W[row, ball, lane] of the defect pass, per ball under a defect: raceway contacts kept (1) or
# replaced by the defect's (0), the defects' radial force on the ball [N], whether it touches a defect;
# W[W_OM, 0 / 1, lane] hold the cage speed [rad/s] and Phi'.
W_MIN, W_MOUT, W_FR, W_TOUCH, W_OM = 0, 1, 2, 3, 4
N_W = 5


def n_states(n_balls: int) -> int:
    """Number of state rows, 2 (3 + N_b) + 4."""
    return 2 * (3 + n_balls) + N_EXTRA


def n_params(n_balls: int) -> int:
    """Number of parameter rows: N_PAR, then one radius deviation per ball."""
    return N_PAR + n_balls


@nb.njit(inline="always")
def hertz(k, d):
    """Hertz force K [d]_+^1.5 [N] for a deflection d [m] (compression positive)."""
    dp = max(d, 0.0)
    return k * dp * np.sqrt(dp)


@nb.njit(inline="always")
def ball_geometry(c0, s0, ca, sa, rho, xi, yi, r_inner, r_ball):
    """A ball at angle (ca, sa) ahead of the cage phasor (c0, s0), its centre at radius rho [m]: its
    direction (c, s), offset (dx, dy) and inverse distance from the inner-race centre (xi, yi), and
    the inner-raceway deflection (eqs. 1, 6). Scalars only (see :func:`body_frame`)."""
    c = c0 * ca - s0 * sa
    s = s0 * ca + c0 * sa
    dx = rho * c - xi
    dy = rho * s - yi
    d2 = dx * dx + dy * dy
    inv_dist = 1.0 / np.sqrt(d2)
    return c, s, dx, dy, inv_dist, r_inner + r_ball - d2 * inv_dist


@nb.njit(inline="always")
def ball_contact(Y, P, CA, SA, j, l):
    """Ball j of lane l: direction (c, s), centre radius rho, the rest of :func:`ball_geometry`, and the
    outer-raceway deflection u_j + (r_b,j - r_b) [m]."""
    ic = Y.shape[0] - N_EXTRA
    rho = P[RHO_NOM, l] + Y[3 + j, l]
    dr = P[BALL_DR + j, l]
    c, s, dx, dy, inv_dist, d_in = ball_geometry(Y[ic, l], Y[ic + 1, l], CA[j, l], SA[j, l], rho, Y[0, l], Y[1, l],
                                                 P[R_I, l], P[R_B, l] + dr)
    return c, s, rho, dx, dy, inv_dist, d_in, Y[3 + j, l] + dr


@nb.njit(inline="always")
def body_frame(kind, c0, s0, phi0, rate, phase, c, s):
    """Rotation (cos, sin) of a defect's body frame: fixed (outer race: (c0, s0)), turned by
    phi0 + rate Phi (inner race, with the shaft), or that about the ball's own direction (c, s) (a
    ball, with its spin).

    Scalars only, as every helper of the defect pass: numba keeps reference counts on the array
    arguments of inlined functions, and inside the pass's loops those atomic updates cost more than
    the geometry (measured: half the run time).
    """
    if kind == KIND_OUTER:
        return c0, s0
    ang = phi0 + rate * phase
    ca = math.cos(ang)
    sa = math.sin(ang)
    if kind == KIND_INNER:
        return ca, sa
    return c * ca - s * sa, s * ca + c * sa


@nb.njit(inline="always")
def _vertex(bc, bs, r, ox, oy, cr, sr):
    """A vertex at direction (bc, bs) and radius r in a body frame turned by (cr, sr) about (ox, oy):
    its position in space and its direction from the body centre."""
    vc = cr * bc - sr * bs
    vs = sr * bc + cr * bs
    return ox + r * vc, oy + r * vs, vc, vs


@nb.njit(**JIT)
def defect_pass(Y, P, CA, SA, GE, GV, slot, dY, diag, W):
    """Contacts of every active slot's ball with its defect entry (see
    :func:`spallsim.gen.integrate.update_slots`), as corrections to what the ball loop gave the ball and
    the inner race (raceway contacts only), and diagnostics into diag.

    Corrections, so that the vectorised ball loop stays free of defect work; a function of its own,
    called once per right-hand side (inlined into it, its scalar code slowed the ball loop down 2x),
    and written out in one body (see :func:`body_frame`).
    """
    nv = (Y.shape[0] - N_EXTRA) // 2
    ic = 2 * nv
    for k in range(slot.shape[0]):
        for l in range(LANES):
            if slot[k, 2, l]:
                j = slot[k, 0, l]
                W[W_MIN, j, l] = 1.0
                W[W_MOUT, j, l] = 1.0
                W[W_FR, j, l] = 0.0
                W[W_TOUCH, j, l] = 0.0
    for k in range(slot.shape[0]):
        for l in range(LANES):
            if not slot[k, 2, l]:
                continue
            j = slot[k, 0, l]
            e = slot[k, 1, l]
            kind = GE[e, GE_KIND, l]
            sign = GE[e, GE_SIGN, l]
            rho = P[RHO_NOM, l] + Y[3 + j, l]
            dr = P[BALL_DR + j, l]
            xi = Y[0, l]
            yi = Y[1, l]
            c, s, dx, dy, inv_dist, d_in = ball_geometry(Y[ic, l], Y[ic + 1, l], CA[j, l], SA[j, l], rho, xi, yi,
                                                         P[R_I, l], P[R_B, l] + dr)
            bx = rho * c
            by = rho * s
            cr, sr = body_frame(kind, GE[e, GE_C0, l], GE[e, GE_S0, l], GE[e, GE_PHI0, l], GE[e, GE_RATE, l],
                                Y[ic + 3, l], c, s)
            type_b = kind == KIND_BALL_OUT  # the partner is concave (outer race): contacts at distance maxima
            if kind == KIND_OUTER:
                ox, oy, qx, qy, ux, uy = 0.0, 0.0, bx, by, c, s
            elif kind == KIND_INNER:
                ox, oy, qx, qy, ux, uy = xi, yi, bx, by, dx * inv_dist, dy * inv_dist
            elif kind == KIND_BALL_OUT:
                ox, oy, qx, qy, ux, uy = bx, by, 0.0, 0.0, c, s
            else:
                ox, oy, qx, qy, ux, uy = bx, by, xi, yi, -dx * inv_dist, -dy * inv_dist
            n_v = int(GE[e, GE_NV, l])
            px, py, pc, ps = _vertex(GV[e, 0, V_C, l], GV[e, 0, V_S, l], GV[e, 0, V_R, l], ox, oy, cr, sr)
            last = n_v - 1
            _, _, lc, ls = _vertex(GV[e, last, V_C, l], GV[e, last, V_S, l], GV[e, last, V_R, l], ox, oy, cr, sr)
            x_en = sign * (pc * uy - ps * ux)
            x_ex = sign * (ux * ls - uy * lc)
            diag[k, X_EN, l] = x_en
            diag[k, X_EX, l] = x_ex
            if not ((x_en > 0.0) & (x_ex > 0.0)):
                for r in range(D_EN, N_DIAG):
                    diag[k, r, l] = OUTSIDE if r < Q_EN else 0.0
                continue
            if (kind == KIND_OUTER) | (kind == KIND_BALL_OUT):
                W[W_MOUT, j, l] = 0.0
                d_any = d_in  # the raceway contact this defect leaves in place
            else:
                W[W_MIN, j, l] = 0.0
                d_any = Y[3 + j, l] + dr  # the outer raceway's
            rq = GE[e, GE_RQ, l]
            if kind <= KIND_INNER:  # the partner is this ball, of its own size (a ball defect's is a race)
                rq += dr
            kh = GE[e, GE_K, l]
            best0, best1, best2 = OUTSIDE, OUTSIDE, OUTSIDE
            q0, q1, q2 = 0.0, 0.0, 0.0
            fr = 0.0
            fix = 0.0
            fiy = 0.0
            end_prev = True  # the raceway before the first vertex clamps to it: the direction is inside the span
            nx, ny, nc, ns = px, py, pc, ps
            for v in range(n_v):
                # face v -> v + 1: does its distance extremum clamp to its start or end, or lie inside it?
                cx = 0.0
                cy = 0.0
                inner_face = False
                at_start = True  # past the last vertex: the raceway after it clamps to its start
                at_end = False
                if v < last:
                    nx, ny, nc, ns = _vertex(GV[e, v + 1, V_C, l], GV[e, v + 1, V_S, l], GV[e, v + 1, V_R, l],
                                             ox, oy, cr, sr)
                    if GV[e, v, F_ARC, l] > 0.0:
                        after_start = sign * (pc * uy - ps * ux) > 0.0
                        before_end = sign * (ux * ns - uy * nc) > 0.0
                        at_start = not after_start
                        at_end = not before_end
                        inner_face = after_start & before_end
                        cx = ox + GV[e, v, V_R, l] * ux
                        cy = oy + GV[e, v, V_R, l] * uy
                    else:
                        ex = nx - px
                        ey = ny - py
                        if type_b:
                            at_start = (px - qx) ** 2 + (py - qy) ** 2 >= (nx - qx) ** 2 + (ny - qy) ** 2
                            at_end = not at_start
                        else:
                            t = ((qx - px) * ex + (qy - py) * ey) / (ex * ex + ey * ey)
                            at_start = t <= 0.0
                            at_end = t >= 1.0
                            inner_face = (t > 0.0) & (t < 1.0)
                            cx = px + t * ex
                            cy = py + t * ey
                for part in range(2):  # the vertex v, then the face's interior
                    if part == 0:
                        if not (end_prev & at_start):
                            continue
                        wx = qx - px
                        wy = qy - py
                        role = GV[e, v, V_ROLE, l]
                    else:
                        if not inner_face:
                            continue
                        wx = qx - cx
                        wy = qy - cy
                        role = GV[e, v, F_ROLE, l]
                    dist = np.sqrt(wx * wx + wy * wy)
                    pen = dist - rq if type_b else rq - dist
                    if role == ROLE_ENTRY:
                        best0 = max(best0, pen)
                    elif role == ROLE_BOTTOM:
                        best1 = max(best1, pen)
                    else:
                        best2 = max(best2, pen)
                    if pen > 0.0:
                        q = kh * pen * np.sqrt(pen)
                        if role == ROLE_ENTRY:
                            q0 += q
                        elif role == ROLE_BOTTOM:
                            q1 += q
                        else:
                            q2 += q
                        # (wx, wy) / dist points from the contact to the partner's centre: the force on
                        # the query body (ball on a race defect, inner race on a ball defect's inner
                        # contact) and, for a concave partner, the force on the ball
                        fx = q * wx / dist
                        fy = q * wy / dist
                        if kind == KIND_BALL_IN:
                            fx = -fx
                            fy = -fy
                        fr += fx * c + fy * s
                        if (kind == KIND_INNER) | (kind == KIND_BALL_IN):
                            fix -= fx
                            fiy -= fy
                end_prev = at_end
                px, py, pc, ps = nx, ny, nc, ns
            W[W_FR, j, l] += fr
            if (q0 > 0.0) | (q1 > 0.0) | (q2 > 0.0):
                W[W_TOUCH, j, l] = 1.0
            dY[nv, l] += fix
            dY[nv + 1, l] += fiy
            diag[k, D_EN, l] = best0
            diag[k, D_BOT, l] = best1
            diag[k, D_EX, l] = best2
            diag[k, D_ANY, l] = max(max(best0, best1), max(best2, d_any))
            diag[k, Q_EN, l] = q0
            diag[k, Q_BOT, l] = q1
            diag[k, Q_EX, l] = q2
    # The ball loop gave every ball its raceway contacts: take back those a defect replaced, add the
    # defects' forces, and damp while the ball touches anything (once per ball: applying resets its rows).
    for k in range(slot.shape[0]):
        for l in range(LANES):
            j = slot[k, 0, l]
            if not slot[k, 2, l]:
                continue
            m_in = W[W_MIN, j, l]
            m_out = W[W_MOUT, j, l]
            if (m_in == 1.0) & (m_out == 1.0) & (W[W_FR, j, l] == 0.0) & (W[W_TOUCH, j, l] == 0.0):
                continue  # no defect under this ball: the ball loop was right
            dr = P[BALL_DR + j, l]
            c, s, dx, dy, inv_dist, d_in = ball_geometry(Y[ic, l], Y[ic + 1, l], CA[j, l], SA[j, l],
                                                         P[RHO_NOM, l] + Y[3 + j, l], Y[0, l], Y[1, l],
                                                         P[R_I, l], P[R_B, l] + dr)
            d_out = Y[3 + j, l] + dr
            q_in = hertz(P[K_IN, l], d_in) * inv_dist * (1.0 - m_in)
            dY[nv, l] += q_in * dx
            dY[nv + 1, l] += q_in * dy
            loop_touch = 1.0 if (d_in > 0.0) | (d_out > 0.0) else 0.0
            touch = 1.0 if (d_in * m_in > 0.0) | (d_out * m_out > 0.0) | (W[W_TOUCH, j, l] > 0.0) else 0.0
            dY[nv + 3 + j, l] += P[IM_B, l] * (
                -q_in * (dx * c + dy * s) + hertz(P[K_OUT, l], d_out) * (1.0 - m_out) + W[W_FR, j, l]
                + (loop_touch - touch) * P[C_ROL, l] * Y[nv + 3 + j, l])
            W[W_MIN, j, l] = 1.0  # done: another slot of the same ball finds the defaults
            W[W_MOUT, j, l] = 1.0
            W[W_FR, j, l] = 0.0
            W[W_TOUCH, j, l] = 0.0


@nb.njit(**JIT)
def rhs(Y, P, CA, SA, SPD, GE, GV, slot, dY, diag, W):
    """Time derivative dY of the state Y of a group of bearings (docs/model.md, "Equations of motion").

    Parameters
    ----------
    Y : ndarray, shape (n_states, LANES)
        States of LANES bearings (see module docstring).
    P : ndarray, shape (N_PAR + nb, L)
        Parameters, rows as the module constants, then each ball's radius deviation (BALL_DR).
    CA, SA : ndarray, shape (nb, L)
        cos and sin of each ball's angle ahead of the cage reference, 2 pi j / N_b plus any offset.
    SPD : ndarray, shape (n_knots >= 2, L)
        Speed profile omega / omega_nominal on a uniform time grid from tau = 0, spacing
        1 / P[SPD_INV_DT] (constant beyond its ends).
    GE, GV : ndarray
        Defect entries and their vertices (module docstring).
    slot : ndarray of int64, shape (n_slot, 3, L)
        (ball, entry, active): the pairs that may touch a defect during this step are active.
    dY : ndarray, shape (n_states, L)
        Output: derivative.
    diag : ndarray, shape (n_slot, N_DIAG, L)
        Output: contact diagnostics of the active slots (for event detection and traces).
    W : ndarray, shape (N_W, nb, L)
        Work space of the defect pass.

    Notes
    -----
    Inner race (eqs. 8, 9 corrected), resonator (eq. 10), ball j (eq. 16 corrected)::

        m_in x''  = sum_j F_in,j,x - c_s x' - k_s x + W_x
        m_in y''  = sum_j F_in,j,y - c_s y' - k_s y - m_in g + W_y + k_r z + c_r z'
        m_r  y_r'' = -k_r z - c_r z'
        m_b rho'' = m_b rho omega_c^2 - m_b g sin(phi) + R_in - R_out - [c_rol]_* rho'

    The inner contact uses the exact distance X_j (eq. 1), the outer raceway the radial deflection;
    where a defect lies under a contact, the defect's contacts (module docstring) replace it. The
    damping [c_rol]_* acts while the ball touches anything.
    """
    nv = (Y.shape[0] - N_EXTRA) // 2
    nball = nv - 3
    ic = 2 * nv
    last_knot = SPD.shape[0] - 2
    for l in range(LANES):
        # Phi' = omega(tau) / omega_nominal (1 + a sin(theta + phi)): the speed profile, interpolated in its
        # uniform table, times the ripple locked to the cage angle theta (RIP_S = a cos(phi) and
        # RIP_C = a sin(phi) multiply the cage phasor, so the ripple needs no state of its own)
        x = max(Y[ic + 2, l], 0.0) * P[SPD_INV_DT, l]
        i = min(int(x), last_knot)
        f = SPD[i, l] + (SPD[i + 1, l] - SPD[i, l]) * min(x - i, 1.0)
        f *= 1.0 + P[RIP_S, l] * Y[ic + 1, l] + P[RIP_C, l] * Y[ic, l]
        W[W_OM, 0, l] = P[OMEGA, l] * f
        W[W_OM, 1, l] = f
        # ball forces on the inner race accumulate straight into its acceleration rows; fewer memory
        # streams in the loop let LLVM prove it safe to vectorise over lanes
        dY[nv, l] = 0.0
        dY[nv + 1, l] = 0.0
    for j in range(nball):
        for l in range(LANES):
            c, s, rho, dx, dy, inv_dist, d_in, d_out = ball_contact(Y, P, CA, SA, j, l)
            q_in = hertz(P[K_IN, l], d_in) * inv_dist
            dY[nv, l] -= q_in * dx
            dY[nv + 1, l] -= q_in * dy
            touch = 1.0 if (d_in > 0.0) | (d_out > 0.0) else 0.0
            om = W[W_OM, 0, l]
            ud = Y[nv + 3 + j, l]
            dY[3 + j, l] = ud
            dY[nv + 3 + j, l] = (rho * om * om - P[GRAV, l] * s + P[IM_B, l] * (
                q_in * (dx * c + dy * s) - hertz(P[K_OUT, l], d_out) - touch * P[C_ROL, l] * ud))
    active = 0
    for k in range(slot.shape[0]):
        for l in range(LANES):
            active += slot[k, 2, l]
    if active:  # the call itself costs ~20 % of a right-hand side (reference counts of its arrays)
        defect_pass(Y, P, CA, SA, GE, GV, slot, dY, diag, W)
    for l in range(LANES):
        x = Y[0, l]
        y = Y[1, l]
        z = Y[2, l]
        vx = Y[nv, l]
        vy = Y[nv + 1, l]
        vz = Y[nv + 2, l]
        f_res = P[K_R, l] * z + P[C_R, l] * vz
        ax = (dY[nv, l] - P[C_S, l] * vx - P[K_S, l] * x - P[LOAD_X, l]) * P[IM_IN, l]
        ay = (dY[nv + 1, l] - P[C_S, l] * vy - P[K_S, l] * y - P[LOAD_Y, l] + f_res) * P[IM_IN, l] - P[GRAV, l]
        dY[0, l] = vx
        dY[1, l] = vy
        dY[2, l] = vz
        dY[nv, l] = ax
        dY[nv + 1, l] = ay
        dY[nv + 2, l] = -f_res * P[IM_R, l] - ay
        om = W[W_OM, 0, l]
        dY[ic, l] = -om * Y[ic + 1, l]
        dY[ic + 1, l] = om * Y[ic, l]
        dY[ic + 2, l] = 1.0
        dY[ic + 3, l] = W[W_OM, 1, l]


@nb.njit(**JIT)
def ball_deflections(Y, P, CA, SA, d_in, d_out):
    """Signed inner- and outer-raceway deflections [m] of every ball, d_in[j, l] and d_out[j, l]."""
    for j in range(d_in.shape[0]):
        for l in range(Y.shape[1]):
            d_in[j, l], d_out[j, l] = ball_contact(Y, P, CA, SA, j, l)[6:]
