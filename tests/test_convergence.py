"""The integrator converges at its order, and the default tolerance meets the accuracy target."""

import numpy as np
import pytest

from spallsim.gen import Bearing, Operating, OuterRaceDefect, simulate

FS = 48000.0
B = Bearing.from_catalog("6205")
OP = Operating(1200, 1000)


def _rel_l2(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.slow
def test_fixed_step_error_falls_at_fifth_order_on_a_smooth_problem():
    # healthy, zero clearance: every ball stays in contact, the right-hand side is smooth; a huge
    # tolerance turns the controller off, so each step has length max_step_s
    run = lambda h: simulate(B, None, OP, 0.02, FS, tol=1e9, max_step_s=h).acceleration  # noqa: E731
    ref = run(0.25e-6)
    errors = [_rel_l2(run(h), ref) for h in (4e-6, 2.83e-6, 2e-6)]
    orders = np.diff(np.log(errors)) / np.diff(np.log([4e-6, 2.83e-6, 2e-6]))
    assert np.all((orders > 4.5) & (orders < 7.0)), (errors, orders)


@pytest.mark.slow
def test_default_tolerance_meets_1e3_on_the_standard_case_and_error_falls_with_tol():
    d = OuterRaceDefect(1.1, 0.25)
    ref = simulate(B, d, OP, 0.05, FS, tol=1e-9).acceleration
    errors = [_rel_l2(simulate(B, d, OP, 0.05, FS, tol=tol).acceleration, ref) for tol in (1e-4, 1e-5, 1e-6)]
    assert errors[0] > errors[1] > errors[2], errors
    assert _rel_l2(simulate(B, d, OP, 0.05, FS).acceleration, ref) <= 1e-3
