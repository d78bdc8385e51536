"""Adaptive embedded Runge-Kutta integration of many bearings at once, with dense output and events.

Why this design: the contacts make the system stiff (the balls' radial contact modes at 50-90 kHz),
but they change fast only while a ball passes the defect. A fixed step must be small everywhere; an
embedded pair takes small steps only around entry, impacts and exit, and stability-limited larger
ones between. Each lane of a group keeps its *own* time and step size, so one lane's impact does
not slow the others, while the arithmetic of all lanes still runs side by side in SIMD registers.
Samples on a uniform fine grid come from the pair's continuous extension (Hairer, Norsett & Wanner,
"Solving ODEs I", sec. II.6), never from the internal steps. Two pairs share the driver
(``METHODS``): Dormand-Prince 5(4) and classical RK4 with its FSAL 3rd-order companion.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from spallsim.gen.equations import (
    C_R,
    D_ANY,
    D_BOT,
    D_EX,
    GE_BALL,
    GE_E0C,
    GE_E0S,
    GE_E1C,
    GE_E1S,
    GE_KIND,
    GE_NSLOT,
    GE_PHI0,
    GE_RATE,
    GE_REL,
    GE_SIGN,
    GE_SLOT0,
    IM_R,
    JIT,
    K_R,
    KIND_BALL_IN,
    KIND_BALL_OUT,
    KIND_NONE,
    KIND_OUTER,
    LANES,
    N_DIAG,
    N_EXTRA,
    N_W,
    OUTSIDE,
    X_EN,
    X_EX,
    body_frame,
    rhs,
)

# An embedded explicit pair, as arrays the driver reads: TAB row s (s < n_inner) gives stage s + 2
# from K[0..5], row n_inner the propagated solution; ERR weights K[0..6] (K[6] = f(new solution),
# reused as the next K[0]) for the error estimate; DD the continuous extension (zeros: the cubic
# Hermite interpolant); n_inner the stages between; q_exp the controller's exponent,
# 1 / (order of the estimate + 1).
#
# Dormand-Prince 5(4) (Hairer, Norsett & Wanner, DOPRI5), 6 evaluations per step, 4th-order dense output.
DP5_TAB = np.array([
    [1 / 5, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
DP5_ERR = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
DP5_DD = np.array([-12715105075 / 11282082432, 0, 87487479700 / 32700410799, -10690763975 / 1880347072,
                   701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423])
# Classical RK4 with the FSAL 3rd-order companion b = (1/6, 1/3, 1/3, 0, 1/6) (error h (k4 - k5) / 6),
# 4 evaluations per step. Its stability interval on the imaginary axis reaches 2.83 (DOPRI5's,
# lightly damped, about 1.9), which is what bounds the step between impacts: the balls' radial
# contact modes at 50-90 kHz.
RK4_TAB = np.array([
    [1 / 2, 0, 0, 0, 0, 0],
    [0, 1 / 2, 0, 0, 0, 0],
    [0, 0, 1, 0, 0, 0],
    [1 / 6, 1 / 3, 1 / 3, 1 / 6, 0, 0],
    [0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0],
])
RK4_ERR = np.array([0, 0, 0, 1 / 6, 0, 0, -1 / 6])
METHODS = {"dp5": (DP5_TAB, DP5_ERR, DP5_DD, 5, 0.2), "rk4": (RK4_TAB, RK4_ERR, np.zeros(7), 3, 0.25)}

# Event record columns.
EV_BALL, EV_ENTRY, EV_LIFTOFF, EV_BOTTOM, EV_EXIT_IMPACT, EV_EXIT, EV_ENTRY_INDEX = 0, 1, 2, 3, 4, 5, 6
N_EV = 7
# Per-lane statistics.
ST_ACCEPTED, ST_REJECTED, ST_FAILED, ST_FAIL_T = 0, 1, 2, 3
N_STAT = 4

LOG_1E_4 = math.log(1e-4)  # the PI controller's memory of the last error, floored
SLOT_MARGIN_RAD = 0.02  # a ball this close before the entry edge already holds a slot
ACTIVE_PAD_RAD = 2e-3  # a slot this close to its span (beyond the step's motion) is evaluated


@nb.njit(inline="always")
def _turned(kind, phi0, rate, phase, c, s, e0c, e0s):
    """A direction (e0c, e0s) of a defect's body frame in space (see :func:`body_frame`)."""
    if kind == KIND_OUTER:  # stored in space already
        return e0c, e0s
    cr, sr = body_frame(kind, 1.0, 0.0, phi0, rate, phase, c, s)
    return cr * e0c - sr * e0s, sr * e0c + cr * e0s


@nb.njit(**JIT)
def update_slots(Y, CA, SA, GE, slot, search, h):
    """(ball, entry, active) triples of the balls that may touch a defect during the next step.

    A ball defect's entry holds its ball. A race defect's entry holds consecutive balls, from the one
    whose direction entered its span most recently or comes within SLOT_MARGIN_RAD of entering, on
    in the direction of travel over the defect: with ``search`` that ball is found among all, else
    the slots move on by one ball when the next comes within the margin (consecutive steps).
    A slot is active while its contact direction lies within ACTIVE_PAD_RAD plus 1.5 times its motion
    during the coming step (of length ``h`` per lane) of the span: an inactive slot cannot touch its
    defect during the step, and an active one is evaluated at least one step before it enters. The
    ball's cage direction stands in for the contact direction (they differ by the inner race's offset
    over its radius, ~1e-4 rad, inside the pad). Unused slots get entry -1.

    One body without calls: numba's reference counts on the array arguments of called functions
    cost more than the work (see :func:`spallsim.gen.equations.body_frame`).
    """
    nball = CA.shape[0]
    ic = Y.shape[0] - N_EXTRA
    sin_margin = math.sin(SLOT_MARGIN_RAD)
    for l in range(Y.shape[1]):
        if search:
            for k in range(slot.shape[0]):
                slot[k, 0, l] = 0
                slot[k, 1, l] = -1
                slot[k, 2, l] = 0
        for e in range(GE.shape[0]):
            kind = GE[e, GE_KIND, l]
            if kind == KIND_NONE:
                continue
            sign = GE[e, GE_SIGN, l]
            phi0, rate, phase = GE[e, GE_PHI0, l], GE[e, GE_RATE, l], Y[ic + 3, l]
            a = int(GE[e, GE_SLOT0, l])
            first = slot[a, 0, l]
            if kind >= KIND_BALL_OUT:
                first = int(GE[e, GE_BALL, l])
            elif search:
                ec, es = _turned(kind, phi0, rate, phase, 1.0, 0.0, GE[e, GE_E0C, l], GE[e, GE_E0S, l])
                best_rel = 1e9
                for j in range(nball):
                    c = Y[ic, l] * CA[j, l] - Y[ic + 1, l] * SA[j, l]
                    s = Y[ic + 1, l] * CA[j, l] + Y[ic, l] * SA[j, l]
                    rel = (sign * math.atan2(ec * s - es * c, ec * c + es * s) + SLOT_MARGIN_RAD) % (2.0 * math.pi)
                    if rel < best_rel:
                        best_rel = rel
                        first = j
            else:
                j = (first - int(sign)) % nball
                c = Y[ic, l] * CA[j, l] - Y[ic + 1, l] * SA[j, l]
                s = Y[ic + 1, l] * CA[j, l] + Y[ic, l] * SA[j, l]
                ec, es = _turned(kind, phi0, rate, phase, c, s, GE[e, GE_E0C, l], GE[e, GE_E0S, l])
                if (sign * (ec * s - es * c) > -sin_margin) & (ec * c + es * s > 0.0):
                    first = j
            band = ACTIVE_PAD_RAD + 1.5 * GE[e, GE_REL, l] * h[l]
            for k in range(int(GE[e, GE_NSLOT, l])):
                j = (first + int(sign) * k) % nball
                c = Y[ic, l] * CA[j, l] - Y[ic + 1, l] * SA[j, l]
                s = Y[ic + 1, l] * CA[j, l] + Y[ic, l] * SA[j, l]
                cr, sr = body_frame(kind, 1.0, 0.0, phi0, rate, phase, c, s)  # (1, 0) for the fixed outer race
                e0c, e0s = cr * GE[e, GE_E0C, l] - sr * GE[e, GE_E0S, l], sr * GE[e, GE_E0C, l] + cr * GE[e, GE_E0S, l]
                e1c, e1s = cr * GE[e, GE_E1C, l] - sr * GE[e, GE_E1S, l], sr * GE[e, GE_E1C, l] + cr * GE[e, GE_E1S, l]
                if kind == KIND_BALL_IN:  # the inner contact faces the other way
                    c = -c
                    s = -s
                slot[a + k, 0, l] = j
                slot[a + k, 1, l] = e
                slot[a + k, 2, l] = ((sign * (e0c * s - e0s * c) > -band) & (sign * (c * e1s - s * e1c) > -band)
                                     & (c * e0c + s * e0s > 0.0))


@nb.njit(**JIT)
def _stage(Y, K, tab, s, h, out):
    """out = Y + h sum_k tab[s, k] K[k]: the input of stage s + 2 (or the new solution).

    One pass over the terms, zeros included (measured faster than a pass per non-zero term),
    but only as many as the row can use: RK4's rows end after K[3].
    """
    a0, a1, a2, a3, a4, a5 = tab[s, 0], tab[s, 1], tab[s, 2], tab[s, 3], tab[s, 4], tab[s, 5]
    if a4 == 0.0 and a5 == 0.0:
        for r in range(Y.shape[0]):
            for l in range(LANES):
                out[r, l] = Y[r, l] + h[l] * (a0 * K[0, r, l] + a1 * K[1, r, l] + a2 * K[2, r, l] + a3 * K[3, r, l])
        return
    for r in range(Y.shape[0]):
        for l in range(LANES):
            out[r, l] = Y[r, l] + h[l] * (a0 * K[0, r, l] + a1 * K[1, r, l] + a2 * K[2, r, l]
                                          + a3 * K[3, r, l] + a4 * K[4, r, l] + a5 * K[5, r, l])


@nb.njit(**JIT)
def _accept(take, Yt, K, Y):
    """Lanes with take > 0 move to the new solution and reuse its derivative (FSAL), all at once."""
    for r in range(Y.shape[0]):
        for l in range(LANES):
            ok = take[l] > 0.0
            Y[r, l] = Yt[r, l] if ok else Y[r, l]
            K[0, r, l] = K[6, r, l] if ok else K[0, r, l]


@nb.njit(**JIT)
def _error_norm(K, w, h, inv_scale, err):
    """RMS over states of the embedded error estimate, in units of the allowed error, per lane.

    RK4's estimate, h (k4 - k5) / 6, weighs only K[3] and K[6]: summing just those is measured faster.
    The last two rows, time (integrated exactly) and the speed phase (smooth, its error orders below any
    allowed), are left out, so that the tolerance means what it meant before they existed.
    """
    ns = inv_scale.shape[0] - 2
    for l in range(LANES):
        err[l] = 0.0
    two_terms = w[0] == 0.0 and w[1] == 0.0 and w[2] == 0.0 and w[4] == 0.0 and w[5] == 0.0
    for r in range(ns):
        for l in range(LANES):
            if two_terms:
                e = h[l] * inv_scale[r, l] * (w[3] * K[3, r, l] + w[6] * K[6, r, l])
            else:
                e = h[l] * inv_scale[r, l] * (w[0] * K[0, r, l] + w[1] * K[1, r, l] + w[2] * K[2, r, l]
                                              + w[3] * K[3, r, l] + w[4] * K[4, r, l] + w[5] * K[5, r, l]
                                              + w[6] * K[6, r, l])
            err[l] += e * e
    for l in range(LANES):
        err[l] = math.sqrt(err[l] / ns)


@nb.njit(inline="always")
def _crossing(t_old, h, v0, v1):
    """Time in [t_old, t_old + h] where a linear interpolant of v0 -> v1 crosses zero."""
    if v1 == v0:
        return t_old + h
    return t_old + h * min(max(-v0 / (v1 - v0), 0.0), 1.0)


@nb.njit(inline="always")  # inlined: a call would copy every array argument's struct
def _track_events(l, t_old, h, slot, diag, prev, open_rec, ev, n_ev):
    """Update the pass records of lane l after an accepted step (docs/model.md, "Ground-truth events").

    A pass of ball j over entry e opens when the contact direction enters the span; bottom and exit
    impact are the first contacts with a bottom or exit-side feature, lift-off the first moment the
    ball touches nothing, the exit when the direction leaves the span.
    """
    for k in range(slot.shape[0]):
        if not slot[k, 2, l]:
            continue
        e = slot[k, 1, l]
        j = slot[k, 0, l]
        p_xen, p_xex = prev[e, j, X_EN, l], prev[e, j, X_EX, l]
        c_xen, c_xex = diag[k, X_EN, l], diag[k, X_EX, l]
        was_in = p_xen > 0.0 and p_xex > 0.0
        now_in = c_xen > 0.0 and c_xex > 0.0
        t_from = t_old
        entered = now_in and not was_in and p_xen <= 0.0
        if entered and n_ev[l] < ev.shape[1]:
            rec = n_ev[l]
            n_ev[l] += 1
            ev[l, rec, EV_BALL] = j
            ev[l, rec, EV_ENTRY_INDEX] = e
            t_from = _crossing(t_old, h, p_xen, c_xen)
            ev[l, rec, EV_ENTRY] = t_from
            open_rec[e, j, l] = rec
        rec = open_rec[e, j, l]
        if rec >= 0:
            for col, row in ((EV_BOTTOM, D_BOT), (EV_EXIT_IMPACT, D_EX)):
                if math.isnan(ev[l, rec, col]) and diag[k, row, l] > 0.0 and now_in:
                    v0 = prev[e, j, row, l]
                    ev[l, rec, col] = t_from if (entered or v0 == OUTSIDE) else max(
                        t_from, _crossing(t_old, h, v0, diag[k, row, l]))
            if math.isnan(ev[l, rec, EV_LIFTOFF]) and now_in:
                m0 = prev[e, j, D_ANY, l]
                m1 = diag[k, D_ANY, l]
                if m1 <= 0.0 and (m0 > 0.0 or entered):
                    ev[l, rec, EV_LIFTOFF] = t_from if entered else _crossing(t_old, h, m0, m1)
            if was_in and not now_in:
                ev[l, rec, EV_EXIT] = _crossing(t_old, h, p_xex, c_xex)
                open_rec[e, j, l] = -1
        for r in range(N_DIAG):
            prev[e, j, r, l] = diag[k, r, l]


@nb.njit(**JIT)
def integrate_group(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt, n_slot,
                    dense_rows, out, trace, ev, n_ev, stats, tab, err_w, dd, n_inner, q_exp):
    """Integrate one group of L bearings from their start times to t_end.

    Parameters
    ----------
    P, CA, SA, SPD, GE, GV : ndarray
        Parameters, ball-angle cosines/sines, speed profile and defects, see
        :func:`spallsim.gen.equations.rhs`.
    Y0 : ndarray, shape (n_states, L)
        Initial states, lane l at time k0[l] grid_dt.
    inv_scale : ndarray, shape (n_states, L)
        Inverse of the absolute error allowed per state component and step [1/state units].
    k0 : ndarray of int64, shape (L,)
        Start of each lane as an index of the output grid, whose point k lies at k grid_dt [s]
        (times are formed from integers so that a lane's result does not depend on its group).
    k_first : int
        Grid index of out[:, :, 0].
    t_end : float
        End time [s].
    h_max : ndarray, shape (L,)
        Largest step per lane [s].
    h_min : float
        A step below this [s] is a numerical blow-up.
    grid_dt : float
        Spacing of the output grid [s].
    n_slot : int
        Defect slots per lane (see :func:`update_slots`).
    dense_rows : ndarray of int64
        State rows sampled on the grid, a negative entry -1 - r meaning the time derivative of row
        r. The first four must be z, z', x_in'', y_in'' (rows 2, nv + 2, -1 - nv, -2 - nv).
    out : ndarray of float32, shape (L, 3, n_grid)
        Channels y_r'', x_in'', y_in'' [m/s^2]; out[l, :, i] at grid index k_first + i.
    trace : ndarray, shape (L, len(dense_rows) - 4, n_grid)
        The remaining dense rows (an empty second axis for none).
    ev, n_ev : ndarray
        Pass records (L, max_events, N_EV), NaN where an event did not occur, and their count.
    stats : ndarray, shape (L, N_STAT)
        Accepted and rejected steps; failure flag and time of a numerical blow-up.
    tab, err_w, dd, n_inner, q_exp
        The embedded pair, one of METHODS.
    """
    ns = Y0.shape[0]
    L = LANES
    nv = (ns - N_EXTRA) // 2
    nball = nv - 3
    n_grid = out.shape[2]
    Y = Y0.copy()
    Yt = np.empty_like(Y)
    K = np.zeros((7, ns, L))  # zeros: a stage multiplies later K by 0, and 0 * NaN garbage is NaN
    slot = np.zeros((n_slot, 3, L), dtype=np.int64)
    diag = np.empty((n_slot, N_DIAG, L))
    W = np.empty((N_W, nball, L))
    n_entry = GE.shape[0]
    prev = np.full((n_entry, nball, N_DIAG, L), OUTSIDE)
    for e in range(n_entry):
        for j in range(nball):
            for l in range(L):
                prev[e, j, X_EN, l] = -1.0
    open_rec = np.full((n_entry, nball, L), -1, dtype=np.int64)
    t = np.empty(L)
    h = np.empty(L)
    gi = np.empty(L, dtype=np.int64)
    for l in range(L):
        t[l] = k0[l] * grid_dt
        h[l] = min(1e-6, h_max[l])
        gi[l] = k0[l]
    hs = np.empty(L)
    err = np.empty(L)
    active = np.ones(L, dtype=np.bool_)
    rejected = np.zeros(L, dtype=np.bool_)
    take = np.zeros(L)
    log_err_old = np.full(L, LOG_1E_4)
    rc = np.empty((dense_rows.shape[0], 5))
    val = np.empty(dense_rows.shape[0])

    update_slots(Y, CA, SA, GE, slot, True, h)
    rhs(Y, P, CA, SA, SPD, GE, GV, slot, K[0], diag, W)
    for l in range(L):
        for k in range(n_slot):
            if not slot[k, 2, l]:
                continue
            e = slot[k, 1, l]
            j = slot[k, 0, l]
            for r in range(N_DIAG):
                prev[e, j, r, l] = diag[k, r, l]
            if diag[k, X_EN, l] > 0.0 and diag[k, X_EX, l] > 0.0 and n_ev[l] < ev.shape[1]:
                open_rec[e, j, l] = n_ev[l]  # a pass already under way at the start: entry unknown
                ev[l, n_ev[l], EV_BALL] = j
                ev[l, n_ev[l], EV_ENTRY_INDEX] = e
                n_ev[l] += 1

    while True:
        n_active = 0
        for l in range(L):
            if active[l] and t[l] >= t_end:
                active[l] = False
            hs[l] = min(h[l], t_end - t[l]) if active[l] else 0.0
            n_active += active[l]
        if n_active == 0:
            break
        update_slots(Y, CA, SA, GE, slot, False, hs)
        for s in range(n_inner):
            _stage(Y, K, tab, s, hs, Yt)
            rhs(Yt, P, CA, SA, SPD, GE, GV, slot, K[s + 1], diag, W)
        _stage(Y, K, tab, n_inner, hs, Yt)  # Yt is now the new solution; K[6] its derivative (FSAL)
        rhs(Yt, P, CA, SA, SPD, GE, GV, slot, K[6], diag, W)
        _error_norm(K, err_w, hs, inv_scale, err)
        for l in range(L):
            take[l] = 0.0
            if not active[l]:
                continue
            e = err[l]
            if e <= 1.0:
                _dense_output(l, t[l], hs[l], k_first, grid_dt, n_grid, gi, Y, Yt, K, dd, P, dense_rows, rc, val,
                              out, trace)
                _track_events(l, t[l], hs[l], slot, diag, prev, open_rec, ev, n_ev)
                t[l] += hs[l]
                take[l] = 1.0
                # PI control (Gustafsson; Hairer's DOPRI5 beta = 0.04): damps the step-size
                # oscillation that a pure I-controller shows at the stability boundary
                log_e = math.log(max(e, 1e-10))
                fac = min(5.0, max(0.2, 0.9 * math.exp((0.03 - q_exp) * log_e + 0.04 * log_err_old[l])))
                log_err_old[l] = max(log_e, LOG_1E_4)
                if rejected[l]:
                    fac = min(fac, 1.0)
                rejected[l] = False
                stats[l, ST_ACCEPTED] += 1
            else:
                fac = max(0.2, 0.9 * e**-q_exp) if math.isfinite(e) else 0.1
                rejected[l] = True
                stats[l, ST_REJECTED] += 1
            h[l] = min(hs[l] * fac, h_max[l]) if hs[l] > 0.0 else h[l]
            if h[l] < h_min:
                stats[l, ST_FAILED] = 1.0
                stats[l, ST_FAIL_T] = t[l]
                active[l] = False
        _accept(take, Yt, K, Y)


@nb.njit(inline="always", error_model="numpy")
def _dense_output(l, t_old, h, k_first, grid_dt, n_grid, gi, Y, Yn, K, dd, P, dense_rows, rc, val, out, trace):
    """Write grid samples in [t_old, t_old + h] of lane l from the pair's continuous extension.

    gi[l] is the next grid index to write; its time is gi[l] grid_dt.
    """
    t_new = t_old + h
    first = True
    while gi[l] - k_first < n_grid:
        tg = gi[l] * grid_dt
        if tg > t_new + 1e-6 * grid_dt:  # rounding must not drop the grid's last point
            break
        if first:
            for i in range(dense_rows.shape[0]):
                r = dense_rows[i]
                r = r if r >= 0 else -1 - r
                y0 = Y[r, l]
                dy = Yn[r, l] - y0
                rc[i, 0] = y0
                rc[i, 1] = dy
                rc[i, 2] = h * K[0, r, l] - dy
                rc[i, 3] = dy - h * K[6, r, l] - rc[i, 2]
                rc[i, 4] = 0.0 if dd[0] == 0.0 else h * (  # dd = 0: cubic Hermite
                    dd[0] * K[0, r, l] + dd[1] * K[1, r, l] + dd[2] * K[2, r, l] + dd[3] * K[3, r, l]
                    + dd[4] * K[4, r, l] + dd[5] * K[5, r, l] + dd[6] * K[6, r, l])
            first = False
        th = (tg - t_old) / h
        for i in range(dense_rows.shape[0]):
            a = rc[i, 3] + (1.0 - th) * rc[i, 4]
            b = rc[i, 2] + th * a
            c = rc[i, 1] + (1.0 - th) * b
            if dense_rows[i] >= 0:
                val[i] = rc[i, 0] + th * c
            else:
                dc = -b + (1.0 - th) * (a - th * rc[i, 4])  # d/dtheta of c
                val[i] = (c + th * dc) / h
        # channels: resonator acceleration y_r'' = -(k_r z + c_r z') / m_r, then x_in'', y_in''
        out[l, 0, gi[l] - k_first] = -(P[K_R, l] * val[0] + P[C_R, l] * val[1]) * P[IM_R, l]
        out[l, 1, gi[l] - k_first] = val[2]
        out[l, 2, gi[l] - k_first] = val[3]
        for i in range(trace.shape[1]):
            trace[l, i, gi[l] - k_first] = val[4 + i]
        gi[l] += 1


@nb.njit(parallel=True, cache=True, nogil=True)
def integrate_batch(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt, n_slot,
                    dense_rows, out, trace, ev, n_ev, stats, n_threads, tab, err_w, dd, n_inner, q_exp):
    """Run :func:`integrate_group` over consecutive groups of LANES bearings on all cores.

    Arrays are as in :func:`integrate_group` with the lane axis covering the whole batch (a
    multiple of LANES); each bearing's result does not depend on its group or on the core count.
    ``n_threads`` is ``numba.get_num_threads()`` (passed in: read here it would stop caching).
    """
    n_groups = Y0.shape[1] // LANES
    n_threads = min(n_threads, n_groups)
    # Thread t takes groups t, t + n_threads, ...: callers sort cases by cost, and contiguous
    # blocks of groups (prange's static split) would give one core all the expensive ones.
    for t in nb.prange(n_threads):
        for g in range(t, n_groups, n_threads):
            _integrate_group_slice(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt,
                                   n_slot, dense_rows, out, trace, ev, n_ev, stats, g * LANES,
                                   tab, err_w, dd, n_inner, q_exp)


@nb.njit(cache=True, nogil=True)
def integrate_serial(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt, n_slot,
                     dense_rows, out, trace, ev, n_ev, stats, tab, err_w, dd, n_inner, q_exp):
    """:func:`integrate_batch` in the calling thread only: no parallel region to start, for callers
    that are themselves one of several worker threads (corpus generation)."""
    for g in range(Y0.shape[1] // LANES):
        _integrate_group_slice(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt,
                               n_slot, dense_rows, out, trace, ev, n_ev, stats, g * LANES,
                               tab, err_w, dd, n_inner, q_exp)


@nb.njit(cache=True, nogil=True)
def _integrate_group_slice(P, CA, SA, SPD, GE, GV, Y0, inv_scale, k0, k_first, t_end, h_max, h_min, grid_dt, n_slot,
                           dense_rows, out, trace, ev, n_ev, stats, a, tab, err_w, dd, n_inner, q_exp):
    """:func:`integrate_group` on lanes a .. a + LANES of the batch arrays."""
    b = a + LANES
    # per-step counters live in the group's own arrays: written in place, neighbouring groups'
    # counters would share cache lines and the cores would fight over them every step
    g_ev = np.full((LANES, ev.shape[1], ev.shape[2]), np.nan)
    g_n_ev = np.zeros(LANES, dtype=np.int64)
    g_stats = np.zeros((LANES, stats.shape[1]))
    integrate_group(np.ascontiguousarray(P[:, a:b]), np.ascontiguousarray(CA[:, a:b]),
                    np.ascontiguousarray(SA[:, a:b]), np.ascontiguousarray(SPD[:, a:b]),
                    np.ascontiguousarray(GE[:, :, a:b]), np.ascontiguousarray(GV[:, :, :, a:b]),
                    np.ascontiguousarray(Y0[:, a:b]), np.ascontiguousarray(inv_scale[:, a:b]),
                    k0[a:b], k_first, t_end, h_max[a:b], h_min, grid_dt, n_slot, dense_rows,
                    out[a:b], trace[a:b], g_ev, g_n_ev, g_stats, tab, err_w, dd, n_inner, q_exp)
    ev[a:b] = g_ev
    n_ev[a:b] = g_n_ev
    stats[a:b] = g_stats
