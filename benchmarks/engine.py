"""Engine benchmark: simulated signal-seconds per core-second, accuracy, and speed-up over solve_ivp.

    python benchmarks/engine.py [--quick]

The standard case is a 6205 with a 1.1 x 0.25 mm outer-race defect at 1200 rpm and 1 kN, sampled
at 48 kHz in 1 s windows; the batch varies defect, speed and load around it. In the same run a
sample of the windows goes through ``scipy.integrate.solve_ivp(method="RK45", rtol=1e-6)`` with the
engine's own right-hand side (atol set from the same physical state scales), timed on a piece of
each window and scaled to the window. The same batch with inner-race, ball and multiple defects is timed
against it. The last line is
``signal_s_per_core_s=<x> rel_error=<e> speedup_vs_solve_ivp=<r>``.
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np
from scipy.integrate import solve_ivp

from spallsim.gen import (
    BallDefect,
    Bearing,
    BearingProblem,
    Case,
    InnerRaceDefect,
    Operating,
    OuterRaceDefect,
    simulate,
    simulate_batch,
)

FS = 48000.0
B = Bearing.from_catalog("6205")
STANDARD = Case(B, OuterRaceDefect(1.1, 0.25), Operating(1200, 1000))


def batch_cases(n: int, seed: int = 0) -> list[Case]:
    """The standard case first, then defects 0.3-3 mm x 0.1-0.3 mm at 900-1800 rpm and 0.5-2 kN."""
    rng = np.random.default_rng(seed)
    cases = [STANDARD]
    for _ in range(n - 1):
        cases.append(Case(B, OuterRaceDefect(rng.uniform(0.3, 3.0), rng.uniform(0.1, 0.3)),
                          Operating(rng.uniform(900, 1800), rng.uniform(500, 2000))))
    return cases


def as_fault(cases, kind: str) -> list[Case]:
    """The same batch with each defect moved to another component (same length and depth)."""
    def moved(c):
        d = c.defect
        inner, ball = InnerRaceDefect(d.length_mm, d.depth_mm), BallDefect(min(d.length_mm, 2.5), d.depth_mm)
        new = {"inner_race": inner, "ball": ball, "multiple": (d, InnerRaceDefect(d.length_mm, d.depth_mm, 90.0))}
        return Case(c.bearing, new[kind], c.operating)
    return [moved(c) for c in cases]


def median_wall(cases, window_s: float) -> tuple[float, list[float]]:
    walls = []
    for _ in range(3):
        t = time.perf_counter()
        simulate_batch(cases, window_s, FS)
        walls.append(time.perf_counter() - t)
    return float(np.median(walls)), walls


def rel_l2(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def solve_ivp_acceleration(case: Case, duration_s: float):
    """The window through solve_ivp on the engine's right-hand side.

    Returns the anti-aliased acceleration, the wall time [s], the number of right-hand-side calls
    and the simulated span [s] (window plus the engine's own settling and filter lead-in).
    """
    problem = BearingProblem([case], duration_s, FS, method="dp5")
    f = problem.rhs(lane=0)
    y0 = problem.y0[:, 0]
    t_grid = problem.grid_times(lane=0)
    atol = 1e-6 * problem.error_scale[:, 0]
    f(0.0, y0)  # compile outside the timing
    t = time.perf_counter()
    sol = solve_ivp(f, (t_grid[0], t_grid[-1]), y0, method="RK45", rtol=1e-6, atol=atol, t_eval=t_grid)
    seconds = time.perf_counter() - t
    coarse = problem.decimate(problem.resonator_acceleration(sol.y, lane=0), lane=0)
    return coarse, seconds, sol.nfev, t_grid[-1] - t_grid[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="16 windows of 0.25 s: under a minute")
    args = ap.parse_args()
    n_cases, window_s, ivp_piece_s = (16, 0.25, 0.02) if args.quick else (64, 1.0, 0.05)
    cores = numba.get_num_threads()
    cases = batch_cases(n_cases)
    simulate_batch(cases[:1], 0.01, FS)  # compile (or load the cache) outside the timing

    wall, walls = median_wall(cases, window_s)
    x = n_cases * window_s / (wall * cores)
    print(f"engine: {n_cases} windows x {window_s:g} s on {cores} cores: median wall {wall:.2f} s "
          f"(runs {', '.join(f'{w:.2f}' for w in walls)})")
    for kind in ("inner_race", "ball", "multiple"):
        w, _ = median_wall(as_fault(cases, kind), window_s)
        print(f"engine: the same batch with {kind} defects: median wall {w:.2f} s, {w / wall:.2f}x the outer race")

    ref = simulate(STANDARD.bearing, STANDARD.defect, STANDARD.operating, window_s, FS, tol=1e-9, method="dp5")
    eng = simulate(STANDARD.bearing, STANDARD.defect, STANDARD.operating, window_s, FS)
    e = rel_l2(eng.acceleration, ref.acceleration)
    print(f"accuracy: standard case rel L2 error {e:.2e} against DOPRI5 at tol=1e-9 "
          f"(mean step {eng.stats['mean_step_s']:.2e} s vs {ref.stats['mean_step_s']:.2e} s)")
    sample = cases[1:9]
    refs = simulate_batch(sample, min(window_s, 0.2), FS, tol=1e-9, method="dp5")
    engs = simulate_batch(sample, min(window_s, 0.2), FS)
    errs = [rel_l2(a.acceleration, b.acceleration) for a, b in zip(engs, refs, strict=True)]
    for c, err in zip(sample, errs, strict=True):
        print(f"  {c.describe()}: rel L2 error {err:.1e}")
    print(f"accuracy: varied cases median {np.median(errs):.1e}, max {np.max(errs):.1e}")

    per_window = []
    for c in cases[:2]:
        acc, seconds, nfev, span = solve_ivp_acceleration(c, ivp_piece_s)
        piece_ref = simulate(c.bearing, c.defect, c.operating, ivp_piece_s, FS, tol=1e-9, method="dp5").acceleration
        per_window.append(seconds * (span - ivp_piece_s + window_s) / span)  # same settling, longer window
        print(f"solve_ivp RK45 rtol=1e-6: {c.describe()}: {seconds:.1f} s for {ivp_piece_s} s ({nfev} rhs calls), "
              f"rel L2 error {rel_l2(acc, piece_ref):.1e}")
    r = float(np.median(per_window)) / (wall / n_cases)
    print(f"solve_ivp per {window_s:g} s window (median, scaled): {np.median(per_window):.1f} s; "
          f"engine per window: {wall / n_cases:.3f} s wall")
    print(f"signal_s_per_core_s={x:.2f} rel_error={e:.1e} speedup_vs_solve_ivp={r:.0f}")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    main()
