"""Geometry, kinematics and Hertz constants against published numbers and independent formulas."""

import math

import numpy as np
import pytest
from scipy import optimize, special

from spallsim.gen import Bearing
from spallsim.gen.hertz import reduced_modulus_pa, series_stiffness


def test_6205_fault_orders_match_published_multipliers():
    # CWRU / SKF 6205 published multipliers of shaft speed (shared/data/cwru/README.md)
    orders = Bearing.from_catalog("6205").fault_frequencies(1797).orders()
    assert orders["bpfo"] == pytest.approx(3.5848, abs=2e-4)
    assert orders["bpfi"] == pytest.approx(5.4152, abs=2e-4)
    assert orders["ftf"] == pytest.approx(0.3983, abs=1e-4)
    assert orders["bsf"] == pytest.approx(2.3567, abs=2e-4)


def test_fault_frequencies_scale_with_speed_and_identities_hold():
    b = Bearing.from_catalog("6203")
    f1, f2 = b.fault_frequencies(1000), b.fault_frequencies(3000)
    assert f2.bpfo_hz == pytest.approx(3 * f1.bpfo_hz)
    # BPFO + BPFI = N_b f_r for a stationary outer race
    assert f1.bpfo_hz + f1.bpfi_hz == pytest.approx(b.n_balls * f1.shaft_hz)
    assert b.n_balls == 8 and b.ball_diameter_mm == 6.746 and b.pitch_diameter_mm == 28.50


def _exact_hertz_constant(rx, ry, e_prime):
    """Exact elliptical Hertz contact (Harris), independent of Hamrock-Brewe's curve fits."""
    # ellipticity k = a/b solves (with kappa = k): Ry/Rx relation through complete elliptic integrals
    def f(k):
        m = 1 - 1 / k**2
        kk, ee = special.ellipk(m), special.ellipe(m)
        return k**2 * (ee - kk * (1 - m)) / (kk - ee) - ry / rx

    k = optimize.brentq(f, 1.0001, 50.0)
    m = 1 - 1 / k**2
    kk, ee = special.ellipk(m), special.ellipe(m)
    r = 1 / (1 / rx + 1 / ry)
    # delta = K(m) [ (9/(2 E(m) R)) (Q/(pi k E'))^2 ]^(1/3)
    return math.pi * k * e_prime * math.sqrt(2 * ee * r / 9) / kk**1.5


def test_hertz_constants_for_6205_match_model_md_and_exact_theory():
    b = Bearing.from_catalog("6205")
    k_in, k_out = b.hertz_constants()
    assert k_in == pytest.approx(2.6e10, rel=0.03)
    assert k_out == pytest.approx(2.7e10, rel=0.03)
    assert series_stiffness(k_in, k_out) == pytest.approx(9.4e9, rel=0.03)
    rb, rp = b.r_ball_m, b.pitch_diameter_mm * 0.5e-3
    e = reduced_modulus_pa()
    ry = 1 / (1 / rb - 1 / (0.52 * 2 * rb))
    exact_in = _exact_hertz_constant(1 / (1 / rb + 1 / (rp - rb)), ry, e)
    exact_out = _exact_hertz_constant(1 / (1 / rb - 1 / (rp + rb)), ry, e)
    assert k_in == pytest.approx(exact_in, rel=0.03)
    assert k_out == pytest.approx(exact_out, rel=0.03)


def test_hertz_override_and_clearance_geometry():
    b = Bearing.from_catalog("6205", k_inner=1e10, clearance_um=10)
    assert b.hertz_constants()[0] == 1e10
    assert b.r_outer_m - b.r_inner_m - 2 * b.r_ball_m == pytest.approx(10e-6)


@pytest.mark.parametrize("kwargs, field", [
    (dict(n_balls=9, ball_diameter_mm=-1, pitch_diameter_mm=39), "ball_diameter_mm"),
    (dict(n_balls=9, ball_diameter_mm=float("nan"), pitch_diameter_mm=39), "ball_diameter_mm"),
    (dict(n_balls=9, ball_diameter_mm=40, pitch_diameter_mm=39), "ball_diameter_mm"),
    (dict(n_balls=20, ball_diameter_mm=7.94, pitch_diameter_mm=39), "n_balls"),
    (dict(n_balls=9, ball_diameter_mm=7.94, pitch_diameter_mm=0), "pitch_diameter_mm"),
    (dict(n_balls=9, ball_diameter_mm=7.94, pitch_diameter_mm=39, inner_conformity=0.4), "inner_conformity"),
])
def test_bad_geometry_is_refused_with_the_field_named(kwargs, field):
    with pytest.raises(ValueError, match=field) as info:
        Bearing(**kwargs)
    assert "\n" not in str(info.value)


def test_unknown_catalog_name_suggests_closest():
    with pytest.raises(ValueError, match="did you mean '6205'"):
        Bearing.from_catalog("6250")


def test_fault_frequency_rejects_bad_speed():
    with pytest.raises(ValueError, match="rpm"):
        Bearing.from_catalog("6205").fault_frequencies(np.nan)
