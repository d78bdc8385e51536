"""Static load distribution and the start from static equilibrium."""

import numpy as np
import pytest

from spallsim.gen import Bearing, Dynamics, Operating, simulate

FS = 48000.0


def _healthy_start(load_n=2000.0, **dyn):
    b = Bearing.from_catalog("6205")
    r = simulate(b, None, Operating(60, load_n), 0.002, FS, ball0_angle_deg=0.0, traces=True,
                 dynamics=Dynamics(**dyn))
    i0 = np.searchsorted(r.traces["t"], 0.0)
    return b, r, i0


def test_stribeck_load_of_the_ball_at_the_load_zone_centre():
    b, r, i0 = _healthy_start()
    q = r.traces["q_inner"][:, i0]
    psi = 2 * np.pi * np.arange(b.n_balls) / b.n_balls  # ball 0 at the load-zone centre at t = 0
    carried = np.sum(q * np.cos(psi))  # what the balls carry together, not what the shaft takes
    assert q[0] == pytest.approx(4.37 * carried / b.n_balls, rel=0.03)
    # the balls and the shaft spring share the load: F_balls + k_s |y_in| = W + m_in g
    dyn = r.case.dynamics
    y_in = r.traces["y_in_m"][i0]
    assert carried - dyn.shaft_stiffness_n_m * y_in == pytest.approx(
        2000.0 + dyn.inner_race_mass_kg * dyn.gravity_m_s2, rel=1e-3)


def test_only_the_lower_half_is_loaded_at_zero_clearance():
    b, r, i0 = _healthy_start()
    q = r.traces["q_inner"][:, i0]
    psi = np.degrees(2 * np.pi * np.arange(b.n_balls) / b.n_balls)
    upper = (psi > 90) & (psi < 270)
    assert np.all(q[upper] < 1e-3 * q.max())
    assert np.all(q[~upper] > 0)


def test_no_start_transient_in_any_output():
    b = Bearing.from_catalog("6205")
    op = Operating(1200, 1000)
    period = 1 / b.fault_frequencies(op.rpm).bpfo_hz  # the healthy signal repeats each ball passage
    r = simulate(b, None, op, 3.2 * period, FS)
    n = int(round(period * FS))
    for name in ("acceleration", "inner_race_acceleration_x", "inner_race_acceleration_y"):
        x = getattr(r, name)
        first, third = x[:n], x[2 * n:3 * n]
        # a start away from equilibrium would ring at the contact modes, far above this level
        assert np.sqrt(np.mean(first**2)) == pytest.approx(np.sqrt(np.mean(third**2)), rel=0.02), name
        assert np.max(np.abs(first)) < 1.5 * np.max(np.abs(third)), name
