"""Hertz point-contact constants from bearing geometry (Hamrock & Brewe 1983).

A ball pressed into a raceway groove with force ``Q`` deflects by ``delta`` with ``Q = K delta**1.5``.
``K`` follows from the two principal curvature sums of the contact and the material; the
ellipticity and the elliptic integrals are taken from Hamrock & Brewe's curve fits, which are
within 3 % of the exact values over the range of ball bearings.
"""

from __future__ import annotations

import math


def reduced_modulus_pa(youngs_modulus_pa: float = 208e9, poisson_ratio: float = 0.3) -> float:
    """Effective modulus E' of two bodies of the same material [Pa].

    Notes
    -----
    E' = 2 / ((1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b) = E / (1 - nu^2) for equal materials.
    """
    return youngs_modulus_pa / (1.0 - poisson_ratio**2)


def hamrock_brewe_stiffness(rx_m: float, ry_m: float, modulus_pa: float) -> float:
    """Hertz constant K of an elliptical point contact [N/m^1.5].

    Parameters
    ----------
    rx_m : float
        Effective radius of curvature in the rolling direction [m], 1/Rx = 1/r_ax + 1/r_bx.
    ry_m : float
        Effective radius of curvature across the groove [m], 1/Ry = 1/r_ay + 1/r_by.
    modulus_pa : float
        Reduced modulus E' [Pa], see :func:`reduced_modulus_pa`.

    Notes
    -----
    Hamrock & Brewe (1983), with alpha_r = Ry/Rx and 1/R = 1/Rx + 1/Ry:

        k   = 1.0339 alpha_r^0.6360                  (ellipticity)
        eps = 1.0003 + 0.5968 / alpha_r              (elliptic integral of the 2nd kind)
        F   = 1.5277 + 0.6023 ln(alpha_r)            (elliptic integral of the 1st kind)
        delta = F [ (9 / (2 eps R)) (Q / (pi k E'))^2 ]^(1/3)

    so that K = Q / delta^1.5 = pi k E' sqrt(2 eps R / 9) / F^1.5.
    """
    alpha = ry_m / rx_m
    k = 1.0339 * alpha**0.6360
    eps = 1.0003 + 0.5968 / alpha
    f1 = 1.5277 + 0.6023 * math.log(alpha)
    r = 1.0 / (1.0 / rx_m + 1.0 / ry_m)
    return math.pi * k * modulus_pa * math.sqrt(2.0 * eps * r / 9.0) / f1**1.5


def series_stiffness(k_inner: float, k_outer: float) -> float:
    """Hertz constant of two contacts in series [N/m^1.5]: (K_in^-2/3 + K_out^-2/3)^-3/2."""
    return (k_inner ** (-2.0 / 3.0) + k_outer ** (-2.0 / 3.0)) ** -1.5
