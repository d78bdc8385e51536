"""Bearing geometry, catalog presets and kinematic fault frequencies."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from spallsim._validate import check_choice, check_positive, check_range
from spallsim.gen.hertz import hamrock_brewe_stiffness, reduced_modulus_pa

#: Catalog geometry [mm]. 6205: CWRU drive end (SKF 6205-2RS JEM); 6203: CWRU fan end.
CATALOG: dict[str, dict[str, Any]] = {
    "6205": dict(n_balls=9, ball_diameter_mm=7.94, pitch_diameter_mm=39.04),
    "6203": dict(n_balls=8, ball_diameter_mm=6.746, pitch_diameter_mm=28.50),
    # The paper's test bearing (Sawalhi & Randall 2011): D_p = 39 mm, D_b = 7.93 mm, 9 balls.
    "paper": dict(n_balls=9, ball_diameter_mm=7.93, pitch_diameter_mm=39.0),
}


#: Largest |ball diameter deviation| [um] a case or spec takes: ten times ISO 3290-1's lot diameter variation of
#: grade G40 (2 um), the coarsest grade in common bearings.
BALL_DEVIATION_MAX_UM = 20.0


@dataclass(frozen=True)
class FaultFrequencies:
    """Kinematic fault frequencies [Hz] for a stationary outer race."""

    shaft_hz: float
    bpfo_hz: float
    bpfi_hz: float
    bsf_hz: float
    ftf_hz: float

    def orders(self) -> dict[str, float]:
        """The frequencies as multiples of shaft speed (orders)."""
        return {k.replace("_hz", ""): v / self.shaft_hz for k, v in vars(self).items() if k != "shaft_hz"}


@dataclass(frozen=True)
class Bearing:
    """Geometry of a radial ball bearing.

    Parameters
    ----------
    n_balls : int
        Number of balls N_b.
    ball_diameter_mm : float
        Ball diameter D_b [mm].
    pitch_diameter_mm : float
        Pitch diameter D_p [mm].
    contact_angle_deg : float
        Nominal contact angle alpha_0 [deg]; 0 for a deep-groove bearing under radial load.
    clearance_um : float
        Radial clearance c [um] (the diametral clearance is 2c), docs/model.md, "Radii and clearance".
    inner_conformity, outer_conformity : float
        Groove conformities f = groove radius / D_b (> 0.5).
    youngs_modulus_pa, poisson_ratio : float
        Material of balls and races (same steel for both).
    k_inner, k_outer : float, optional
        Override the Hertz constants [N/m^1.5]; by default they follow from the geometry.
    name : str
        Label used in outputs.
    """

    n_balls: int
    ball_diameter_mm: float
    pitch_diameter_mm: float
    contact_angle_deg: float = 0.0
    clearance_um: float = 0.0
    inner_conformity: float = 0.52
    outer_conformity: float = 0.52
    youngs_modulus_pa: float = 208e9
    poisson_ratio: float = 0.3
    ball_density_kg_m3: float = 7850.0
    k_inner: float | None = None
    k_outer: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        if not float(self.n_balls).is_integer() or not 3 <= int(self.n_balls) <= 100:
            raise ValueError(f"n_balls={self.n_balls!r} is out of range; valid range is integers in [3, 100]")
        db = check_positive("ball_diameter_mm", self.ball_diameter_mm)
        dp = check_positive("pitch_diameter_mm", self.pitch_diameter_mm)
        check_range("ball_diameter_mm", db, 0.0, dp)  # ball must be smaller than the pitch circle
        check_range("contact_angle_deg", self.contact_angle_deg, 0.0, 45.0, low_open=False)
        check_range("clearance_um", self.clearance_um, 0.0, 0.05 * db * 1e3, low_open=False, high_open=False)
        for name in ("inner_conformity", "outer_conformity"):
            check_range(name, getattr(self, name), 0.5, 1.0)
        check_positive("youngs_modulus_pa", self.youngs_modulus_pa)
        check_range("poisson_ratio", self.poisson_ratio, 0.0, 0.5)
        check_positive("ball_density_kg_m3", self.ball_density_kg_m3)
        # Balls fit on the pitch circle when the chord between neighbours exceeds a diameter.
        chord = dp * math.sin(math.pi / self.n_balls)
        if chord <= db:
            raise ValueError(
                f"n_balls={self.n_balls} do not fit on the pitch circle: ball_diameter_mm={db:g} must be "
                f"< {chord:.4g} (the chord D_p sin(pi/N_b))"
            )
        for name in ("k_inner", "k_outer"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))

    @classmethod
    def from_catalog(cls, name: str, **overrides: Any) -> Bearing:
        """A catalog bearing (``"6205"``, ``"6203"``, ``"paper"``), with any field overridden."""
        check_choice("bearing", name, CATALOG)
        return cls(**{**CATALOG[name], "name": name, **overrides})

    # --- geometry in SI [m] (docs/model.md, "Frame and coordinates") -------------------------------
    @property
    def r_ball_m(self) -> float:
        """Ball radius r_b [m]."""
        return 0.5e-3 * self.ball_diameter_mm

    @property
    def r_outer_m(self) -> float:
        """Outer-race contact radius r_o = (D_p + D_b)/2 + c/2 [m]."""
        return 0.5e-3 * (self.pitch_diameter_mm + self.ball_diameter_mm) + 0.5e-6 * self.clearance_um

    @property
    def r_inner_m(self) -> float:
        """Inner-race contact radius r_i = (D_p - D_b)/2 - c/2 [m]."""
        return 0.5e-3 * (self.pitch_diameter_mm - self.ball_diameter_mm) - 0.5e-6 * self.clearance_um

    @property
    def ball_mass_kg(self) -> float:
        """Ball mass m_b = rho (4/3) pi r_b^3 [kg]."""
        return self.ball_density_kg_m3 * 4.0 / 3.0 * math.pi * self.r_ball_m**3

    @property
    def _ratio(self) -> float:
        return self.ball_diameter_mm / self.pitch_diameter_mm * math.cos(math.radians(self.contact_angle_deg))

    def hertz_constants(self) -> tuple[float, float]:
        """Hertz constants (K_inner, K_outer) [N/m^1.5] from the geometry, unless overridden.

        Notes
        -----
        Inner contact: 1/Rx = 1/r_b + 1/r_i (convex race), outer: 1/Rx = 1/r_b - 1/r_o (concave);
        across the groove 1/Ry = 1/r_b - 1/(f D_b) for both; see
        :func:`spallsim.gen.hertz.hamrock_brewe_stiffness`.
        """
        rb, db = self.r_ball_m, 2 * self.r_ball_m
        e = reduced_modulus_pa(self.youngs_modulus_pa, self.poisson_ratio)
        rp = 0.5e-3 * self.pitch_diameter_mm  # race curvature at the contact, clearance-free
        k_in = self.k_inner or hamrock_brewe_stiffness(
            1 / (1 / rb + 1 / (rp - rb)), 1 / (1 / rb - 1 / (self.inner_conformity * db)), e)
        k_out = self.k_outer or hamrock_brewe_stiffness(
            1 / (1 / rb - 1 / (rp + rb)), 1 / (1 / rb - 1 / (self.outer_conformity * db)), e)
        return k_in, k_out

    def cage_speed_rad_s(self, rpm: float) -> float:
        """Cage angular speed omega_c = (omega_s/2)(1 - (D_b/D_p) cos alpha_0) [rad/s]."""
        return 0.5 * (2 * math.pi * rpm / 60.0) * (1.0 - self._ratio)

    def fault_frequencies(self, rpm: float) -> FaultFrequencies:
        """Kinematic fault frequencies [Hz] at shaft speed ``rpm`` (stationary outer race).

        Notes
        -----
        With f_r = rpm/60, g = (D_b/D_p) cos alpha_0:
        FTF = f_r (1 - g)/2, BPFO = N_b FTF, BPFI = N_b f_r (1 + g)/2,
        BSF = f_r (D_p / (2 D_b)) (1 - g^2) (the ball's spin, once per revolution).
        """
        fr = check_positive("rpm", rpm) / 60.0
        g, n = self._ratio, self.n_balls
        ftf = 0.5 * fr * (1 - g)
        return FaultFrequencies(
            shaft_hz=fr, bpfo_hz=n * ftf, bpfi_hz=0.5 * n * fr * (1 + g),
            bsf_hz=fr * self.pitch_diameter_mm / (2 * self.ball_diameter_mm) * (1 - g * g), ftf_hz=ftf,
        )
