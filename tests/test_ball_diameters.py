"""Balls of unequal diameter (Case.ball_diameter_deviations_um): what a bigger ball does to the contacts."""

import numpy as np
import pytest
from conftest import exit_edge_peaks
from scipy.stats import spearmanr

from spallsim.gen import Bearing, Case, Operating, OuterRaceDefect, simulate_batch
from spallsim.gen.bearing import BALL_DEVIATION_MAX_UM

FS = 48000.0


def test_equal_oversize_balls_are_a_smaller_clearance():
    """Every ball D bigger closes the gap between the races by D: the same bearing with its clearance D smaller,
    to round-off (the two differ in every radius the kernel sees, not in the geometry they make)."""
    op, d_um = Operating(600, 1500), 4.0
    big = Bearing.from_catalog("6205", clearance_um=10.0)
    small = Bearing.from_catalog("6205", clearance_um=10.0 - d_um)
    a, b = simulate_batch([Case(big, None, op, ball0_angle_deg=0.0, ball_diameter_deviations_um=(d_um,) * 9),
                           Case(small, None, op, ball0_angle_deg=0.0)], 0.004, FS, traces=True)
    for key in ("x_in_m", "y_in_m"):
        assert np.allclose(a.traces[key], b.traces[key], rtol=1e-7, atol=1e-12), key
    assert np.allclose(a.traces["q_inner"], b.traces["q_inner"], rtol=1e-5, atol=1e-3 * b.traces["q_inner"].max())
    assert np.allclose(a.acceleration, b.acceleration, rtol=1e-5, atol=1e-5 * np.abs(b.acceleration).max())


def test_a_bigger_ball_carries_more_and_strikes_the_exit_edge_harder():
    b = Bearing.from_catalog("6205")
    dev = tuple(np.linspace(-1.0, 1.0, b.n_balls)[[4, 0, 8, 2, 6, 1, 7, 3, 5]])  # 2 um spread, no order in j
    r, = simulate_batch([Case(b, OuterRaceDefect(1.0, 0.2), Operating(1797, 500), ball_diameter_deviations_um=dev)],
                        0.6, FS, traces=True)
    balls, _, peaks = exit_edge_peaks(r)
    assert len(set(balls.tolist())) == b.n_balls  # every ball passed the defect
    mean_peak = np.array([peaks[balls == j].mean() for j in range(b.n_balls)])
    rho, _ = spearmanr(dev, mean_peak)
    assert rho > 0.9
    # passes of one ball repeat once per cage revolution: the spread between balls dwarfs that within a ball
    within = np.mean([peaks[balls == j].std() for j in range(b.n_balls)])
    assert mean_peak.std() > 3 * within


def test_zero_deviations_change_nothing():
    b = Bearing.from_catalog("6205")
    case = Case(b, OuterRaceDefect(0.8, 0.2), Operating(1200, 800))
    same = Case(b, OuterRaceDefect(0.8, 0.2), Operating(1200, 800), ball_diameter_deviations_um=(0.0,) * b.n_balls)
    x, y = simulate_batch([case, same], 0.05, FS)
    assert np.array_equal(x.acceleration, y.acceleration)


@pytest.mark.parametrize("dev, message", [
    ((1.0,) * 8, "ball_diameter_deviations_um has 8 values; the bearing has n_balls=9"),
    ((0.0,) * 8 + (BALL_DEVIATION_MAX_UM + 1,), "ball_diameter_deviations_um=21"),
])
def test_bad_deviations_are_refused(dev, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        Case(Bearing.from_catalog("6205"), None, Operating(1200, 800), ball_diameter_deviations_um=dev)
