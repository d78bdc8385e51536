"""Equations of motion of the bearing model (MODEL.md, corrected paper eqs. 1, 4-10, 16).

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
====================  ==============================================================
"""

from __future__ import annotations

import numba as nb
import numpy as np

FASTMATH = True
#: Bearings integrated side by side. The lane loops run over this compile-time constant, so LLVM
#: knows the trip count and vectorises each loop whole (measured 1.5x over a run-time count).
LANES = 8
# numpy error model: no branchy zero-division checks; nogil: corpus workers run kernels in threads
JIT = dict(fastmath=True, error_model="numpy", cache=True, nogil=True)

# Parameter rows of P[row, lane] (SI). Masses are stored inverted: the right-hand side multiplies.
IM_IN, K_S, C_S, IM_R, K_R, C_R, IM_B, C_ROL = 0, 1, 2, 3, 4, 5, 6, 7
K_IN, K_OUT, K_EDGE, R_B, R_I, R_O, RHO_NOM, LOAD, GRAV, OMEGA = 8, 9, 10, 11, 12, 13, 14, 15, 16, 17
DEPTH, EN_C, EN_S, EX_C, EX_S, RIP_S, RIP_C = 18, 19, 20, 21, 22, 23, 24
N_PAR = 25

# Contact diagnostics per defect-slot ball, diag[slot, row, lane]: signed deflections [m] (inner race,
# surface under the centre: raceway or defect bottom, entry corner, exit corner), OUTSIDE for a ball
# outside the span, and the two cross products whose signs say whether its centre is inside.
D_IN, D_SURF, D_EN, D_EX, X_EN, X_EX = 0, 1, 2, 3, 4, 5
N_DIAG = 6
OUTSIDE = -1.0  # deflection reported for a contact that cannot exist (ball outside the defect)


def n_states(n_balls: int) -> int:
    """Number of state rows, 2 (3 + N_b) + 2."""
    return 2 * (3 + n_balls) + 2


@nb.njit(inline="always", fastmath=FASTMATH)
def hertz(k, d):
    """Hertz force K [d]_+^1.5 [N] for a deflection d [m] (compression positive)."""
    dp = max(d, 0.0)
    return k * dp * np.sqrt(dp)


@nb.njit(inline="always", fastmath=FASTMATH)
def cage_speed(Y, P, l):
    """Cage angular speed [rad/s]: omega_c (1 + a sin(theta + phi)), a speed ripple locked to the cage angle.

    RIP_S = a cos(phi) and RIP_C = a sin(phi) multiply the cage phasor (cos theta, sin theta), so the
    ripple needs no state of its own and the ball angles integrate the actual speed.
    """
    ic = Y.shape[0] - 2
    return P[OMEGA, l] * (1.0 + P[RIP_S, l] * Y[ic + 1, l] + P[RIP_C, l] * Y[ic, l])


@nb.njit(inline="always", fastmath=FASTMATH)
def ball_contact(Y, P, CA, SA, j, l):
    """Ball j of lane l: direction (c, s), centre radius rho, offset (dx, dy) and inverse distance
    from the inner-race centre, inner deflection (eq. 1, 6), surface deflection, and whether its
    centre is inside the defect."""
    ic = Y.shape[0] - 2
    c0 = Y[ic, l]
    s0 = Y[ic + 1, l]
    c = c0 * CA[j, l] - s0 * SA[j, l]
    s = s0 * CA[j, l] + c0 * SA[j, l]
    rho = P[RHO_NOM, l] + Y[3 + j, l]
    dx = rho * c - Y[0, l]
    dy = rho * s - Y[1, l]
    d2 = dx * dx + dy * dy
    inv_dist = 1.0 / np.sqrt(d2)
    dist = d2 * inv_dist
    d_in = P[R_I, l] + P[R_B, l] - dist
    inside = (P[EN_C, l] * s - P[EN_S, l] * c > 0.0) & (c * P[EX_S, l] - s * P[EX_C, l] > 0.0)
    d_out = Y[3 + j, l] - P[DEPTH, l] if inside else Y[3 + j, l]
    return c, s, rho, dx, dy, inv_dist, d_in, d_out, inside


@nb.njit(**JIT)
def rhs(Y, P, CA, SA, slot, dY, diag):
    """Time derivative dY of the state Y of a group of bearings (MODEL.md, corrected eqs.).

    Parameters
    ----------
    Y : ndarray, shape (n_states, LANES)
        States of LANES bearings (see module docstring).
    P : ndarray, shape (N_PAR, L)
        Parameters, rows as the module constants.
    CA, SA : ndarray, shape (nb, L)
        cos and sin of each ball's angle ahead of the cage reference, 2 pi j / N_b plus any offset.
    slot : ndarray of int64, shape (n_slot, L)
        Balls that may lie inside the defect's span during this step; only they get edge contacts.
    dY : ndarray, shape (n_states, L)
        Output: derivative.
    diag : ndarray, shape (n_slot, N_DIAG, L)
        Output: contact diagnostics of the slot balls (for event detection and traces).

    Notes
    -----
    Inner race (eqs. 8, 9 corrected), resonator (eq. 10), ball j (eq. 16 corrected)::

        m_in x''  = sum_j F_in,j,x - c_s x' - k_s x
        m_in y''  = sum_j F_in,j,y - c_s y' - k_s y - m_in g - W + k_r z + c_r z'
        m_r  y_r'' = -k_r z - c_r z'
        m_b rho'' = m_b rho omega_c^2 - m_b g sin(phi) + R_in - R_out - [c_rol]_* rho'

    The inner contact uses the exact distance X_j (eq. 1); the outer race contributes the surface
    contact under the ball centre (raceway, or the defect bottom at r_o + Delta when the centre is
    inside the span, eq. 4) and, for a centre inside the span, the two rim corners as exact
    disc-against-point contacts (replacing eqs. 5 and 7).
    """
    nv = (Y.shape[0] - 2) // 2
    nball = nv - 3
    ic = 2 * nv
    # Ball forces on the inner race accumulate straight into its acceleration rows; fewer memory
    # streams in the loop let LLVM prove it safe to vectorise over lanes.
    for l in range(LANES):
        dY[nv, l] = 0.0
        dY[nv + 1, l] = 0.0
    for j in range(nball):
        for l in range(LANES):
            c, s, rho, dx, dy, inv_dist, d_in, d_out, inside = ball_contact(Y, P, CA, SA, j, l)
            q_in = hertz(P[K_IN, l], d_in) * inv_dist
            dY[nv, l] -= q_in * dx
            dY[nv + 1, l] -= q_in * dy
            touch = 1.0 if (d_in > 0.0) | (d_out > 0.0) else 0.0
            om = cage_speed(Y, P, l)
            ud = Y[nv + 3 + j, l]
            dY[3 + j, l] = ud
            dY[nv + 3 + j, l] = (rho * om * om - P[GRAV, l] * s + P[IM_B, l] * (
                q_in * (dx * c + dy * s) - hertz(P[K_OUT, l], d_out) - touch * P[C_ROL, l] * ud))
    for k in range(slot.shape[0]):
        for l in range(LANES):
            j = slot[k, l]
            c0 = Y[ic, l]
            s0 = Y[ic + 1, l]
            c = c0 * CA[j, l] - s0 * SA[j, l]
            s = s0 * CA[j, l] + c0 * SA[j, l]
            x_en = P[EN_C, l] * s - P[EN_S, l] * c
            x_ex = c * P[EX_S, l] - s * P[EX_C, l]
            diag[k, X_EN, l] = x_en
            diag[k, X_EX, l] = x_ex
            if not ((x_en > 0.0) & (x_ex > 0.0)):
                # outside the span no edge touches, and no pass contact is defined; most slot balls
                # are outside most of the time, so this is worth a branch in a scalar loop
                diag[k, D_IN, l] = OUTSIDE
                diag[k, D_SURF, l] = OUTSIDE
                diag[k, D_EN, l] = OUTSIDE
                diag[k, D_EX, l] = OUTSIDE
                continue
            c, s, rho, dx, dy, inv_dist, d_in, d_out, inside = ball_contact(Y, P, CA, SA, j, l)
            ro = P[R_O, l]
            # |b - C|^2 = rho^2 + r_o^2 - 2 rho r_o cos(angle between ball and corner)
            cos_en = c * P[EN_C, l] + s * P[EN_S, l]
            cos_ex = c * P[EX_C, l] + s * P[EX_S, l]
            g2_en = rho * rho + ro * ro - 2.0 * rho * ro * cos_en
            g2_ex = rho * rho + ro * ro - 2.0 * rho * ro * cos_ex
            ig_en = 1.0 / np.sqrt(g2_en)
            ig_ex = 1.0 / np.sqrt(g2_ex)
            d_en = P[R_B, l] - g2_en * ig_en
            d_ex = P[R_B, l] - g2_ex * ig_ex
            # inward radial part of the corner force Q (b - C)/|b - C|
            r_out = (hertz(P[K_EDGE, l], d_en) * (ro * cos_en - rho) * ig_en
                     + hertz(P[K_EDGE, l], d_ex) * (ro * cos_ex - rho) * ig_ex)
            edge_only = ((d_en > 0.0) | (d_ex > 0.0)) & (d_in <= 0.0) & (d_out <= 0.0)
            extra_damp = 1.0 if edge_only else 0.0
            dY[nv + 3 + j, l] -= (r_out + extra_damp * P[C_ROL, l] * Y[nv + 3 + j, l]) * P[IM_B, l]
            diag[k, D_IN, l] = d_in
            diag[k, D_SURF, l] = d_out
            diag[k, D_EN, l] = d_en
            diag[k, D_EX, l] = d_ex
    for l in range(LANES):
        x = Y[0, l]
        y = Y[1, l]
        z = Y[2, l]
        vx = Y[nv, l]
        vy = Y[nv + 1, l]
        vz = Y[nv + 2, l]
        f_res = P[K_R, l] * z + P[C_R, l] * vz
        ax = (dY[nv, l] - P[C_S, l] * vx - P[K_S, l] * x) * P[IM_IN, l]
        ay = (dY[nv + 1, l] - P[C_S, l] * vy - P[K_S, l] * y - P[LOAD, l] + f_res) * P[IM_IN, l] - P[GRAV, l]
        dY[0, l] = vx
        dY[1, l] = vy
        dY[2, l] = vz
        dY[nv, l] = ax
        dY[nv + 1, l] = ay
        dY[nv + 2, l] = -f_res * P[IM_R, l] - ay
        om = cage_speed(Y, P, l)
        dY[ic, l] = -om * Y[ic + 1, l]
        dY[ic + 1, l] = om * Y[ic, l]


@nb.njit(**JIT)
def ball_deflections(Y, P, CA, SA, d_in, d_out):
    """Signed inner and surface deflections [m] of every ball, d_in[j, l] and d_out[j, l]."""
    for j in range(d_in.shape[0]):
        for l in range(Y.shape[1]):
            d_in[j, l], d_out[j, l] = ball_contact(Y, P, CA, SA, j, l)[6:8]
