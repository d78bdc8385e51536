"""The traces of a run (``traces=True``): ball radii and contact forces on the internal grid, recomputed from the
dense positions with the kernel's own right-hand side and deflections, so that they cannot disagree with what the
integrator saw (docs/model.md, "Where each term is computed")."""

from __future__ import annotations

import numpy as np

from spallsim.gen import equations as eq
from spallsim.gen.integrate import LANES, update_slots
from spallsim.gen.packing import _KernelInputs


def _traces(pos, ki: _KernelInputs, k_start, grid_dt):
    """Ball radii and contact forces on the internal grid, from the dense positions (one case, whose
    inputs ``ki`` repeats on every lane)."""
    nv = pos.shape[0] - eq.N_EXTRA
    nb_ = nv - 3
    n = pos.shape[1]
    Y = np.zeros((2 * nv + eq.N_EXTRA, n))
    Y[:nv] = pos[:nv]
    Y[2 * nv:] = pos[nv:]
    n_slot = ki.n_slot
    slot = np.zeros((n_slot, 3, n), dtype=np.int64)
    diag = np.empty((n_slot, eq.N_DIAG, n))
    dY = np.empty((Y.shape[0], LANES))
    work = np.empty((eq.N_W, nb_, LANES))
    for a in range(0, n, LANES):  # the right-hand side works on LANES samples at a time
        k = min(LANES, n - a)
        Yb = np.zeros((Y.shape[0], LANES))
        Yb[:, :k] = Y[:, a:a + k]
        Yb[2 * nv:2 * nv + 2, k:] = 1.0  # padding: any valid ball direction
        sb = np.zeros((n_slot, 3, LANES), dtype=np.int64)
        db = np.empty((n_slot, eq.N_DIAG, LANES))
        update_slots(Yb, ki.CA, ki.SA, ki.GE, sb, True, np.zeros(LANES))
        eq.rhs(Yb, *ki.kernel(), sb, dY, db, work)
        slot[:, :, a:a + k], diag[:, :, a:a + k] = sb[:, :, :k], db[:, :, :k]
    d_in = np.empty((nb_, n))
    d_out = np.empty((nb_, n))
    rep = lambda x: np.ascontiguousarray(np.repeat(x[..., :1], n, axis=-1))  # noqa: E731
    eq.ball_deflections(Y, rep(ki.P), rep(ki.CA), rep(ki.SA), d_in, d_out)
    k_in, k_out = ki.P[eq.K_IN, 0], ki.P[eq.K_OUT, 0]
    hz = lambda k, d: k * np.maximum(d, 0.0) ** 1.5  # noqa: E731
    keep = np.ones((2, nb_, n))  # raceway contacts a defect left in place (inner, outer)
    cols = np.arange(n)
    for k in range(n_slot):
        inside = (slot[k, eq.SLOT_ACTIVE] > 0) & (diag[k, eq.X_EN] > 0) & (diag[k, eq.X_EX] > 0)
        kind = ki.GE[slot[k, eq.SLOT_ENTRY][inside], eq.GE_KIND, 0]
        outer_side = (kind == eq.KIND_OUTER) | (kind == eq.KIND_BALL_OUT)
        keep[np.where(outer_side, 1, 0), slot[k, eq.SLOT_BALL][inside], cols[inside]] = 0.0
    q = {"q_inner": hz(k_in, d_in) * keep[0], "q_surface": hz(k_out, d_out) * keep[1],
         "q_entry_edge": np.zeros((nb_, n)), "q_exit_edge": np.zeros((nb_, n))}
    for k in range(n_slot):
        used = slot[k, eq.SLOT_ACTIVE] > 0
        j, c = slot[k, eq.SLOT_BALL][used], cols[used]
        kind = ki.GE[slot[k, eq.SLOT_ENTRY][used], eq.GE_KIND, 0]
        bottom = "q_surface", "q_inner"
        for name, row in (("q_entry_edge", eq.Q_EN), ("q_exit_edge", eq.Q_EX)):
            np.add.at(q[name], (j, c), diag[k, row][used])
        outer = (kind == eq.KIND_OUTER) | (kind == eq.KIND_BALL_OUT)
        for race, mask in zip(bottom, (outer, ~outer), strict=True):
            np.add.at(q[race], (j[mask], c[mask]), diag[k, eq.Q_BOT][used][mask])
    return {"t": (k_start + np.arange(n)) * grid_dt, "rho_m": ki.P[eq.RHO_NOM, 0] + pos[3:nv],
            "x_in_m": pos[0], "y_in_m": pos[1], **q}
