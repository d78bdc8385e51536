"""The Runge-Kutta driver (spallsim.gen.rk) on textbook ODEs with known solutions, apart from the bearing model.

The problem: a forced harmonic oscillator per lane, x' = v, v' = -omega^2 x + F cos(Omega t), x(0) = 1, v(0) = 0,
whose exact solution is x = (1 - C) cos(omega t) + C cos(Omega t), C = F / (omega^2 - Omega^2) (F = 0: the free
oscillator). Its hooks record what the driver passes them: the dense rows on the output grid, each accepted step,
and the calls around the steps.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
import pytest

from spallsim.gen import rk

L = rk.LANES
ROWS = np.array([0, 1, -1, -2], dtype=np.int64)  # x, v, x', v'


class Forced(NamedTuple):
    omega: np.ndarray  # (L,) [rad/s]
    force: np.ndarray  # (L,) F [1/s^2]
    drive: np.ndarray  # (L,) Omega [rad/s]
    out: np.ndarray  # (L, len(ROWS), n_grid): the dense rows
    steps: np.ndarray  # (L, max_steps, 2): (t_old, h) of each accepted step
    n_steps: np.ndarray  # (L,)
    calls: np.ndarray  # before_step with first=True, before_step, start


@nb.njit(inline="always")
def _rhs(p, t, y, dy):
    for ln in range(L):
        dy[0, ln] = y[1, ln]
        dy[1, ln] = -p.omega[ln] * p.omega[ln] * y[0, ln] + p.force[ln] * np.cos(p.drive[ln] * t[ln])


@nb.njit(inline="always")
def _output(p, ln, i, val):
    for r in range(val.shape[0]):
        p.out[ln, r, i] = val[r]


@nb.njit(inline="always")
def _before_step(p, y, h, first):
    p.calls[0 if first else 1] += 1


@nb.njit(inline="always")
def _start(p, y):
    p.calls[2] += 1


@nb.njit(inline="always")
def _accepted(p, ln, t_old, h):
    k = p.n_steps[ln]
    if k < p.steps.shape[1]:
        p.steps[ln, k, 0] = t_old
        p.steps[ln, k, 1] = h
    p.n_steps[ln] = k + 1


DRIVE = rk.make_driver(_rhs, _output, name="test_forced_oscillator", before_step=_before_step, start=_start,
                       accepted=_accepted)


def lanes_of(x) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (L,)))


def exact(t, omega, force=0.0, drive=0.0):
    """x, v, x', v' of the exact solution (x(0) = 1, v(0) = 0) at times t (lanes on the first axis)."""
    omega, force, drive = (np.asarray(a, dtype=float)[..., None] for a in (omega, force, drive))
    c = force / (omega**2 - drive**2)
    x = (1 - c) * np.cos(omega * t) + c * np.cos(drive * t)
    v = -(1 - c) * omega * np.sin(omega * t) - c * drive * np.sin(drive * t)
    return np.stack([x, v, v, -omega**2 * x + force * np.cos(drive * t)], axis=1)


def run(method, *, t_end, grid_dt, h_max, tol=1e30, omega=1.0, force=0.0, drive=0.0, k0=0, h_first=None,
        h_min=1e-14, max_steps=20000):
    """The driver on LANES forced oscillators; tol=1e30 (the default) switches the error control off, so every step
    is h_max (fixed steps). Each lane starts at k0 grid_dt from the exact solution there."""
    omega, force, drive, h_max, tol = (lanes_of(a) for a in (omega, force, drive, h_max, tol))
    k0 = np.ascontiguousarray(np.broadcast_to(np.asarray(k0, dtype=np.int64), (L,)))
    n_grid = int(round(t_end / grid_dt)) + 1
    y0 = np.ascontiguousarray(exact((k0 * grid_dt)[:, None], omega, force, drive)[:, :2, 0].T)
    p = Forced(omega, force, drive, np.full((L, len(ROWS), n_grid), np.nan), np.zeros((L, max_steps, 2)),
               np.zeros(L, dtype=np.int64), np.zeros(3, dtype=np.int64))
    lanes = rk.Lanes(y0, k0, h_max, np.ascontiguousarray(np.broadcast_to(1.0 / tol, (2, L))))
    settings = rk.Settings(t_end, float(h_max.max() if h_first is None else h_first), h_min, 2, grid_dt, 0, n_grid,
                           ROWS)
    stats = np.zeros((L, rk.N_STAT))
    DRIVE(p, lanes, settings, rk.METHODS[method], stats)
    t = np.arange(n_grid) * grid_dt
    return p, stats, t, exact(t, omega, force, drive)


def observed_order(h, err) -> float:
    """Least-squares slope of log(err) against log(h)."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


# steps over T_END: each T_END / n a dyadic fraction, so that the steps add up to T_END exactly
N_STEPS = [24, 32, 48, 64, 96, 128, 192, 256]
T_END = 6.0


@pytest.mark.parametrize(("method", "order"), [("dp5", 5), ("rk4", 4)])
def test_fixed_steps_converge_at_the_pairs_order(method, order):
    # one lane per step size; the grid points (T_END / 8 apart) are step ends, where the driver's output is the
    # propagated solution itself
    n = np.array(N_STEPS)
    h = T_END / n
    p, stats, _, ref = run(method, t_end=T_END, grid_dt=T_END / 8, h_max=h)
    assert np.array_equal(stats[:, rk.ST_ACCEPTED], n) and not stats[:, rk.ST_REJECTED].any()
    err = np.abs(p.out[:, 0] - ref[:, 0]).max(axis=1)
    assert err.max() < 1e-2 and err.min() > 1e-12
    assert observed_order(h, err) == pytest.approx(order, abs=0.2)


@pytest.mark.parametrize(("method", "order"), [("dp5", 5), ("rk4", 4)])
def test_nonautonomous_right_hand_side_gets_the_stage_times(method, order):
    # driven off resonance: the forcing term is evaluated at each stage's own time (the pair's nodes); a stage at
    # the wrong time would leave an O(h) error
    n = np.array(N_STEPS)
    h = T_END / n
    p, _, _, ref = run(method, t_end=T_END, grid_dt=T_END / 8, h_max=h, omega=1.0, force=0.8, drive=2.5)
    err = np.abs(p.out[:, 0] - ref[:, 0]).max(axis=1)
    assert observed_order(h, err) == pytest.approx(order, abs=0.25)


@pytest.mark.parametrize(("method", "value_order", "slope_order"), [("dp5", 5, 4), ("rk4", 4, 3)])
def test_dense_output_between_steps_against_the_exact_solution(method, value_order, slope_order):
    # a fine grid not aligned with the steps. A continuous extension of order p errs by O(h^(p+1)) within a step,
    # and this is not carried on: the samples converge at order 5 for DOPRI5's 4th-order extension (the cubic
    # Hermite would give 4) and 4 for RK4's cubic Hermite; the interpolant's derivative one order lower
    n = np.array(N_STEPS)
    h = T_END / n
    p, _, t, ref = run(method, t_end=T_END, grid_dt=T_END / 997, h_max=h)
    assert not np.isnan(p.out).any()  # every grid point written, the first and the last included
    err = np.abs(p.out - ref).max(axis=2)  # (lane, row)
    assert observed_order(h, err[:, 0]) == pytest.approx(value_order, abs=0.3)
    assert observed_order(h, err[:, 1]) == pytest.approx(value_order, abs=0.3)
    for row in (2, 3):  # the rows' derivatives: at least one order lower, the global error of order value_order
        assert slope_order - 0.2 < observed_order(h, err[:, row]) < slope_order + 0.5
    # between steps, not only at their ends: the largest error is at least as large mid-step
    ends = np.isclose((t[None, :] / h[:, None]) % 1.0, 0.0, atol=1e-9)
    assert (np.abs(p.out[:, 0] - ref[:, 0]) * ~ends).max(axis=1).min() > 0


@pytest.mark.parametrize(("method", "order"), [("dp5", 4), ("rk4", 3)])
def test_embedded_error_estimate(method, order):
    # one step from the exact state, with the driver's stage and norm kernels: the estimate h sum err_k K_k is the
    # local error of the pair's lower-order solution, O(h^(order + 1)), and (the propagated solution being more
    # accurate) it approaches that error itself
    pair = rk.METHODS[method]
    h = 0.4 * 1.5 ** -np.arange(L)
    y = np.zeros((2, L))
    y[0] = 1.0
    K = np.zeros((7, 2, L))
    yt = np.empty_like(y)

    def f(y):
        return np.stack([y[1], -y[0]])

    K[0] = f(y)
    for s in range(pair.n_inner):
        rk._stage(y, K, pair.tab, s, h, yt)
        K[s + 1] = f(yt)
    rk._stage(y, K, pair.tab, pair.n_inner, h, yt)
    K[6] = f(yt)
    est = np.empty(L)
    rk._error_norm(K, pair.err, h, np.ones((2, L)), est, 2)
    # the lower-order solution is the propagated one minus the estimate (h sum err_k K_k)
    low = yt - h * np.tensordot(pair.err, K, axes=1)
    true = np.sqrt(np.mean((low - np.stack([np.cos(h), -np.sin(h)])) ** 2, axis=0))
    small = h < 0.2
    assert observed_order(h[small], est[small]) == pytest.approx(order + 1, abs=0.15)
    assert est[small] / true[small] == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize(("method", "order"), [("dp5", 4), ("rk4", 3)])
def test_the_step_controller_reaches_the_tolerance(method, order):
    # one tolerance per lane (the error scale's inverse: tol on every row). The first step (1 s) is far too long:
    # rejected, then the controller keeps each accepted step's estimated error within tol, so the global error
    # stays below the sum of the allowed local errors; the steps shrink as tol^(1 / (order + 1))
    tol = 10.0 ** -np.linspace(4, 10, L)
    p, stats, _, ref = run(method, t_end=T_END, grid_dt=T_END / 64, h_max=1.0, h_first=1.0, tol=tol)
    n_acc = stats[:, rk.ST_ACCEPTED]
    assert (stats[:, rk.ST_REJECTED] >= 1).all() and not stats[:, rk.ST_FAILED].any()
    assert np.array_equal(p.n_steps, n_acc)
    assert np.allclose(p.steps[np.arange(L), n_acc.astype(int) - 1].sum(axis=1), T_END, rtol=0, atol=1e-12)
    err = np.abs(p.out[:, 0] - ref[:, 0]).max(axis=1)
    assert (err < n_acc * tol).all()
    assert (np.diff(err) < 0).all()
    assert -1.0 / observed_order(tol, n_acc) == pytest.approx(order + 1, rel=0.1)


def test_lanes_are_independent():
    # lane 0 is the same problem each time; the other lanes change frequency, tolerance, step cap and start: lane
    # 0's samples, steps and statistics stay bit for bit the same
    kw = dict(t_end=4.0, grid_dt=4.0 / 500, h_first=0.01)
    base = dict(omega=1.0, tol=1e-7, h_max=0.5, k0=0)
    results = []
    for seed in (1, 2):
        rng = np.random.default_rng(seed)
        lanes = {k: np.r_[v, rng.uniform(0.5, 1.5, L - 1) * (v or 1)] for k, v in base.items() if k != "k0"}
        lanes["tol"] = np.r_[1e-7, 10.0 ** rng.uniform(-10, -4, L - 1)]
        k0 = np.r_[0, rng.integers(0, 200, L - 1)]
        for method in ("dp5", "rk4"):
            p, stats, _, _ = run(method, **kw, **lanes, k0=k0)
            results.append((method, p.out[0].copy(), p.steps[0].copy(), stats[0].copy()))
    for a, b in zip(results[:2], results[2:], strict=True):
        assert a[0] == b[0]
        assert np.array_equal(a[1], b[1], equal_nan=True)
        assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])


def test_lanes_start_at_their_own_grid_index():
    # lane ln starts at k0[ln] grid_dt (from the exact state there) and writes the grid from k0[ln] on
    k0 = np.arange(L) * 32
    p, stats, _, ref = run("dp5", t_end=4.0, grid_dt=1 / 64, h_max=1 / 16, k0=k0)
    for ln in range(L):
        assert np.isnan(p.out[ln, :, :k0[ln]]).all()
        assert np.abs(p.out[ln, 0, k0[ln]:] - ref[ln, 0, k0[ln]:]).max() < 1e-7
        assert p.steps[ln, 0, 0] == k0[ln] / 64
    assert stats[:, rk.ST_ACCEPTED].tolist() == [64 - 8 * ln for ln in range(L)]


def test_hooks_around_the_steps_are_called():
    p, stats, _, _ = run("rk4", t_end=1.0, grid_dt=0.1, h_max=0.1)
    steps = int(stats[:, rk.ST_ACCEPTED].max() + stats[:, rk.ST_REJECTED].max())
    assert p.calls.tolist() == [1, steps, 1]  # before_step(first) and start once, before_step per step


def test_a_step_below_h_min_stops_the_lane_as_a_blow_up():
    # the error control asks for steps below h_min in the lanes with the tight tolerance
    tol = np.where(np.arange(L) % 2 == 0, 1e-3, 1e-12)
    p, stats, _, _ = run("dp5", t_end=4.0, grid_dt=1 / 64, h_max=1.0, h_first=1.0, tol=tol, h_min=0.05)
    failed = stats[:, rk.ST_FAILED] > 0
    assert failed.tolist() == (tol < 1e-6).tolist()
    assert (stats[failed, rk.ST_FAIL_T] < 4.0).all()
    assert np.isnan(p.out[failed, 0, -1]).all() and not np.isnan(p.out[~failed]).any()


def test_a_short_last_step_is_not_a_blow_up():
    # the last step is clipped to the end time, here to 1/1024 s, below h_min: the lane is done, not failed
    p, stats, _, _ = run("rk4", t_end=1 + 1 / 1024, grid_dt=1 / 1024, h_max=0.25, h_min=0.01)
    assert not stats[:, rk.ST_FAILED].any()
    assert stats[:, rk.ST_ACCEPTED].tolist() == [5] * L
    assert p.steps[:, 4, 1].tolist() == [1 / 1024] * L


def test_pairs_are_consistent():
    # each stage's node is its row sum; the solution weights sum to 1; the estimate's weights to 0
    for pair in rk.METHODS.values():
        rows = pair.n_inner + 1
        assert pair.tab[:rows].sum(axis=1) == pytest.approx(pair.nodes[:rows], abs=1e-15)
        assert pair.tab[pair.n_inner].sum() == pytest.approx(1.0, abs=1e-15)
        assert pair.err.sum() == pytest.approx(0.0, abs=1e-15)
