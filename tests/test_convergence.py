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
@pytest.mark.parametrize("method, order", [("dp5", 5), ("rk4", 4)])
def test_fixed_step_error_falls_at_the_method_order(method, order):
    # a huge tolerance turns the controller off, so every step has length max_step_s; the loaded
    # ball's radial motion stays in contact and smooth (unloaded balls at zero clearance flicker in
    # and out of contact, so the acceleration is not the place to read a classical order)
    def run(h, m=method):
        tr = simulate(B, None, OP, 0.02, FS, tol=1e9, max_step_s=h, ball0_angle_deg=0.0, traces=True,
                      method=m).traces
        return tr["rho_m"][0]

    hs = np.array([2e-6, 1.41e-6, 1e-6, 0.707e-6])
    ref = run(0.125e-6, "dp5")
    errors = [_rel_l2(run(h) - ref.mean(), ref - ref.mean()) for h in hs]
    orders = np.diff(np.log(errors)) / np.diff(np.log(hs))
    assert np.all(np.abs(orders - order) < 0.7), (errors, orders)


def _reference(defect, duration_s):
    """DOPRI5 at a tolerance 1000x below any default: an independent, converged run."""
    return simulate(B, defect, OP, duration_s, FS, tol=1e-9, method="dp5").acceleration


@pytest.mark.slow
def test_default_meets_1e3_on_the_standard_case_and_error_falls_with_tol():
    d = OuterRaceDefect(1.1, 0.25)
    ref = _reference(d, 0.05)
    errors = [_rel_l2(simulate(B, d, OP, 0.05, FS, tol=tol).acceleration, ref) for tol in (1e-3, 1e-4, 1e-5)]
    assert errors[0] > errors[1] > errors[2], errors
    assert _rel_l2(simulate(B, d, OP, 0.05, FS).acceleration, ref) <= 1e-3


@pytest.mark.slow
def test_default_resolves_the_small_healthy_signal():
    # no impacts: the signal is the varying compliance, ~5e-3 m/s^2; numerical error must stay far below it
    ref = _reference(None, 0.05)
    assert _rel_l2(simulate(B, None, OP, 0.05, FS).acceleration, ref) <= 0.05
