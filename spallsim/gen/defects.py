"""Defects as the kernel sees them: polylines in the frame of the body they are cut into.

:func:`entries` turns a case's defects into rows of ``GE`` and ``GV`` (see
:mod:`spallsim.gen.equations`); a ball defect becomes two entries, one for each race it strikes.
"""

from __future__ import annotations

import math

import numpy as np

from spallsim.gen import equations as eq
from spallsim.gen.integrate import SLOT_MARGIN_RAD
from spallsim.gen.parameters import BallDefect, InnerRaceDefect, OuterRaceDefect

#: The race each entry kind's contact is with, as the events' ``race`` column names it.
RACE = {eq.KIND_OUTER: "outer", eq.KIND_INNER: "inner", eq.KIND_BALL_OUT: "outer", eq.KIND_BALL_IN: "inner"}


def roles(profile) -> tuple[list[int], list[int]]:
    """Role of each vertex and of each face (to the next vertex): entry side, bottom, exit side.

    Bottom: the flat faces and the vertices at the deepest level. The rest is on the entry or the
    exit side of the middle of the deepest stretch, by its own middle: a rectangular defect's bottom
    is its floor, its exit side the exit wall and corner.
    """
    x = np.array([p[0] for p in profile])
    d = np.array([p[1] for p in profile])
    deep = np.flatnonzero(d == 1.0)
    mid = 0.5 * (x[deep[0]] + x[deep[-1]])

    def side(xm):
        return eq.ROLE_EXIT if xm > mid else eq.ROLE_ENTRY

    v_roles = [eq.ROLE_BOTTOM if d[i] == 1.0 else side(x[i]) for i in range(len(x))]
    f_roles = [eq.ROLE_BOTTOM if d[i] == d[i + 1] == 1.0 else side(0.5 * (x[i] + x[i + 1]))
               for i in range(len(x) - 1)]
    return v_roles, f_roles


def _polyline(defect, r_surface: float, outward: float, sign: float) -> np.ndarray:
    """GV rows of a defect: vertex directions at angle sign x span, radii r_surface + outward depth."""
    span = defect.length_mm * 1e-3 / r_surface
    depth = defect.depth_mm * 1e-3
    v_roles, f_roles = roles(defect.profile)
    rows = np.zeros((len(defect.profile), eq.N_GV))
    for i, (x, d) in enumerate(defect.profile):
        a = sign * x * span
        rows[i, eq.V_C], rows[i, eq.V_S] = math.cos(a), math.sin(a)
        rows[i, eq.V_R] = r_surface + outward * d * depth
        rows[i, eq.V_ROLE] = v_roles[i]
    for i in range(len(defect.profile) - 1):
        rows[i, eq.F_ARC] = float(defect.profile[i][1] == defect.profile[i + 1][1])
        rows[i, eq.F_ROLE] = f_roles[i]
    return rows


def entries(case, k_inner: float, k_outer: float, omega_cage: float, omega_shaft: float, omega_spin: float,
            top_factor: float = 1.0):
    """Kernel rows of a case's defects.

    Parameters
    ----------
    case : spallsim.gen.Case
    k_inner, k_outer : float
        Hertz constants of the inner and outer contacts [N/m^1.5] (the defects' features use them).
    omega_cage, omega_shaft, omega_spin : float
        Nominal cage, shaft and ball-spin (relative to the ball's radial direction, negative: the
        ball turns against the cage) speeds [rad/s]; the kernel multiplies them by Phi.
    top_factor : float
        The largest speed over the nominal (speed profile and ripple): GE_REL, the fastest angular speed of
        each entry's contact direction over its defect, is the nominal one times this.

    Returns
    -------
    ge : list of ndarray (N_GE,)
    gv : list of ndarray (n_vertices, N_GV)
    n_slot : int
        Slots the entries need: one per ball entry, for a race entry as many balls as fit in its span
        and margins at half the nominal spacing (offsets are at most a quarter spacing).
    """
    b = case.bearing
    spacing = 2 * math.pi / b.n_balls
    ge, gv, n_slot = [], [], 0
    for index, d in enumerate(case.defects):
        centre = math.radians(-90.0 + d.angle_deg)
        half = 0.5 * d.span_rad(b)
        if isinstance(d, OuterRaceDefect):
            kinds = [(eq.KIND_OUTER, centre - half, 0.0, 1.0, k_outer, b.r_ball_m)]
            poly = _polyline(d, b.r_outer_m, 1.0, 1.0)
            speed = omega_cage
        elif isinstance(d, InnerRaceDefect):
            # the race overtakes the balls: they meet its leading (counter-clockwise) edge first
            kinds = [(eq.KIND_INNER, centre + half, omega_shaft, -1.0, k_inner, b.r_ball_m)]
            poly = _polyline(d, b.r_inner_m, -1.0, -1.0)
            speed = omega_shaft - omega_cage
        elif isinstance(d, BallDefect):
            # the contact directions turn forwards against the spinning ball: its trailing edge first
            phi0 = math.radians(d.angle_deg) - half
            kinds = [(eq.KIND_BALL_OUT, phi0, omega_spin, 1.0, k_outer, b.r_outer_m),
                     (eq.KIND_BALL_IN, phi0, omega_spin, 1.0, k_inner, b.r_inner_m)]
            poly = _polyline(d, b.r_ball_m + case.ball_radius_deviations_m()[d.ball], -1.0, 1.0)
            speed = abs(omega_spin)
        else:
            raise ValueError(f"defect={d!r} is not a defect")
        for kind, phi0, rate, sign, k, rq in kinds:
            row = np.zeros(eq.N_GE)
            row[eq.GE_KIND], row[eq.GE_BALL] = kind, getattr(d, "ball", 0)
            row[eq.GE_C0], row[eq.GE_S0], row[eq.GE_PHI0] = math.cos(phi0), math.sin(phi0), phi0
            row[eq.GE_RATE], row[eq.GE_SIGN], row[eq.GE_NV] = rate, sign, len(poly)
            row[eq.GE_K], row[eq.GE_RQ], row[eq.GE_DEFECT] = k, rq, index
            row[eq.GE_REL] = speed * top_factor
            first, last = poly[0, [eq.V_C, eq.V_S]], poly[-1, [eq.V_C, eq.V_S]]
            if kind == eq.KIND_OUTER:  # the fixed race: directions in space
                c, s = math.cos(phi0), math.sin(phi0)  # written out: a BLAS product rounds per CPU
                first, last = (np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]]) for v in (first, last))
            row[[eq.GE_E0C, eq.GE_E0S]], row[[eq.GE_E1C, eq.GE_E1S]] = first, last
            slots = 1 if kind >= eq.KIND_BALL_OUT else int((2 * half + SLOT_MARGIN_RAD) / (0.5 * spacing)) + 1
            row[eq.GE_SLOT0], row[eq.GE_NSLOT] = n_slot, slots
            n_slot += slots
            ge.append(row)
            gv.append(poly)
    return ge, gv, n_slot


def stack(per_case, n_lanes: int):
    """Pad the cases' entries to common sizes: GE (n_entry, N_GE, N), GV (n_entry, n_vertex, N_GV, N)."""
    n_e = max(1, max(len(ge) for ge, _ in per_case))
    n_v = max([2] + [len(v) for _, gv in per_case for v in gv])
    GE = np.zeros((n_e, eq.N_GE, n_lanes))
    GV = np.zeros((n_e, n_v, eq.N_GV, n_lanes))
    for lane, (ge, gv) in enumerate(per_case):
        for e, (row, poly) in enumerate(zip(ge, gv, strict=True)):
            GE[e, :, lane] = row
            GV[e, :len(poly), :, lane] = poly
    return np.ascontiguousarray(GE), np.ascontiguousarray(GV)
