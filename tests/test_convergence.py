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
def test_fixed_step_error_falls_at_fifth_order():
    # a huge tolerance turns the controller off, so every step has length max_step_s; the loaded
    # ball's radial motion stays in contact and smooth (unloaded balls at zero clearance flicker in
    # and out of contact, so the acceleration is not the place to read a classical order)
    def run(h):
        tr = simulate(B, None, OP, 0.02, FS, tol=1e9, max_step_s=h, ball0_angle_deg=0.0, traces=True).traces
        return tr["rho_m"][0]

    hs = np.array([2e-6, 1.41e-6, 1e-6, 0.707e-6])
    ref = run(0.125e-6)
    errors = [_rel_l2(run(h) - ref.mean(), ref - ref.mean()) for h in hs]
    orders = np.diff(np.log(errors)) / np.diff(np.log(hs))
    assert np.all((orders > 4.5) & (orders < 6.0)), (errors, orders)


@pytest.mark.slow
def test_default_tolerance_meets_1e3_on_the_standard_case_and_error_falls_with_tol():
    d = OuterRaceDefect(1.1, 0.25)
    ref = simulate(B, d, OP, 0.05, FS, tol=1e-9).acceleration
    errors = [_rel_l2(simulate(B, d, OP, 0.05, FS, tol=tol).acceleration, ref) for tol in (1e-4, 1e-5, 1e-6)]
    assert errors[0] > errors[1] > errors[2], errors
    assert _rel_l2(simulate(B, d, OP, 0.05, FS).acceleration, ref) <= 1e-3
