"""A radial force turning with the shaft (Operating.rotating_load_n): its direction, and what it does to a defect."""

import math

import numpy as np
import pytest
from conftest import exit_edge_peaks
from scipy.stats import spearmanr

from spallsim.gen import Bearing, Case, Operating, OuterRaceDefect, simulate_batch

FS = 48000.0
B = Bearing.from_catalog("6205")


@pytest.mark.parametrize("angle_deg", [0.0, 90.0, -135.0])
def test_at_rest_a_rotating_load_is_a_static_load_added_as_a_vector(angle_deg):
    """The run starts in static equilibrium under every load at its first instant t0 (the pre-roll's, before the
    window): a static 600 N straight down plus 250 N turning with the shaft, pointing at ``angle_deg`` from straight
    down at t = 0 and so at angle_deg + 360 (rpm / 60) t0 then, is the static load of their vector sum. This fixes
    the force's sign, its direction convention (the load's: from straight down, with the rotation) and its phase."""
    w, f, rpm = 600.0, 250.0, 60.0
    rotating = Case(B, None, Operating(rpm, w, 0.0, f, angle_deg), ball0_angle_deg=0.0)
    t0 = simulate_batch([rotating], 0.001, FS, traces=True)[0].traces["t"][0]
    a = math.radians(angle_deg + 360.0 * rpm / 60.0 * t0)
    fx, fy = f * math.sin(a), -w - f * math.cos(a)  # the forces on the inner race; a load at 0 deg points at -y
    static = Case(B, None, Operating(rpm, math.hypot(fx, fy), math.degrees(math.atan2(fx, -fy))), ball0_angle_deg=0.0)
    x, y = simulate_batch([rotating, static], 0.001, FS, traces=True)
    scale = math.hypot(y.traces["x_in_m"][0], y.traces["y_in_m"][0])
    for key in ("x_in_m", "y_in_m"):
        assert abs(x.traces[key][0] - y.traces[key][0]) < 1e-4 * scale, key


def test_the_inner_race_follows_the_load_once_per_turn():
    """600 N down and 300 N turning: the inner race's centre circles at the shaft frequency, lowest where the two
    loads point the same way (alpha + omega t = 0 from straight down)."""
    rpm, angle = 1200.0, 60.0
    r, = simulate_batch([Case(B, None, Operating(rpm, 600.0, 0.0, 300.0, angle))], 0.2, FS, traces=True)
    t, y = r.traces["t"], r.traces["y_in_m"]
    spectrum = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(y.size)))
    f = np.fft.rfftfreq(y.size, t[1] - t[0])
    assert abs(f[np.argmax(spectrum[1:]) + 1] - rpm / 60.0) <= f[1]
    shaft_deg = (angle + 360.0 * rpm / 60.0 * t) % 360.0
    lowest = np.argmin(y[t > 0.05]) + np.sum(t <= 0.05)
    assert min(shaft_deg[lowest], 360.0 - shaft_deg[lowest]) < 15.0


def test_passes_under_the_rotating_load_strike_harder():
    """Over an outer-race defect at the load-zone centre, a pass strikes harder the more the turning force points
    at the defect when the ball gets there: the exit-edge force peaks rank with cos(alpha + omega t)."""
    rpm, angle = 1797.0, 30.0
    case = Case(B, OuterRaceDefect(1.0, 0.2), Operating(rpm, 300.0, 0.0, 150.0, angle), cage_slip=0.01)
    r, = simulate_batch([case], 0.6, FS, traces=True)
    _, times, peaks = exit_edge_peaks(r)
    pull = np.cos(np.radians(angle + 360.0 * rpm / 60.0 * times))
    assert len(peaks) > 40
    rho, _ = spearmanr(pull, peaks)
    assert rho > 0.8


def test_zero_rotating_load_changes_nothing():
    case = Case(B, OuterRaceDefect(0.8, 0.2), Operating(1200, 800))
    same = Case(B, OuterRaceDefect(0.8, 0.2), Operating(1200, 800, 0.0, 0.0, 75.0))
    x, y = simulate_batch([case, same], 0.05, FS)
    assert np.array_equal(x.acceleration, y.acceleration)


@pytest.mark.parametrize("kwargs, message", [
    (dict(rotating_load_n=-1.0), "rotating_load_n=-1"),
    (dict(rotating_load_angle_deg=400.0), "rotating_load_angle_deg=400"),
])
def test_bad_rotating_loads_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Operating(1200, 800, **kwargs)
