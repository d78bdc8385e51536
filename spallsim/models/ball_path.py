"""The ball's path through an outer-race defect at the load-zone centre, a geometric model (statics, the arc over
the entry corner, free flight; the idea of Moazen-Ahmadi & Howard, JSV 2016), and its regime boundaries: the
floor (no impact delay), lift-off, the bottom strike and the break length (docs/model.md, "Short defects: the sag
floor"). Lengths are arc lengths at the outer-race radius r_o; x is the ball centre's travel since entry, in the
same measure, and z its radial sink (outward) from the position where it would just touch an intact race."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from spallsim._validate import check_positive, check_range
from spallsim.gen import Bearing, Dynamics


@dataclass(frozen=True)
class BallPath:
    """The geometric path of a ball through an outer-race defect at the load-zone centre (see :func:`ball_path`).

    Attributes
    ----------
    delta_out_m, delta_total_m : float
        Static Hertz deflection of the most loaded ball at the outer race, and its total approach to
        both races [m].
    corner_m : float
        q = 2 r_b r_o / rho_0 [m]: a ball centre sunk by z touches a corner at arc distance x when
        z >= x^2 / q (rho_0 = r_o - r_b; the factor r_o / rho_0 is the race's curvature).
    liftoff_x_m : float
        Travel x_lo = sqrt(q delta_total) at which a ball rolling over the entry corner lifts off [m].
    liftoff_slope : float
        dz/dx at lift-off, beta 2 x_lo / q, beta = delta_in / delta_total [-].
    flight_curvature_per_m : float
        d^2z/dx^2 in free flight, (rho_0 omega_c^2 + g) / (r_o omega_c)^2 [1/m].
    """

    delta_out_m: float
    delta_total_m: float
    corner_m: float
    liftoff_x_m: float
    liftoff_slope: float
    flight_curvature_per_m: float

    @property
    def beta(self) -> float:
        return 1.0 - self.delta_out_m / self.delta_total_m


def _corner_m(bearing) -> float:
    """q = 2 r_b r_o / rho_0 [m] (:class:`BallPath`)."""
    return 2.0 * bearing.r_ball_m * bearing.r_outer_m / (bearing.r_outer_m - bearing.r_ball_m)


def static_deflections_m(bearing, load_n, dynamics=None) -> tuple[float, float]:
    """Static Hertz deflections of the most loaded ball, (delta_out, delta_total) [m].

    Parameters
    ----------
    bearing : spallsim.gen.Bearing
    load_n : float
        Radial load W [N].
    dynamics : spallsim.gen.Dynamics, optional
        Shaft stiffness and inner-race mass (the ``"paper"`` preset by default).

    Returns
    -------
    (float, float)
        The ball at the load-zone centre: its outer-contact deflection and its total approach
        delta = delta_in + delta_out [m].

    Notes
    -----
    The inner race sinks by y with sum_j K (y cos psi_j)_+^1.5 cos psi_j + k_s y = W + m_in g, K the series
    constant (K_in^-2/3 + K_out^-2/3)^-3/2 (docs/model.md, "Hertz constants"), a ball at psi = 0; the ball's
    load Q = K y^1.5 gives delta_out = (Q / K_out)^(2/3). Clearance and centrifugal force (< 1 N) are left out.
    """
    dyn = dynamics or Dynamics()
    k_in, k_out = bearing.hertz_constants()
    k = (k_in ** (-2 / 3) + k_out ** (-2 / 3)) ** -1.5
    c = np.cos(2 * math.pi * np.arange(bearing.n_balls) / bearing.n_balls)
    weight = check_range("load_n", load_n, 0.0, math.inf) + dyn.inner_race_mass_kg * dyn.gravity_m_s2
    y = brentq(lambda y: k * np.sum(np.maximum(y * c, 0.0) ** 1.5 * c) + dyn.shaft_stiffness_n_m * y - weight,
               0.0, 1e-2, xtol=1e-16)
    return (k * y ** 1.5 / k_out) ** (2 / 3), y


def ball_path(bearing, rpm, load_n, dynamics=None) -> BallPath:
    """The geometric path model of a ball through the defect (Moazen-Ahmadi & Howard, JSV 2016, in spirit).

    Parameters
    ----------
    bearing : spallsim.gen.Bearing
    rpm : float
        Shaft speed [rev/min].
    load_n : float
        Radial load [N].
    dynamics : spallsim.gen.Dynamics, optional

    Returns
    -------
    BallPath

    Notes
    -----
    The inner race is taken as fixed while one ball passes (the other balls hold it). Entering, the ball rolls
    over the entry corner: its inner and corner contacts share the approach delta_total - x^2/q in the fixed
    ratio of their deflections, so its centre sinks as z = delta_out + beta x^2 / q, until both contacts are
    free at x_lo = sqrt(q delta_total) (lift-off). From there it flies: rho'' = rho omega_c^2 + g (centrifugal
    force and gravity at the bottom of the load zone, docs/model.md's ball equation with no contact), i.e. a
    parabola in x of curvature (rho_0 omega_c^2 + g) / (r_o omega_c)^2, flatter than the corner's arc.
    """
    dyn = dynamics or Dynamics()
    d_out, d_tot = static_deflections_m(bearing, load_n, dyn)
    rho0 = bearing.r_outer_m - bearing.r_ball_m
    q = _corner_m(bearing)
    x_lo = math.sqrt(q * d_tot)
    w = bearing.cage_speed_rad_s(check_positive("rpm", rpm))
    return BallPath(delta_out_m=d_out, delta_total_m=d_tot, corner_m=q, liftoff_x_m=x_lo,
                    liftoff_slope=(1.0 - d_out / d_tot) * 2.0 * x_lo / q,
                    flight_curvature_per_m=(rho0 * w * w + dyn.gravity_m_s2) / (bearing.r_outer_m * w) ** 2)


def floor_length_mm(bearing: Bearing, load_n: float, dynamics: Dynamics | None = None) -> float:
    """Longest defect with no impact delay: the ball touches the exit corner as it enters [mm].

    Notes
    -----
    At entry the ball centre, above the entry corner, is sunk by delta_out; it reaches the exit corner at
    arc distance L when delta_out >= L^2 / q, so L_floor = sqrt(2 r_b delta_out r_o / rho_0). (docs/model.md
    phrases it as the sag (L/2)^2 / (2 r_b) over the defect against the Hertz deflection; the engine
    follows this sharper criterion, see :func:`liftoff_length_mm` for the sag one.)
    """
    return 1e3 * math.sqrt(_corner_m(bearing) * static_deflections_m(bearing, load_n, dynamics)[0])


def liftoff_length_mm(bearing, load_n, dynamics=None) -> float:
    """Shortest defect over which the ball lifts off (loses both contacts) before the exit corner [mm].

    Notes
    -----
    Rolling over the entry corner the ball meets the exit corner at x with x^2 beta + q delta_out =
    (L - x)^2; it lifts off first when x_lo = sqrt(q delta_total) comes before that, i.e. for
    L > 2 x_lo = 2 sqrt(2 r_b delta_total r_o / rho_0): docs/model.md's sag criterion, the sag
    (L/2)^2 / (2 r_b) at mid-defect against the total approach.
    """
    return 2e3 * math.sqrt(_corner_m(bearing) * static_deflections_m(bearing, load_n, dynamics)[1])


def break_length_mm(bearing: Bearing, rpm: float, load_n: float, depth_mm: float,
                    dynamics: Dynamics | None = None) -> float:
    """Shortest defect whose bottom the flying ball strikes before the exit corner [mm].

    Notes
    -----
    In free flight from lift-off (:func:`ball_path`), z = delta_total + s d + kappa d^2 / 2 after a further
    travel d; it reaches the depth Delta at d_b = (sqrt(s^2 + 2 kappa (Delta - delta_total)) - s) / kappa,
    and that comes before the exit corner when the corner is still more than sqrt(q Delta) ahead:
    L_break = x_lo + d_b + sqrt(q Delta).
    """
    p = ball_path(bearing, rpm, load_n, dynamics)
    depth = check_range("depth_mm", depth_mm, 0.0, bearing.ball_diameter_mm / 2) * 1e-3
    s, k = p.liftoff_slope, p.flight_curvature_per_m
    d_b = (math.sqrt(s * s + 2.0 * k * max(depth - p.delta_total_m, 0.0)) - s) / k
    return 1e3 * (p.liftoff_x_m + d_b + math.sqrt(p.corner_m * depth))


def bottom_contact_length_mm(bearing, depth_mm) -> float:
    """Shortest defect in which a ball resting on both corners touches the bottom (static bound) [mm].

    Notes
    -----
    A disc of radius r_b in a slot of width L sinks (L/2)^2 / q below the rim; it touches a bottom Delta
    deep when L = 2 sqrt(q Delta). No ball path strikes the bottom of a shorter defect.
    """
    depth = check_range("depth_mm", depth_mm, 0.0, bearing.ball_diameter_mm / 2) * 1e-3
    return 2e3 * math.sqrt(_corner_m(bearing) * depth)


def path_impact_fraction(length_mm, path: BallPath):
    """Where the path model puts the first exit-corner contact: x_i / L [-] (0 below the floor).

    Parameters
    ----------
    length_mm : float or array_like
        Defect length L [mm].
    path : BallPath

    Returns
    -------
    float or ndarray
        x_i / L. Rolling over the entry corner (x_i <= x_lo): x_i = (L - sqrt(beta L^2 + (1 - beta) q
        delta_out)) / (1 - beta). In flight: the smaller root d of delta_total + s d + kappa d^2/2 =
        (L - x_lo - d)^2 / q, x_i = x_lo + d. A bottom strike is not modelled (the flight goes on).
    """
    L = np.asarray(length_mm, dtype=float) * 1e-3
    b, q = path.beta, path.corner_m
    x_arc = (L - np.sqrt(b * L * L + (1.0 - b) * q * path.delta_out_m)) / (1.0 - b)
    D = L - path.liftoff_x_m
    a2 = 1.0 / q - 0.5 * path.flight_curvature_per_m
    a1 = 2.0 * D / q + path.liftoff_slope
    a0 = D * D / q - path.delta_total_m
    d = 2.0 * a0 / (a1 + np.sqrt(np.maximum(a1 * a1 - 4.0 * a2 * a0, 0.0)))  # the smaller root, stable form
    x = np.where(x_arc <= path.liftoff_x_m, x_arc, path.liftoff_x_m + d)
    return np.clip(x / L, 0.0, 1.0)
