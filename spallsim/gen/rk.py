"""Adaptive embedded Runge-Kutta driver for LANES independent ODEs at once, with dense output.

The driver knows nothing of bearings: it integrates y' = f(t, y) for a group of LANES independent problems
("lanes"), states laid out ``y[row, lane]`` (shape (n_states, LANES)) so that the arithmetic of all lanes runs
side by side. Each lane keeps its *own* time and step size, so one lane's hard stretch (a bearing's impact) does
not slow the others. Samples on a uniform output grid come from the pair's continuous extension (Hairer, Norsett
& Wanner, "Solving ODEs I", sec. II.6), never from the internal steps. Two pairs are provided (``METHODS``):
Dormand-Prince 5(4) and classical RK4 with its FSAL 3rd-order companion.

The problem comes as hooks, as numbalsoda takes a right-hand side: :func:`make_driver` compiles a driver for a
right-hand side ``rhs``, an output hook ``output`` that turns the interpolated rows into the problem's output
samples, and optional hooks around the steps (``before_step``, ``start``, ``accepted``), all numba-jitted
functions that take the problem's arrays as their first argument (one tuple or NamedTuple: the driver passes it
on untouched). The stubs below of the same names document each hook's contract. Hooks are inlined into the step
loop, which runs without reference counting (see :func:`_steps`): a hook must not allocate arrays (numba refuses
to compile one that does). The solver's settings come bundled too: :class:`Pair` (the method), :class:`Settings`
(scalars and the dense rows), :class:`Lanes` (the per-lane start, step cap and error scale). The bearing model's
hooks are in :mod:`spallsim.gen.integrate`.

Compiled drivers are cached like every kernel (``cache=True``). numba keys a cache entry on the source file of
the function it compiles, here this file; so that editing a hook does not load a stale driver, each driver's
name carries a hash of the source files of its hooks (a callee in yet another file, as everywhere in numba, is
not tracked: README, "Developing"). Passing the hooks as arguments or closure variables instead would not cache
at all (numba treats a function argument as a dynamic global, and a closure's cells pickle differently in each
process).
"""

from __future__ import annotations

import hashlib
import inspect
import math
import types
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np

from spallsim.gen.equations import JIT, LANES


class Pair(NamedTuple):
    """An embedded explicit Runge-Kutta pair, as the arrays the driver reads.

    Attributes
    ----------
    tab : ndarray, shape (6, 6)
        Row s (s < n_inner) gives the input of stage s + 2 from K[0..5]; row n_inner the propagated solution.
    err : ndarray, shape (7,)
        Weights of K[0..6] in the embedded error estimate (K[6] = f(new solution), reused as the next K[0]: FSAL).
    dense : ndarray, shape (7,)
        The continuous extension's extra term (zeros: the cubic Hermite interpolant).
    n_inner : int
        Stages between the first and the propagated solution.
    q_exp : float
        The step controller's exponent, 1 / (order of the estimate + 1).
    nodes : ndarray, shape (6,)
        Nodes c: entry s is the time of row s's stage as a fraction of the step.
    order : int
        Order of the propagated solution.
    """

    tab: np.ndarray
    err: np.ndarray
    dense: np.ndarray
    n_inner: int
    q_exp: float
    nodes: np.ndarray
    order: int


class Settings(NamedTuple):
    """The solver's settings shared by a group's lanes.

    Attributes
    ----------
    t_end : float
        End time [s] (the problem's time unit).
    h_first : float
        Upper bound of each lane's first step [s] (below its ``h_max``).
    h_min : float
        A step below this [s] counts as a numerical blow-up: the lane stops, flagged in ``stats``.
    n_err : int
        The error norm covers state rows 0 .. n_err - 1 (rows after them are left out, e.g. exact ones).
    grid_dt : float
        Spacing of the output grid [s]: its point k lies at k grid_dt (times formed from integers, so that a
        lane's result does not depend on its group).
    k_first : int
        Grid index of output sample 0.
    n_grid : int
        Output samples per lane.
    dense_rows : ndarray of int64
        State rows interpolated for the output hook, in its order; a negative entry -1 - r means the time
        derivative of row r.
    """

    t_end: float
    h_first: float
    h_min: float
    n_err: int
    grid_dt: float
    k_first: int
    n_grid: int
    dense_rows: np.ndarray


class Lanes(NamedTuple):
    """Per-lane start and step control of a group of LANES lanes.

    Attributes
    ----------
    y0 : ndarray, shape (n_states, LANES)
        Initial states, lane l at time k0[l] grid_dt.
    k0 : ndarray of int64, shape (LANES,)
        Start of each lane as an output-grid index.
    h_max : ndarray, shape (LANES,)
        Largest step per lane [s].
    inv_scale : ndarray, shape (n_states, LANES)
        Inverse of the absolute error allowed per state row and step [1/state units].
    """

    y0: np.ndarray
    k0: np.ndarray
    h_max: np.ndarray
    inv_scale: np.ndarray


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
DP5_NODES = np.array([1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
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
RK4_NODES = np.array([1 / 2, 1 / 2, 1, 1, 0, 0])
#: The pairs by name: ``dp5`` Dormand-Prince 5(4), ``rk4`` classical RK4 with its 3rd-order FSAL companion.
METHODS = {"dp5": Pair(DP5_TAB, DP5_ERR, DP5_DD, 5, 0.2, DP5_NODES, 5),
           "rk4": Pair(RK4_TAB, RK4_ERR, np.zeros(7), 3, 0.25, RK4_NODES, 4)}

# Per-lane statistics, stats[lane, column].
ST_ACCEPTED, ST_REJECTED, ST_FAILED, ST_FAIL_T = 0, 1, 2, 3
N_STAT = 4

LOG_1E_4 = math.log(1e-4)  # the PI controller's memory of the last error, floored


# ------------------------------------------------------------------------------------------------------------------
# The hooks' contracts. Stubs only: make_driver binds these names to the problem's jitted functions. ``problem`` is
# the tuple of the problem's arrays given to the driver; ``l`` a lane index; times in the problem's unit [s].

def rhs(problem: Any, t: np.ndarray, y: np.ndarray, dy: np.ndarray) -> None:
    """Hook: write f(t, y) into ``dy`` (shape (n_states, LANES)) for all lanes; ``t`` holds each lane's time,
    shape (LANES,). Lanes that have finished still get evaluated (their result is discarded)."""
    raise NotImplementedError("a hook stub: make_driver binds the problem's own")


def output(problem: Any, l: int, i: int, val: np.ndarray) -> None:
    """Hook: store output sample ``i`` of lane ``l`` from ``val``, the ``Settings.dense_rows`` interpolated
    at grid time (k_first + i) grid_dt."""
    raise NotImplementedError("a hook stub: make_driver binds the problem's own")


def before_step(problem: Any, y: np.ndarray, h: np.ndarray, first: bool) -> None:
    """Hook: called before each step's stages with the lanes' states and coming steps ``h`` (0 for a finished
    lane), and once with ``first=True`` before the first evaluation of f. Default: nothing."""
    raise NotImplementedError("a hook stub: make_driver binds the problem's own")


def start(problem: Any, y: np.ndarray) -> None:
    """Hook: called once after the first evaluation of f (at the initial states ``y``). Default: nothing."""
    raise NotImplementedError("a hook stub: make_driver binds the problem's own")


def accepted(problem: Any, l: int, t_old: float, h: float) -> None:
    """Hook: lane ``l`` accepted the step [t_old, t_old + h], after its output samples; the last evaluation of
    f was at the new solution (FSAL). Default: nothing."""
    raise NotImplementedError("a hook stub: make_driver binds the problem's own")


@nb.njit(inline="always")
def _no_before_step(problem, y, h, first):
    pass


@nb.njit(inline="always")
def _no_start(problem, y):
    pass


@nb.njit(inline="always")
def _no_accepted(problem, l, t_old, h):
    pass


# ------------------------------------------------------------------------------------------------------------------
# The driver's own kernels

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


@nb.njit(inline="always")
def _stage_times(t, h, c, ts):
    """ts = t + c h per lane: the time of a stage at node c."""
    for l in range(LANES):
        ts[l] = t[l] + c * h[l]


@nb.njit(**JIT)
def _accept(take, Yt, K, Y):
    """Lanes with take > 0 move to the new solution and reuse its derivative (FSAL), all at once."""
    for r in range(Y.shape[0]):
        for l in range(LANES):
            ok = take[l] > 0.0
            Y[r, l] = Yt[r, l] if ok else Y[r, l]
            K[0, r, l] = K[6, r, l] if ok else K[0, r, l]


@nb.njit(**JIT)
def _error_norm(K, w, h, inv_scale, err, n_err):
    """RMS over state rows 0 .. n_err - 1 of the embedded error estimate, in units of the allowed error, per lane.

    RK4's estimate, h (k4 - k5) / 6, weighs only K[3] and K[6]: summing just those is measured faster.
    """
    ns = n_err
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


# ------------------------------------------------------------------------------------------------------------------
# Templates: compiled per problem by make_driver, with the hook names bound to the problem's functions.

def _dense_output(problem, l, t_old, h, settings, gi, Y, Yn, K, dd, rc, val):
    """Pass the grid samples in [t_old, t_old + h] of lane l, from the pair's continuous extension, to ``output``.

    gi[l] is the next grid index to write; its time is gi[l] grid_dt.
    """
    grid_dt, k_first, n_grid, dense_rows = settings.grid_dt, settings.k_first, settings.n_grid, settings.dense_rows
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
        output(problem, l, gi[l] - k_first, val)
        gi[l] += 1


def _drive(problem, lanes, settings, pair, stats):
    """Integrate one group of LANES lanes from their start times to ``settings.t_end``.

    Parameters
    ----------
    problem : tuple
        The problem's arrays, passed to every hook.
    lanes : Lanes
        Initial states, start grid indices, step caps and error scales per lane.
    settings : Settings
        End time, step bounds, error-norm rows and the output grid.
    pair : Pair
        The embedded pair, one of METHODS.
    stats : ndarray, shape (LANES, N_STAT)
        Per lane: accepted and rejected steps, the failure flag and the time [s] of a numerical blow-up (a step
        below ``settings.h_min``).
    """
    L = LANES
    Y = lanes.y0.copy()
    K = np.zeros((7, Y.shape[0], L))  # zeros: a stage multiplies later K by 0, and 0 * NaN garbage is NaN
    work = (Y, np.empty_like(Y), K, np.empty(L), np.empty(L), np.empty(L, dtype=np.int64), np.empty(L), np.empty(L),
            np.empty(L), np.ones(L, dtype=np.bool_), np.zeros(L, dtype=np.bool_), np.zeros(L), np.full(L, LOG_1E_4),
            np.empty((settings.dense_rows.shape[0], 5)), np.empty(settings.dense_rows.shape[0]))
    _steps(problem, lanes, settings, pair, stats, work)


def _steps(problem, lanes, settings, pair, stats, work):
    """The body of :func:`_drive` on its work arrays, compiled without reference counting (``_nrt=False``).

    Reading an array out of a tuple (the problem's, in a hook) takes a reference and gives it back, two NRT
    calls per array, which numba cannot prune across a call: with the bearing's nine arrays around each
    right-hand side call, 7 % of the run. Nothing here allocates, so nothing needs counting.
    """
    tab, err_w, dd, n_inner, q_exp, nodes = pair.tab, pair.err, pair.dense, pair.n_inner, pair.q_exp, pair.nodes
    t_end, h_min, n_err = settings.t_end, settings.h_min, settings.n_err
    h_max, inv_scale = lanes.h_max, lanes.inv_scale
    Y, Yt, K, t, h, gi, hs, ts, err, active, rejected, take, log_err_old, rc, val = work
    L = LANES
    for l in range(L):
        t[l] = lanes.k0[l] * settings.grid_dt
        h[l] = min(settings.h_first, h_max[l])
        gi[l] = lanes.k0[l]

    before_step(problem, Y, h, True)
    rhs(problem, t, Y, K[0])
    start(problem, Y)

    while True:
        n_active = 0
        for l in range(L):
            if active[l] and t[l] >= t_end:
                active[l] = False
            hs[l] = min(h[l], t_end - t[l]) if active[l] else 0.0
            n_active += active[l]
        if n_active == 0:
            break
        before_step(problem, Y, hs, False)
        for s in range(n_inner):
            _stage(Y, K, tab, s, hs, Yt)
            _stage_times(t, hs, nodes[s], ts)
            rhs(problem, ts, Yt, K[s + 1])
        _stage(Y, K, tab, n_inner, hs, Yt)  # Yt is now the new solution; K[6] its derivative (FSAL)
        _stage_times(t, hs, nodes[n_inner], ts)
        rhs(problem, ts, Yt, K[6])
        _error_norm(K, err_w, hs, inv_scale, err, n_err)
        for l in range(L):
            take[l] = 0.0
            if not active[l]:
                continue
            e = err[l]
            if e <= 1.0:
                _dense_output(problem, l, t[l], hs[l], settings, gi, Y, Yt, K, dd, rc, val)
                accepted(problem, l, t[l], hs[l])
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
            if h[l] < h_min and t[l] < t_end:  # not a lane done with a short last step
                stats[l, ST_FAILED] = 1.0
                stats[l, ST_FAIL_T] = t[l]
                active[l] = False
        _accept(take, Yt, K, Y)


def _bind(template: Callable, namespace: dict, name: str) -> types.FunctionType:
    """A copy of ``template`` that looks its globals up in ``namespace``, named ``name``."""
    f = types.FunctionType(template.__code__, namespace, name, template.__defaults__, template.__closure__)
    f.__qualname__ = name
    f.__doc__ = template.__doc__
    return f


def _sources_hash(hooks: dict) -> str:
    """A short hash of the source files that define the hooks (see the module docstring on caching)."""
    h = hashlib.sha256()
    for key, hook in sorted(hooks.items()):
        py_func = getattr(hook, "py_func", hook)
        h.update(key.encode())
        h.update(py_func.__qualname__.encode())
        try:
            with open(inspect.getsourcefile(py_func) or "", "rb") as f:
                h.update(f.read())
        except OSError:
            h.update(inspect.getsource(py_func).encode())
    return h.hexdigest()[:12]


def make_driver(rhs: Callable, output: Callable, *, name: str, before_step: Callable | None = None,
                start: Callable | None = None, accepted: Callable | None = None, cache: bool = True) -> Callable:
    """Compile the driver for one problem's hooks.

    Parameters
    ----------
    rhs, output : numba dispatcher
        The right-hand side and the output hook (see the stubs of the same names in this module for their
        arguments). Jitted functions, best ``inline="always"`` (a hook called as a function reads the problem's
        arrays with reference counts); none may allocate.
    name : str
        The problem's name, part of the driver's name (and of its cache file's).
    before_step, start, accepted : numba dispatcher, optional
        Hooks around the steps; by default nothing.
    cache : bool
        Cache the compiled driver on disk.

    Returns
    -------
    numba dispatcher
        ``drive(problem, lanes, settings, pair, stats)``, see :func:`_drive`: ``problem`` is the tuple of the
        problem's arrays that the hooks take, ``lanes`` a :class:`Lanes`, ``settings`` a :class:`Settings`,
        ``pair`` a :class:`Pair` (one of METHODS) and ``stats`` a float array (LANES, N_STAT), zeros, filled in.
    """
    hooks = {"rhs": rhs, "output": output, "before_step": before_step or _no_before_step,
             "start": start or _no_start, "accepted": accepted or _no_accepted}
    tag = f"{name}_{_sources_hash(hooks)}"
    namespace = dict(globals())
    namespace.update(hooks)
    jit = {**JIT, "cache": cache}
    namespace["_dense_output"] = nb.njit(inline="always")(_bind(_dense_output, namespace, f"_dense_output_{tag}"))
    namespace["_steps"] = nb.njit(**jit, _nrt=False)(_bind(_steps, namespace, f"steps_{tag}"))
    return nb.njit(**jit)(_bind(_drive, namespace, f"drive_{tag}"))
