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


def _harris_displacement(k_n, load_n, clearance_m, psi):
    """Harris's radial displacement delta_r [m] of the inner race: W = sum K (delta_r cos psi - c)_+^1.5 cos psi,
    solved by bisection (Harris & Kotzalas, "Rolling Bearing Analysis", ch. 7)."""
    lo, hi = 0.0, 1e-3
    for _ in range(200):
        d = 0.5 * (lo + hi)
        carried = np.sum(k_n * np.maximum(d * np.cos(psi) - clearance_m, 0.0) ** 1.5 * np.cos(psi))
        lo, hi = (d, hi) if carried < load_n else (lo, d)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("clearance_um", [0.0, 10.0, 25.0])
def test_clearance_narrows_the_loaded_arc_as_harris_predicts(clearance_um):
    """Balls are loaded where delta_r cos psi > c: a loaded arc of +-arccos(c / delta_r), narrower than
    180 deg with clearance; delta_r from Harris's equilibrium with the series Hertz constant."""
    b = Bearing.from_catalog("6205", clearance_um=clearance_um)
    dyn = Dynamics(shaft_stiffness_n_m=0.0, gravity_m_s2=0.0)  # the balls carry the whole load
    r = simulate(b, None, Operating(6, 2000.0), 0.002, FS, ball0_angle_deg=0.0, traces=True, dynamics=dyn)
    i0 = np.searchsorted(r.traces["t"], 0.0)
    psi = 2 * np.pi * np.arange(b.n_balls) / b.n_balls
    k_in, k_out = b.hertz_constants()
    k_n = (k_in ** (-2 / 3) + k_out ** (-2 / 3)) ** -1.5
    c = clearance_um * 1e-6
    delta = _harris_displacement(k_n, 2000.0, c, psi)
    assert -r.traces["y_in_m"][i0] == pytest.approx(delta, rel=0.01)
    half_arc = np.degrees(np.arccos(c / delta))
    loaded = r.traces["q_inner"][:, i0] > 1e-3 * r.traces["q_inner"][:, i0].max()
    angle = np.degrees(np.angle(np.exp(1j * psi)))
    np.testing.assert_array_equal(loaded, np.abs(angle) < half_arc)
    assert half_arc < 90.0 or clearance_um == 0.0
    # the most loaded ball carries Q_max = K (delta - c)^1.5
    assert r.traces["q_inner"][0, i0] == pytest.approx(k_n * (delta - c) ** 1.5, rel=0.02)


def test_the_load_zone_turns_with_the_load_direction():
    b = Bearing.from_catalog("6205")
    r = simulate(b, None, Operating(60, 2000.0, load_angle_deg=40.0), 0.002, FS, ball0_angle_deg=0.0,
                 traces=True, dynamics=Dynamics(gravity_m_s2=0.0))
    i0 = np.searchsorted(r.traces["t"], 0.0)
    q = r.traces["q_inner"][:, i0]
    assert int(np.argmax(q)) == 1  # the ball at 40 deg
    assert q[0] == pytest.approx(q[2], rel=0.01)  # its neighbours at 0 and 80 deg, symmetric about the load
    x, y = r.traces["x_in_m"][i0], r.traces["y_in_m"][i0]
    assert np.degrees(np.arctan2(x, -y)) == pytest.approx(40.0, abs=0.1)
